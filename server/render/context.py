"""The one EGL context factory and GL error checks (issue 3, item 1).

Every GL object of the renderer lives in one moderngl context created here, headless on EGL:
Mesa llvmpipe on the CI machine, NVIDIA's EGL on a GPU machine, with no code change.

A GL context is current on exactly one thread. :func:`create_context` records the thread
that made it; :func:`assert_owner` (called by the renderer on every frame) raises if another
thread touches it, so a scheduler bug fails loudly instead of corrupting GL state.
"""

from __future__ import annotations

import threading

import moderngl

#: Versions tried in order: 4.5 core (compute-free, but explicit binding points and
#: textureQueryLevels), then 3.3 core, the floor every shader here is written to compile under.
REQUIRED_VERSIONS = (450, 330)

_OWNERS: dict[int, int] = {}


class GLError(RuntimeError):
    """A GL call failed; the message names where and the GL error."""


def create_context(backend: str = "egl") -> moderngl.Context:
    """Create the headless GL context and record the calling thread as its owner.

    Parameters
    ----------
    backend
        glcontext backend; 'egl' everywhere (headless, no X server).

    Returns
    -------
    moderngl.Context
        A standalone context, GL 4.5 core when available, else 3.3 core.
    """
    last: Exception | None = None
    for version in REQUIRED_VERSIONS:
        try:
            ctx = moderngl.create_context(standalone=True, backend=backend, require=version)
        except Exception as exc:  # glcontext raises plain Exception when EGL refuses a version
            last = exc
            continue
        _OWNERS[id(ctx)] = threading.get_ident()
        check_gl(ctx, "create_context")
        return ctx
    raise GLError(f"create_context: no EGL context of GL {REQUIRED_VERSIONS} ({last})")


def assert_owner(ctx: moderngl.Context) -> None:
    """Raise if the current thread is not the one that created ``ctx``."""
    owner = _OWNERS.get(id(ctx))
    if owner is not None and owner != threading.get_ident():
        raise GLError(f"GL context used from thread {threading.get_ident()}, owned by thread {owner}")


def adopt_context(ctx: moderngl.Context) -> None:
    """Record the current thread as owner of a context made elsewhere (tests, embedding)."""
    _OWNERS.setdefault(id(ctx), threading.get_ident())


def check_gl(ctx: moderngl.Context, where: str) -> None:
    """Raise :class:`GLError` naming ``where`` and the GL error if one is pending."""
    err = ctx.error
    if err != "GL_NO_ERROR":
        raise GLError(f"{where}: {err}")


def renderer_name(ctx: moderngl.Context) -> str:
    """GL_RENDERER string, e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)'."""
    return str(ctx.info.get("GL_RENDERER", "unknown"))


def park_framebuffer(ctx: moderngl.Context) -> None:
    """Bind framebuffer 0 before releasing the bound one: moderngl restores "the current
    framebuffer" after creating the next one, and a deleted name there is GL_INVALID_OPERATION."""
    ctx.detect_framebuffer(0).use()
