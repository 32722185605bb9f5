"""Numerical hard cases of issue 6 item 4 that tests/render/test_hard_cases.py and tests/paint/
do not already cover, at small viewports: hard paints (L* 400 at the specular, out-of-gamut Lab,
a three-angle measurement, duplicated and conflicting samples) through the GPU, the mirror
direction (alpha 0 and 1e-7), grazing theta in [89, 90] deg, normals from a broken file,
1-pixel and over-cap viewports, and the continuity of the image under a 0.1 deg camera step.

Continuity: a 0.1 deg orbit step may move no pixel by more than ΔE00 5, away from silhouettes.
Left out (found from the renderer's G-buffer of both frames): pixels within :data:`EDGE_BAND_PX`
of the coverage boundary, of the painted / unpainted boundary (a material edge moves like a
silhouette) and of depth discontinuities (one part in front of another).
"""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import ndimage

from server.paint import colorimetry
from server.paint.catalog import load_builtin_paints
from server.render.gbuffer import render_gbuffer
from server.render.renderer import Renderer
from server.scene import MAX_FRAME_SIDE_PX, Light, SceneState, Viewport
from tests.paint import synthetic as S

#: 16:9, as the renderer keeps the 16:9 horizontal fov in narrower viewports
SMALL = Viewport(width_px=128, height_px=72)
#: ΔE00 a 0.1 deg camera step may move a pixel by (issue 6): a clearly visible but not jarring
#: step, far below the jump a NaN, a clamped singularity or a wrong branch gives.
CONTINUITY_DE = 5.0
STEP_DEG = 0.1
#: Pixels left out around silhouettes and material edges (a 0.1 deg step moves them < 1 px).
EDGE_BAND_PX = 2
#: A depth jump of more than this fraction of the distance between neighbours is a silhouette
#: inside the coverage (a mirror in front of the door); the smooth body changes by far less a pixel.
DEPTH_JUMP = 0.02
#: Bound on any scene-linear pixel: the brightest source (softbox, L* 400 at the specular x the
#: key light) stays far below it; a blown-up singularity does not.
LINEAR_MAX = 1e3


def _hard_paints() -> dict:
    duplicated = S.multi_angle_block(S.lab_red_solid, S.MA_T12_45)
    duplicated["samples"] += [dict(duplicated["samples"][2]),
                              dict(duplicated["samples"][3], L=duplicated["samples"][3]["L"] + 6.0, aspecular=45.02)]
    far = S.multi_angle_block(lambda th, td: np.stack([60 + 0 * th, -110 + 0.5 * th, 90 + 0 * th], axis=-1), S.MA_T12_45)
    return {
        **S.synthetic_paints(),  # syn-red-astm3: three angles; syn-gloss-gonio: L* 400 at the specular
        "syn-duplicated": S.make_paint("syn-duplicated", "solid", {"multi_angle": [duplicated]}),
        "syn-out-of-gamut": S.make_paint("syn-out-of-gamut", "solid", {"multi_angle": [far]}),
    }


HARD = _hard_paints()


@pytest.fixture(scope="module")
def hard_renderer(gl_context_session, tmp_path_factory):
    from server.paint.bake import bake_paint

    catalog = load_builtin_paints()
    cache = tmp_path_factory.mktemp("hard-bake")
    renderer = Renderer(gl_context_session, paints=lambda pid: HARD[pid] if pid in HARD else catalog[pid],
                        textures=lambda paint: bake_paint(paint, cache_dir=cache))
    yield renderer
    renderer.release()


@pytest.fixture
def hr(hard_renderer, gl_ctx):
    return hard_renderer


def _finite_bounded(linear: np.ndarray) -> None:
    assert np.isfinite(linear).all(), "a linear pixel is NaN or inf"
    assert linear.min() >= 0.0, "a linear pixel is negative"
    assert linear[..., :3].max() < LINEAR_MAX, f"a linear pixel is {linear[..., :3].max():.3g}"


