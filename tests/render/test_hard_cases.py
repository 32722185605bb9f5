"""Numerical hard cases (issue 3 / issue 6 item 4): no NaN or inf pixel, no GL error (the
``renderer`` fixture checks ctx.error before and after), bounded output."""

from __future__ import annotations

import numpy as np
import pytest

from server.render.mesh import builtin_mesh, make_mesh
from server.render.renderer import Renderer
from server.scene import Light, SceneState, Viewport

SMALL = Viewport(width_px=96, height_px=72)
MODES = [("single", "explicit"), ("single", "vertex"), ("single", "spheremap"), ("multi", "explicit")]


def _finite_frames(renderer, state: SceneState) -> tuple[np.ndarray, np.ndarray]:
    linear = renderer.render_linear(state)
    frame = renderer.render(state, quality="interactive")
    assert np.isfinite(linear).all(), "a linear pixel is NaN or inf"
    assert linear.min() >= 0.0, "a linear pixel is negative"
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    return linear, frame


def _lights(n: int) -> list[Light]:
    # a golden-angle spiral of n lights over the upper hemisphere, E summing to about 2
    return [Light(azimuth_deg=(137.5 * i) % 360.0 - 180.0, elevation_deg=5.0 + 80.0 * (i + 0.5) / max(n, 1),
                  irradiance=2.0 / max(n, 1), cct_K=3000.0 + 100.0 * i) for i in range(n)]


@pytest.mark.parametrize("passes,light_mode", MODES)
@pytest.mark.parametrize("n_lights", [0, 1, 64])
def test_light_counts(renderer, passes, light_mode, n_lights):
    state = SceneState(paints=["blue-metallic"], mesh="sphere", viewport=SMALL, passes=passes, light_mode=light_mode,
                       lights=_lights(n_lights), lod="full", camera={"distance_m": 2.5, "target_m": (0, 0.5, 0)})
    linear, _ = _finite_frames(renderer, state)
    drawn = linear[..., 3] > 0.5
    if n_lights == 0:
        # no lights: only the coat's reflection of the environment remains; still not black
        assert linear[drawn, :3].mean() > 0.0


@pytest.mark.parametrize("passes,light_mode", MODES)
def test_lights_below_horizon_light_nothing(renderer, passes, light_mode):
    below = [Light(azimuth_deg=180.0, elevation_deg=-89.0), Light(azimuth_deg=120.0, elevation_deg=-30.0)]
    state = SceneState(paints=["red-solid"], mesh="panel", viewport=SMALL, passes=passes, light_mode=light_mode, lights=below,
                       environment="night", camera={"distance_m": 2.0, "target_m": (0, 0.6, 0), "azimuth_deg": 0.0, "elevation_deg": 0.0})
    no_lights = state.model_copy(update={"lights": []})
    a, _ = _finite_frames(renderer, state)
    b, _ = _finite_frames(renderer, no_lights)
    # the panel faces +Z, both lights are behind it: the frame equals the unlit one. The sphere
    # map's normal is the one that reflects the view axis, tilted from the true one by up to half
    # the half-fov, so a light just below the horizon may graze it there (bounded, not zero).
    tolerance = 0.05 if light_mode == "spheremap" else 1e-3
    assert np.abs(a[..., :3] - b[..., :3]).max() < tolerance


@pytest.mark.parametrize("passes,light_mode", MODES)
@pytest.mark.parametrize("camera", [
    {"distance_m": 2.0, "azimuth_deg": 89.95, "elevation_deg": 0.0, "target_m": (0, 0.6, 0)},   # panel edge-on: grazing
    {"distance_m": 0.4, "azimuth_deg": 10.0, "elevation_deg": 5.0, "target_m": (0, 0.8, 0)},   # inside the car
    {"distance_m": 1e6, "azimuth_deg": 30.0, "elevation_deg": 10.0},                           # far away
    {"distance_m": 6.0, "fov_deg": 170.0},
    {"distance_m": 6.0, "fov_deg": 1.0},
], ids=["grazing", "inside", "far", "fov170", "fov1"])
def test_extreme_cameras(renderer, passes, light_mode, camera):
    mesh = "panel" if camera.get("azimuth_deg") == 89.95 else "car"
    state = SceneState(paints=["silver-metallic"], mesh=mesh, viewport=SMALL, passes=passes, light_mode=light_mode,
                       camera=camera, lod="full")
    _finite_frames(renderer, state)


def test_sphere_map_singular_direction(gl_ctx):
    """The sphere's rim reflects V straight away from the viewer (R_eye = (0, 0, -1)), the sphere
    map's singular direction: environment as sphere map and spheremap lights stay finite."""
    renderer = Renderer(gl_ctx, environment_kind="sphere")
    try:
        for light_mode in ("spheremap", "explicit"):
            state = SceneState(paints=["candy-red"], mesh="sphere", viewport=Viewport(width_px=160, height_px=160),
                               light_mode=light_mode, camera={"distance_m": 1.6, "target_m": (0, 0.5, 0)})
            linear, _ = _finite_frames(renderer, state)
            assert (linear[..., 3] > 0.5).sum() > 1000
    finally:
        renderer.release()


def test_one_pixel_viewport(renderer):
    for quality in ("interactive", "still"):
        state = SceneState(paints=["red-solid"], viewport=Viewport(width_px=1, height_px=1))
        frame = renderer.render(state, quality=quality)
        assert frame.shape == (1, 1, 3)


def test_degenerate_and_nan_normals(gl_ctx):
    """Zero-length and NaN normals (as a broken file would give, before any repair) shade finite."""
    sphere = builtin_mesh("sphere")
    normals = np.array(sphere.normals, dtype=np.float32)
    normals[::7] = 0.0
    normals[3::11] = np.nan
    broken = make_mesh("broken", sphere.positions, normals, sphere.indices)
    renderer = Renderer(gl_ctx, meshes={"broken": broken})
    try:
        for passes, light_mode in MODES:
            state = SceneState(paints=["blue-metallic"], mesh="broken", viewport=SMALL, passes=passes, light_mode=light_mode,
                               camera={"distance_m": 2.5, "target_m": (0, 0.5, 0)}, lod="full")
            linear, _ = _finite_frames(renderer, state)
            assert (linear[..., 3] > 0.5).sum() > 500
    finally:
        renderer.release()


def test_exposure_extremes(renderer):
    for ev in (-10.0, 10.0):
        state = SceneState(paints=["white-pearl"], viewport=SMALL, exposure_ev=ev)
        frame = renderer.render(state, quality="interactive")
        assert frame.shape == (36, 48, 3)
