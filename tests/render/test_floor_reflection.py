"""The car in the floor: the planar reflection of a polished floor (server/render/passes/reflection.py).

Frames are the product's own (the studio stage, a dark grey floor, at 320 x 180 still quality,
a low camera so the floor shows in front of the car). Measured values (2-core AMD EPYC, loaded,
Mesa llvmpipe) are in the comments.
"""

from __future__ import annotations

import numpy as np

from server.paint import colorimetry
from server.plan.camera import look_at, perspective
from server.render import stage
from server.render.passes.reflection import ReflectionPass, mirrored_view, oblique_projection
from server.scene import Camera, SceneState, Stage, Viewport

from .test_stage import SIZE, _floor_points, _state, reflection_input

LOW = Camera(elevation_deg=8.0, distance_m=8.0)
W = np.asarray(colorimetry.LUMINANCE_WEIGHTS)
#: The default view's floor where the car is seen in it, 1280 x 720: mean ΔE00 of the frame with
#: the car in the floor against without, the reflection at 0.35 and at 0.5 of the frame; and the
#: fix's change at 0.5 (measured, 120,674 px).
MEASURED_035, MEASURED_05, MEASURED_05_CHANGE = 4.48, 4.50, 0.00043


def test_oblique_near_plane_clips_below_the_floor():
    view = mirrored_view(look_at((3.0, 1.5, 6.0), (0.0, 0.5, 0.0)))
    P = oblique_projection(perspective(35.0, 16 / 9, 0.5, 30.0), view)
    points = np.array([[0.0, 0.2, 0.0, 1.0], [0.5, 1.0, -1.0, 1.0], [0.0, -0.05, 0.0, 1.0], [1.0, -0.3, 1.0, 1.0]])
    clip = points @ (P @ view).T
    z = clip[:, 2] / clip[:, 3]
    assert np.all((z[:2] > -1.0) & (z[:2] < 1.0)), z  # above the floor: kept
    assert np.all(z[2:] < -1.0), z                      # below it: in front of the near plane


def _floors(renderer, paint: str, roughness: float):
    state = _state(camera=LOW, paints=[paint], stage=Stage(kind="studio", floor_roughness=roughness))
    car = reflection_input(renderer, state)
    linear, x, d, _ = _floor_points(renderer, state)
    floor = (linear[..., 3] < 1e-3) & np.isfinite(x[..., 0])
    return linear[..., :3] @ W, car[..., 3], floor, x, d