def _stepped(state: SceneState, step_deg: float) -> SceneState:
    camera = state.camera.model_copy(update={"azimuth_deg": state.camera.azimuth_deg + step_deg})
    return state.model_copy(update={"camera": camera})


def _edges(renderer, state: SceneState, size) -> tuple[np.ndarray, np.ndarray]:
    """(edge pixels, painted pixels) from the renderer's G-buffer of ``state``."""
    g = render_gbuffer(renderer, state, size=size)
    distance = np.where(g.coverage, np.linalg.norm(g.position - g.eye, axis=-1), 0.0)
    edges = np.zeros(g.coverage.shape, bool)
    for axis in (0, 1):
        for field in (g.coverage, g.mask):
            edges |= np.diff(field.astype(np.int8), axis=axis, prepend=field.take([0], axis=axis)) != 0
        jump = np.abs(np.diff(distance, axis=axis, prepend=distance.take([0], axis=axis)))
        edges |= g.coverage & (jump > DEPTH_JUMP * np.maximum(distance, 1e-6))
    return edges, g.mask


def continuity(renderer, state: SceneState, step_deg: float = STEP_DEG, local_mean: bool = False
               ) -> tuple[float, int, np.ndarray]:
    """(max ΔE00, painted pixels compared, ΔE map) between ``state`` and ``state`` orbited by
    ``step_deg``, over the pixels away from silhouettes and material edges of either frame.

    ``local_mean``: compare 3 x 3 local means of the linear frames (as issue 3 compares flake
    sparkle): a feature smaller than a pixel (a flake's glint, the L* 400 peak of a 1.5 deg
    lobe) is point-sampled, so a tiny step can switch one pixel whole; that is aliasing, not a
    numerical fault, and the local mean keeps it from hiding a real discontinuity elsewhere."""
    size = (state.viewport.width_px, state.viewport.height_px)
    moved = _stepped(state, step_deg)
    a, b = renderer.render_linear(state, size=size), renderer.render_linear(moved, size=size)
    _finite_bounded(a)
    _finite_bounded(b)
    (edges_a, painted), (edges_b, _) = _edges(renderer, state, size), _edges(renderer, moved, size)
    band = ndimage.binary_dilation(edges_a | edges_b, iterations=EDGE_BAND_PX + (1 if local_mean else 0))
    if local_mean:
        a, b = (ndimage.uniform_filter(x[..., :3], size=(3, 3, 1)) for x in (a, b))
    keep = ~band
    dE = colorimetry.delta_E_2000(colorimetry.display_to_lab(colorimetry.display_encode(a[..., :3])),
                                  colorimetry.display_to_lab(colorimetry.display_encode(b[..., :3])))
    return (float(dE[keep].max()) if keep.any() else 0.0), int((keep & painted).sum()), np.where(keep, dE, 0.0)


