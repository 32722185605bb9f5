"""What an environment switch builds from the map alone (its cube maps, the irradiance table and
cube) comes from the disk cache the second time, and the frame is the same bit for bit (issue 16:
the first frame under an environment spent ~3 s building them on the loaded 2-core machine)."""

from __future__ import annotations

import numpy as np

from server.paint import environment as env_mod
from server.render.passes import resources
from server.render.renderer import Renderer
from server.scene import SceneState, Viewport

STATE = SceneState(paints=["silver-metallic"], mesh="sphere", environment="low-sun",
                   viewport=Viewport(width_px=96, height_px=64))


def test_an_environment_is_built_once_then_read_from_disk_bit_for_bit(gl_context_session, gl_ctx, monkeypatch,
                                                                        tmp_path):
    monkeypatch.setenv("CLEARCOAT_STAGE_CACHE_DIR", str(tmp_path))
    env_mod.builtin("low-sun").drop_caches()  # the process-wide map: no table in memory
    renderer = Renderer(gl_context_session)
    try:
        cold = renderer.render(STATE, "still")
    finally:
        renderer.release()
    files = list(tmp_path.glob("env-*.npy"))
    assert len(files) >= 3  # the sharp cube, the paint's blurred one, the irradiance cube and table

    builds = []
    monkeypatch.setattr(resources, "cube_face_directions", lambda size: builds.append(size))
    monkeypatch.setattr(env_mod, "brute_force_irradiance", lambda *a, **k: builds.append("table"))
    env_mod.builtin("low-sun").drop_caches()
    renderer = Renderer(gl_context_session)
    try:
        warm = renderer.render(STATE, "still")
    finally:
        renderer.release()
    assert builds == []  # nothing rebuilt: every array from the disk
    np.testing.assert_array_equal(warm, cold)