def test_a_bright_car_is_seen_mirrored_in_the_floor(renderer):
    Y_white, a, floor, x, d = _floors(renderer, "white-solid", 0.0)
    Y_black, _, _, _, _ = _floors(renderer, "black-solid", 0.0)
    seen = floor & (a > 0.5)
    assert seen.sum() > 1500  # measured 5,226 px of floor show the car
    # mirrored: the mirror ray from each of those floor points goes on to the car's bounds
    lo, hi = renderer.mesh("car").bounds
    xs, R = x[seen], d[seen] * [1.0, -1.0, 1.0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (np.asarray(lo) - xs) / R, (np.asarray(hi) - xs) / R
        t_in = np.nanmax(np.minimum(t1, t2), axis=-1)
        t_out = np.nanmin(np.maximum(t1, t2), axis=-1)
    assert (t_out >= np.maximum(t_in, 0.0)).mean() > 0.98  # measured 1.0
    # a white car puts light in the floor under it that a black one does not: measured median
    # +0.031 (22 % of the floor there), and nothing changes away from the car's reflection
    dY = Y_white - Y_black
    assert np.median(dY[seen]) > 0.01 and np.median(dY[seen] / Y_black[seen]) > 0.08
    assert np.abs(dY[floor & (a < 1e-4)]).max() < 1e-3  # measured 0


def test_the_reflection_softens_with_roughness(renderer):
    def sharpness(roughness):
        Y_white, _, floor, _, _ = _floors(renderer, "white-solid", roughness)
        Y_black, _, _, _, _ = _floors(renderer, "black-solid", roughness)
        dY = Y_white - Y_black  # the car's reflection alone
        both = floor[1:] & floor[:-1]
        return np.abs(np.diff(dY, axis=0))[both].mean(), np.percentile(dY[floor], 99.5)

    (g0, p0), (g6, p6) = sharpness(0.0), sharpness(0.6)
    # measured gradient 1.4e-3 -> 2.3e-4 (0.16x), peak 0.17 -> 0.044 (0.26x)
    assert g6 < 0.5 * g0 and p6 < 0.6 * p0, (g0, g6, p0, p6)


def test_no_car_in_a_floor_that_does_not_reflect(renderer):
    # the ground dome (a photographed ground has its own reflections) and stage 'off'
    for state in (_state(environment="overcast"), _state(stage=Stage(kind="off"))):
        on = renderer.render_linear(state, size=SIZE)
        renderer.stage.car_reflection = False
        try:
            off = renderer.render_linear(state, size=SIZE)
        finally:
            renderer.stage.car_reflection = True
        assert np.array_equal(on, off)


def test_the_interactive_variant_puts_the_car_in_the_floor_too(renderer):
    # not the product's choice (its cost, docs/stage.md): the variant still has to work
    frames = {}
    for paint, on in (("white-solid", False), ("white-solid", True), ("black-solid", True)):
        state = _state(camera=LOW, paints=[paint], stage=Stage(kind="studio", floor_roughness=0.0))
        renderer.stage.interactive_reflection = on
        try:
            frames[paint, on] = renderer.render(state, "interactive").astype(np.float64)
        finally:
            renderer.stage.interactive_reflection = False
    h = frames["white-solid", True].shape[0]
    lower = slice(h // 2, None)
    changed = np.abs(frames["white-solid", True] - frames["white-solid", False]).max(axis=-1)[lower] > 8
    # measured 1,481 px of the 160 x 90 frame's lower half (the floor under the car)
    assert changed.sum() > 300
    # and it is the car that changed them: a white car's floor is brighter there than a black
    # car's, measured by 9.9 code values on average
    Y = {key: frame[lower] @ np.asarray(W) for key, frame in frames.items()}
    assert (Y["white-solid", True] - Y["black-solid", True])[changed].mean() > 5


def test_each_eye_and_each_grid_cell_has_the_car_in_its_floor(renderer):
    for layout, cells in (("stereo-side-by-side", 2), ("grid", 2)):
        state = _state(camera=LOW, paints=["white-solid", "white-solid"][: 2 if layout == "grid" else 1],
                       layout={"kind": layout}, stage=Stage(kind="studio", floor_roughness=0.0))
        frames = []
        for on in (True, False):
            renderer.stage.car_reflection = on
            try:
                frames.append(renderer.render_linear(state, size=SIZE)[..., :3])
            finally:
                renderer.stage.car_reflection = True
        changed = np.abs(frames[0] - frames[1]).max(axis=-1) > 1e-3
        for cell in renderer.last_plan.cells[:cells]:
            x, y, w, h = cell.scissor
            rows = slice(SIZE[1] - (y + h), SIZE[1] - y)  # GL rows from the bottom
            # measured 1,417-1,435 px a cell (160 x 180 cells of a 320 x 180 frame)
            assert changed[rows, x:x + w].sum() > 500, (layout, cell.scissor)


def _last_mip_as_mean(monkeypatch):
    """The reflection's "whole mean" as it was before the fix: the distance mip chain's 1 x 1 level
    (what ``textureLod(u_reflection_distance, uv, 16.0)`` read), copied into the mean target."""
    reduce = ReflectionPass._reduce

    def last_level(self, distance):
        mean = reduce(self, distance)
        level = int(np.log2(max(distance.size)))
        mean.write(np.frombuffer(distance.read(level=level), np.float16).astype(np.float32).tobytes())
        return mean

    monkeypatch.setattr(ReflectionPass, "_reduce", last_level)


def test_the_car_is_in_the_floor_at_any_reflection_scale(renderer, monkeypatch):
    # the product's default view at 1280 x 720, the reflection at 0.35 of it (448 x 252) and at
    # the product's 0.5 (640 x 360): at 0.35 the mip chain's last level had missed the car (its
    # reflection lies in the texture's bottom rows; Mesa's 3 -> 1 reduction keeps the middle
    # one), so the floor drew none
    state = SceneState(viewport=Viewport(width_px=1280, height_px=720))
    size = (1280, 720)
    renderer.stage.car_reflection = False
    try:
        off = renderer.render_linear(state, size=size)
    finally:
        renderer.stage.car_reflection = True
    seen = (off[..., 3] < 1e-3) & (reflection_input(renderer, state, size)[..., 3] > 0.5)
    assert seen.sum() > 50_000  # measured 120,674 px of floor show the car at 0.5

    def frame(scale, old=False):
        with monkeypatch.context() as patch:
            patch.setattr(stage, "REFLECTION_SCALE", scale)
            if old:
                _last_mip_as_mean(patch)
            return renderer.render_linear(state, size=size)

    def delta_E(a, b):
        return colorimetry.image_delta_E(colorimetry.display_encode(a[..., :3]), colorimetry.display_encode(b[..., :3]),
                                         seen)

    for scale, measured in ((0.35, MEASURED_035), (0.5, MEASURED_05)):
        against_off = delta_E(frame(scale), off)
        assert 0.5 * measured < against_off.mean < 2.0 * measured, (scale, against_off)
    # before the fix: no car in the floor at 0.35, the frame without it but for rounding
    # (F (0 + Env ao) against F Env ao in the half-float target: measured max 1 ulp)
    old = delta_E(frame(0.35, old=True), off)
    assert old.mean < 0.01
    # and at the product's 0.5 the fix changes next to nothing (max 0.06): the "beyond the car"
    # term (1 % of the blur's distance estimate) is now the true mean, not the last level's sample
    assert delta_E(frame(0.5), frame(0.5, old=True)).mean < 3 * MEASURED_05_CHANGE