#: Cases whose frames hold features smaller than a pixel (flake glints resolved at close range
#: or fov 1 deg; a mirror coat with L* 400 in a 1.5 deg lobe; 64 narrow highlights): their
#: per-pixel step is aliasing, so they are held to the bound on 3 x 3 local means.
SUBPIXEL = {"L* 400 specular", "inside the car", "fov 1 deg", "64 lights"}
CAR = {"distance_m": 6.5, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 35.0, "elevation_deg": 12.0}
PANEL = {"distance_m": 2.0, "target_m": (0.0, 0.6, 0.0), "elevation_deg": 0.0}
#: name -> (paint, mesh, camera, extra state): the continuity cases of issue 6 item 4
CASES = {
    "car default": ("silver-metallic", "car", CAR, {}),
    "car spheremap": ("blue-metallic", "car", CAR, {"light_mode": "spheremap"}),
    "car vertex": ("merl-colour-shift", "car", CAR, {"light_mode": "vertex"}),
    "car multi-pass": ("white-pearl", "car", CAR, {"passes": "multi"}),
    # fov 1 deg zooms onto the panel's foreshortened face, so the grazing pixels fill the frame
    "grazing 89 deg": ("silver-metallic", "panel", {**PANEL, "azimuth_deg": 89.0, "fov_deg": 1.0}, {}),
    "grazing 89.8 deg": ("silver-metallic", "panel", {**PANEL, "distance_m": 0.5, "azimuth_deg": 89.8, "fov_deg": 1.0}, {}),
    "L* 400 specular": ("syn-gloss-gonio", "sphere", {"distance_m": 2.4, "target_m": (0, 0.5, 0)}, {}),
    "out-of-gamut Lab": ("syn-out-of-gamut", "sphere", {"distance_m": 2.4, "target_m": (0, 0.5, 0)}, {}),
    "three-angle": ("syn-red-astm3", "car", CAR, {}),
    "duplicated + conflicting": ("syn-duplicated", "car", CAR, {}),
    "inside the car": ("silver-metallic", "car", {"distance_m": 0.4, "azimuth_deg": 10.0, "elevation_deg": 5.0,
                                                  "target_m": (0, 0.8, 0)}, {}),
    "fov 1 deg": ("blue-metallic", "car", {**CAR, "fov_deg": 1.0}, {}),
    "fov 170 deg": ("blue-metallic", "car", {**CAR, "fov_deg": 170.0}, {}),
    "1e6 m": ("blue-metallic", "car", {**CAR, "distance_m": 1e6}, {}),
    "64 lights": ("candy-red", "car", CAR, {"lights": [Light(azimuth_deg=(137.5 * i) % 360 - 180, elevation_deg=5 + 80 * (i + .5) / 64,
                                                                irradiance=2 / 64) for i in range(64)]}),
    "lights below the horizon": ("red-solid", "car", CAR, {"lights": [Light(azimuth_deg=30.0, elevation_deg=-20.0)]}),
}


def case_state(name: str, viewport: Viewport = SMALL) -> SceneState:
    paint, mesh, camera, extra = CASES[name]
    return SceneState(paints=[paint], mesh=mesh, camera=camera, viewport=viewport, **extra)


#: Cases where the paint is (nearly) out of sight: the car at 1e6 m is below a pixel, at fov
#: 170 deg a few pixels; they check finiteness and the background, not the paint.
NO_PAINT_IN_VIEW = {"1e6 m", "fov 170 deg"}
#: Cases that break the bound today (measured; see docs/results/hardcases.md): strict, so the
#: marker must go once the cause is fixed.
OPEN = {
    "inside the car": "0.1 deg step moves a pixel by ΔE00 ~18-25 (3x3 means) at 0.4 m inside the body; cause not found yet",
    "64 lights": "0.1 deg step moves a pixel by ΔE00 ~6-8 with 64 narrow coat-lobe highlights; cause not found yet",
}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=OPEN[n])) if n in OPEN else n
                                  for n in CASES])
def test_continuous_under_a_small_camera_step(hr, name):
    worst, pixels, _ = continuity(hr, case_state(name), local_mean=name in SUBPIXEL)
    if name not in NO_PAINT_IN_VIEW:
        assert pixels > 100, f"{name}: only {pixels} painted pixels away from edges; the case tests nothing"
    assert worst <= CONTINUITY_DE, f"{name}: a {STEP_DEG} deg step moves a pixel by ΔE00 {worst:.2f} ({pixels} px compared)"


def test_mirror_direction_alpha_0_and_1e7(hr):
    """A light exactly in the mirror direction of the view at the panel's centre (alpha 0) and
    1e-7 deg off it: finite, and the two frames agree (the specular is continuous in alpha)."""
    elevation = 10.0
    camera = {"distance_m": 2.0, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 0.0, "elevation_deg": elevation}
    frames = []
    for offset in (0.0, 1e-7):
        # the panel faces +Z; V at elevation e reflects about +Z to elevation -e
        state = SceneState(paints=["syn-gloss-gonio"], mesh="panel", camera=camera, viewport=SMALL,
                           lights=[Light(azimuth_deg=0.0, elevation_deg=-elevation + offset, irradiance=1.0)])
        linear = hr.render_linear(state)
        _finite_bounded(linear)
        frames.append(colorimetry.display_encode(linear[..., :3]))
    stats = colorimetry.image_delta_E(frames[0], frames[1])
    assert stats.max < 0.5, f"alpha 0 against 1e-7: ΔE00 max {stats.max:.3f}"


