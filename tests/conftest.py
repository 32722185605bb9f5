"""Shared fixtures. The GL context comes from one factory (server.render.context.create_context),
made once per test session on the main thread; ``gl_ctx`` checks ``ctx.error`` before and after
every test that uses it, so a GL error is pinned on the test that caused it."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def gl_context_session():
    """The one EGL context of the test session (skips GL tests where EGL is unavailable)."""
    from server.render.context import GLError, create_context

    try:
        ctx = create_context()
    except GLError as exc:
        pytest.skip(f"no EGL context: {exc}")
    yield ctx
    ctx.release()


@pytest.fixture
def gl_ctx(gl_context_session):
    """The session's context, with no pending GL error before or after the test."""
    import moderngl

    from server.render.context import park_framebuffer

    ctx = gl_context_session
    before = ctx.error
    assert before == "GL_NO_ERROR", f"GL error pending before the test: {before}"
    yield ctx
    after = ctx.error
    # reset the state a test may have changed, so the next test starts from the defaults
    ctx.scissor = None
    ctx.disable(moderngl.BLEND | moderngl.CULL_FACE | moderngl.DEPTH_TEST)
    park_framebuffer(ctx)
    assert after == "GL_NO_ERROR", f"the test left a GL error: {after}"


@pytest.fixture(scope="session")
def renderer_session(gl_context_session, tmp_path_factory):
    """One Renderer on the session context (programs, meshes and paints cached across tests).
    Paints are baked into a fresh cache folder, so a test never sees a bake made by older code."""
    from server.paint.bake import bake_paint
    from server.render.renderer import Renderer

    cache_dir = tmp_path_factory.mktemp("bake-cache")
    renderer = Renderer(gl_context_session, textures=lambda paint: bake_paint(paint, cache_dir=cache_dir))
    yield renderer
    renderer.release()


@pytest.fixture
def renderer(renderer_session, gl_ctx):
    """The session's Renderer, with the GL error check of ``gl_ctx``."""
    return renderer_session
