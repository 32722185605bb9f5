"""Each render path against the reference evaluator on the renderer's own G-buffer (issue 3).

Flakes and orange peel are off (lod 'no-peel': the reference has neither); the environment is
the showroom at each paint's DOI blur. Display-referred ΔE00 over the painted pixels, both sides
through colorimetry.display_encode in float (no 8-bit quantisation in the comparison).
The ambient term is on (the product's default) on both sides; test_paths_without_ambient runs
the lights-only comparison. Tolerances: single-pass explicit mean <= 0.5, p95 <= 1.0 (half a JND on average);
multi-pass against single-pass mean <= 0.3; spheremap and vertex are printed and held only to a
loose bound (mean <= 3), as their error is the point of measuring them.
"""

from __future__ import annotations

import numpy as np
import pytest

from server.paint import colorimetry, environment, reference
from server.paint.interpolate import MeasurementModel
from server.render.gbuffer import render_gbuffer
from server.scene import SceneState, Viewport

from .imagecheck import assert_delta_E

#: 16:9 at 150 rows (267 / 150 >= 16/9): the camera's own vertical fov, so the car and sphere fill
#: the frame as they did at 200 x 150 before narrow viewports kept the 16:9 horizontal fov (the
#: extra columns are background) and docs/renderer.md's accuracy table still applies
SIZE = (267, 150)
#: four built-in paints: a flaked metallic, a solid, a colour-shift (MERL fit) and a silver
PAINTS = ("blue-metallic", "red-solid", "merl-colour-shift", "silver-metallic")
CAMERAS = {
    "sphere": {"distance_m": 2.4, "target_m": (0.0, 0.5, 0.0), "azimuth_deg": 30.0, "elevation_deg": 15.0},
    "car": {"distance_m": 6.5, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 35.0, "elevation_deg": 12.0},
}


def _state(paint: str, mesh: str, passes: str = "single", light_mode: str = "explicit", ambient: bool = True) -> SceneState:
    return SceneState(paints=[paint], mesh=mesh, camera=CAMERAS[mesh], viewport=Viewport(width_px=SIZE[0], height_px=SIZE[1]),
                      passes=passes, light_mode=light_mode, lod="no-peel", ambient=ambient)


def _display(linear: np.ndarray) -> np.ndarray:
    return colorimetry.display_encode(linear[..., :3])


@pytest.mark.parametrize("mesh", ["sphere", "car"])
@pytest.mark.parametrize("paint_id", PAINTS)
def test_paths_against_reference(renderer, mesh, paint_id):
    paint = renderer.paint_file(paint_id)
    single_state = _state(paint_id, mesh)
    gbuffer = render_gbuffer(renderer, single_state, size=SIZE)
    mask = gbuffer.mask
    assert mask.sum() > 500, "the paint should cover a good part of the frame"
    expected_linear = reference.evaluate(gbuffer.for_reference(), MeasurementModel.from_paint(paint), single_state.lights,
                                         eye=gbuffer.eye, paint=paint, environment=environment.load_environment("showroom"))
    expected = colorimetry.display_encode(expected_linear)

    single = _display(renderer.render_linear(single_state, size=SIZE))
    stats = assert_delta_E(f"{mesh}-{paint_id}-single-explicit", single, expected, mask, mean_max=0.5, p95_max=1.0)
    print(f"\n{mesh} {paint_id} single/explicit vs reference: {stats.as_dict()}")

    multi = _display(renderer.render_linear(_state(paint_id, mesh, passes="multi"), size=SIZE))
    stats = assert_delta_E(f"{mesh}-{paint_id}-multi-vs-single", multi, single, mask, mean_max=0.3)
    print(f"{mesh} {paint_id} multi vs single: {stats.as_dict()}")

    for light_mode in ("vertex", "spheremap"):
        approx = _display(renderer.render_linear(_state(paint_id, mesh, light_mode=light_mode), size=SIZE))
        stats = assert_delta_E(f"{mesh}-{paint_id}-{light_mode}", approx, expected, mask, mean_max=3.0)
        print(f"{mesh} {paint_id} single/{light_mode} vs reference: {stats.as_dict()}")


@pytest.mark.parametrize("mesh", ["sphere", "car"])
def test_paths_without_ambient(renderer, mesh):
    """SceneState.ambient False and reference.evaluate(ambient=False): the lights-only comparison
    keeps the single-pass and multi-pass budgets, and the merged tier (ambient baked into its map
    when on) is darker without it."""
    paint_id = "silver-metallic"
    paint = renderer.paint_file(paint_id)
    state = _state(paint_id, mesh, ambient=False)
    gbuffer = render_gbuffer(renderer, state, size=SIZE)
    expected = colorimetry.display_encode(reference.evaluate(
        gbuffer.for_reference(), MeasurementModel.from_paint(paint), state.lights, eye=gbuffer.eye, paint=paint,
        environment=environment.load_environment("showroom"), ambient=False))
    single = _display(renderer.render_linear(state, size=SIZE))
    assert_delta_E(f"{mesh}-{paint_id}-single-no-ambient", single, expected, gbuffer.mask, mean_max=0.5, p95_max=1.0)
    multi = _display(renderer.render_linear(_state(paint_id, mesh, passes="multi", ambient=False), size=SIZE))
    assert_delta_E(f"{mesh}-{paint_id}-multi-no-ambient", multi, single, gbuffer.mask, mean_max=0.3)
    merged = [renderer.render_linear(state.model_copy(update={"lod": "merged", "ambient": a}), size=SIZE)[..., :3]
              for a in (False, True)]
    assert merged[1][gbuffer.mask].mean() > merged[0][gbuffer.mask].mean() * 1.1


def test_display_frame_matches_linear_frame(renderer):
    """The GLSL display transform mirrors colorimetry.display_encode: the 8-bit frame equals the
    float display of the linear frame to within rounding (1 code value, ΔE00 well below 0.5)."""
    state = _state("candy-red", "sphere")
    # the interactive tier (half the viewport, no MSAA) renders SIZE from a viewport twice as big
    state_1x = state.model_copy(update={"viewport": Viewport(width_px=SIZE[0] * 2, height_px=SIZE[1] * 2)})
    frame = renderer.render(state_1x, quality="interactive", labels=False)
    linear = renderer.render_linear(state, size=SIZE)
    expected = np.round(_display(linear) * 255.0)
    diff = np.abs(frame.astype(np.float64) - expected)
    assert frame.shape == (SIZE[1], SIZE[0], 3)
    assert diff.max() <= 1.0, f"display pass differs from colorimetry.display_encode by {diff.max()} code values"


def test_multi_pass_with_orange_peel_and_flakes_matches_single_pass(renderer):
    """Full tier (peel and flakes on) close to a panel: the paper's emboss passes and the
    particles x correction passes stay mean-neutral against the single pass's perturbed normal
    and flake factor (mean ΔE00 <= 0.3, the multi-vs-single budget)."""
    camera = {"distance_m": 0.6, "azimuth_deg": 20.0, "elevation_deg": 10.0, "target_m": (0.0, 0.6, 0.0)}
    states = [SceneState(paints=["blue-metallic"], mesh="panel", camera=camera, passes=passes, lod="full",
                         viewport=Viewport(width_px=SIZE[0], height_px=SIZE[1])) for passes in ("single", "multi")]
    single, multi = (_display(renderer.render_linear(state, size=SIZE)) for state in states)
    mask = render_gbuffer(renderer, states[0], size=SIZE).mask
    stats = assert_delta_E("panel-full-multi-vs-single", multi, single, mask, mean_max=0.3)
    print(f"\npanel full tier multi vs single: {stats.as_dict()}")
