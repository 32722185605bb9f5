"""The renderer's environment cache (issue 16, memory): past ENVIRONMENT_CACHE_ENTRIES (every
built-in one and an upload) the least recently used is freed, and rebuilt identically on its next
use. Here the bound is 2, so that three built-ins show it."""

from __future__ import annotations

import numpy as np

from server.render import renderer as renderer_module
from server.render.renderer import Renderer
from server.scene import SceneState, Viewport

STATE = SceneState(paints=["silver-metallic"], mesh="sphere", viewport=Viewport(width_px=96, height_px=64))


def test_environments_are_evicted_least_recently_used_and_rebuilt_identically(gl_context_session, gl_ctx, monkeypatch):
    monkeypatch.setattr(renderer_module, "ENVIRONMENT_CACHE_ENTRIES", 2)
    renderer = Renderer(gl_context_session)
    try:
        first = renderer.render(STATE.model_copy(update={"environment": "showroom"}), "still")
        for name in ("overcast", "night"):
            renderer.render(STATE.model_copy(update={"environment": name}), "still")
        assert list(renderer._environments) == ["overcast", "night"]  # showroom, the oldest, evicted
        again = renderer.render(STATE.model_copy(update={"environment": "showroom"}), "still")
        assert list(renderer._environments) == ["night", "showroom"]
        # rebuilt from the same Environment (its blurs dropped at eviction, recomputed): bit for bit
        np.testing.assert_array_equal(again, first)
        # the evicted one's CPU-side blurs were dropped with it
        assert not renderer._env_source("overcast")._blurred_cache
    finally:
        renderer.release()


def test_cubes_do_not_keep_the_blurs_they_were_built_from(gl_context_session, gl_ctx):
    """A cube's blur is read once, for its upload (issue 16, memory: a paint's DOI blur is a
    full-size 6 MiB map, and the catalog's swatches built ~13 of them in the showroom)."""
    renderer = Renderer(gl_context_session)
    try:
        source = renderer._env_source("night")
        before = set(source._blurred_cache)  # other tests' reference evaluations may have cached some
        renderer.render(STATE.model_copy(update={"environment": "night", "paints": ["blue-metallic"]}), "still")
        built = {key for key in renderer.environment("night")._cubes if key > 0.0}
        assert built, "the paint's DOI blur and the floor's should have cubes"
        assert set(source._blurred_cache) == before
    finally:
        renderer.release()


def test_a_used_environment_moves_to_the_front(gl_context_session, gl_ctx, monkeypatch):
    monkeypatch.setattr(renderer_module, "ENVIRONMENT_CACHE_ENTRIES", 2)
    renderer = Renderer(gl_context_session)
    try:
        for name in ("showroom", "overcast", "showroom", "night"):
            renderer.environment(name)
        assert list(renderer._environments) == ["showroom", "night"]  # overcast was the least recent
    finally:
        renderer.release()


def test_maps_of_environments_not_shown_are_released_and_frames_unchanged(gl_context_session, gl_ctx):
    """When its sessions pause (release_idle) the renderer keeps the CPU-side map of the last
    frame's environment only; a frame that needs a released map (a cube for a paint's DOI blur
    not built yet) rebuilds it, and is the frame of a renderer that never released it
    (environments without a rebuild keep their maps)."""
    from server.paint.environment import BUILTIN_ENVIRONMENTS, Environment, _preset_map

    renderer = Renderer(gl_context_session)
    kept = {name: Environment(_preset_map(name, 1024), name) for name in BUILTIN_ENVIRONMENTS}
    reference = Renderer(gl_context_session, environments=kept)
    try:
        for r in (renderer, reference):
            r.render(STATE.model_copy(update={"environment": "showroom"}), "still")
            r.render(STATE.model_copy(update={"environment": "overcast"}), "still")
            r.release_idle()
        assert renderer._env_source("showroom")._equirect is None  # not the last frame's: released
        assert renderer._env_source("overcast")._equirect is not None
        assert kept["showroom"]._equirect is not None
        switched = STATE.model_copy(update={"environment": "showroom", "paints": ["satin-grey"]})  # its own DOI cube
        np.testing.assert_array_equal(renderer.render(switched, "still"), reference.render(switched, "still"))
        assert renderer._env_source("overcast")._equirect is not None  # kept until the next pause
        renderer.release_idle()
        assert renderer._env_source("overcast")._equirect is None
        assert renderer._env_source("showroom")._equirect is not None
    finally:
        renderer.release()
        reference.release()