@pytest.mark.parametrize("azimuth", [89.0, 89.5, 89.9, 89.99, 90.0])
def test_grazing_theta_89_to_90(hr, azimuth):
    state = SceneState(paints=["silver-metallic"], mesh="panel", viewport=SMALL, camera={**PANEL, "azimuth_deg": azimuth})
    _finite_bounded(hr.render_linear(state))


def test_nan_and_zero_normals_from_a_file(hr, tmp_path):
    """An OBJ whose normals are zero-length or NaN (as some exporters write) loads, is repaired
    and renders finite with the paint on it."""
    from server.render.mesh import builtin_mesh, resolve_mesh

    sphere = builtin_mesh("sphere")
    positions, normals, faces = np.asarray(sphere.positions), np.array(sphere.normals), np.asarray(sphere.indices).reshape(-1, 3)
    normals[::5] = 0.0
    normals[2::7] = np.nan
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in positions]
    lines += [f"vn {x} {y} {z}" for x, y, z in normals]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in faces]
    path = tmp_path / "broken-normals.obj"
    path.write_text("\n".join(lines) + "\n")
    mesh = resolve_mesh(str(path))
    assert np.isfinite(mesh.normals).all()
    renderer = Renderer(hr.ctx, meshes={"broken": mesh})
    try:
        state = SceneState(paints=["red-solid"], mesh="broken", viewport=SMALL,
                           camera={"distance_m": 2.5 * float(np.ptp(np.asarray(mesh.positions)[:, 1])),
                                   "target_m": tuple(float(v) for v in (np.asarray(mesh.bounds[0]) + mesh.bounds[1]) / 2)})
        linear = renderer.render_linear(state)
    finally:
        renderer.release()
    _finite_bounded(linear)
    assert (linear[..., 3] > 0.5).sum() > 300, "the repaired mesh is drawn"


@pytest.mark.parametrize("passes,light_mode", [("single", "explicit"), ("single", "spheremap"), ("multi", "explicit")])
def test_one_pixel_frame_every_mode(hr, passes, light_mode):
    state = SceneState(paints=["blue-metallic"], viewport=Viewport(width_px=1, height_px=1), passes=passes,
                       light_mode=light_mode)
    _finite_bounded(hr.render_linear(state, size=(1, 1)))
    assert hr.render(state, quality="still").shape == (1, 1, 3)


@pytest.mark.parametrize("paints", [2, 3, 4])
def test_one_pixel_grid(hr, paints):
    # a 1-pixel frame leaves 0-pixel cells in a grid: they are skipped, never divided by
    state = SceneState(paints=["red-solid", "blue-metallic", "red-solid", "blue-metallic"][:paints],
                       layout={"kind": "grid"}, viewport=Viewport(width_px=1, height_px=1))
    frame = hr.render(state, quality="still")
    assert frame.shape == (1, 1, 3)
    _finite_bounded(hr.render_linear(state))


def test_over_cap_viewports_are_refused_naming_the_field(hr):
    for field in ("width_px", "height_px"):
        with pytest.raises(ValidationError, match=field):
            Viewport(**{field: MAX_FRAME_SIDE_PX + 1})
    # devicePixelRatio cannot push a frame over the cap either
    huge = SceneState(viewport=Viewport(width_px=MAX_FRAME_SIDE_PX, height_px=MAX_FRAME_SIDE_PX, device_pixel_ratio=4.0))
    assert Renderer.frame_size(huge, "still") == (MAX_FRAME_SIDE_PX, MAX_FRAME_SIDE_PX)
    # and the explicit-size entry points refuse what the viewport could not ask for
    for size in ((MAX_FRAME_SIDE_PX + 1, 8), (8, 0)):
        with pytest.raises(ValueError, match="size"):
            hr.render_at(SceneState(), size)
        with pytest.raises(ValueError, match="size"):
            hr.render_linear(SceneState(), size)
