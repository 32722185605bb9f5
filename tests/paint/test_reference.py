"""Reference evaluator: measurement reproduction on a flat panel, the white diffuser, hard G-buffers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.paint import colorimetry, goniometer
from server.paint.geometry import instrument_vectors
from server.paint.reference import GBuffer, display, evaluate, sphere_gbuffer
from server.scene import Light

from tests.paint._truth_fixtures import SAMPLE_ABC, SAMPLE_SGD

D65_CCT_K = 6504.0  # D65's nominal CCT: the light colour is then the measurement white (to 1e-3)


class WhiteLambert:
    model, coat_ior = "white", None

    def reflectance(self, N, V, L):
        return np.ones(np.broadcast_shapes(np.shape(N), np.shape(V), np.shape(L)))

    def to_spec(self):
        return {"model": "white"}


def _light_from(L_world: np.ndarray, irradiance: float = 1.0) -> Light:
    L = L_world / np.linalg.norm(L_world)
    return Light(
        azimuth_deg=math.degrees(math.atan2(L[0], L[2])), elevation_deg=math.degrees(math.asin(L[1])),
        irradiance=irradiance, cct_K=D65_CCT_K,
    )


def _to_world(v: np.ndarray) -> np.ndarray:
    """Sample frame (N = +z) -> a world panel facing +Y: (x, y, z) -> (x, z, -y)... any rotation
    works for an isotropic BRDF; this one is proper (det +1)."""
    return np.array([v[0], v[2], -v[1]])


def _panel_lab(brdf, incidence, aspecular, azimuth, irradiance=1.0):
    N, V, L = instrument_vectors(incidence, aspecular, azimuth)
    gb = GBuffer(position=np.zeros((1, 1, 3)), normal=_to_world(N)[None, None], mask=np.ones((1, 1), bool))
    img = evaluate(gb, brdf, [_light_from(_to_world(L), irradiance)], eye=_to_world(V) * 3.0)
    # C = c E cos(theta_i) R; dividing by the light colour c leaves the geometry under test
    R = img[0, 0] / (irradiance * (N @ L) * colorimetry.cct_to_linear_rgb(D65_CCT_K))
    return colorimetry.linear_rgb_to_lab(R)


@pytest.mark.parametrize("truth", [SAMPLE_ABC, SAMPLE_SGD], ids=["abc", "sgd"])
def test_flat_panel_reproduces_the_virtual_measurement(truth):
    block = goniometer.measure(truth, "MA-T12")
    dE = [
        colorimetry.delta_E_2000(_panel_lab(truth, s.incidence, s.aspecular, s.azimuth, 0.7), np.array([s.L, s.a, s.b]))
        for s in block.samples
    ]
    assert max(dE) < 0.02, dE  # the measurement is rounded to 0.01 in L*, a*, b*


def test_white_lambertian_lit_straight_on_is_one():
    gb = GBuffer(position=np.zeros((2, 2, 3)), normal=np.tile([0.0, 1.0, 0.0], (2, 2, 1)), mask=np.ones((2, 2), bool))
    img = evaluate(gb, WhiteLambert(), [Light(azimuth_deg=0, elevation_deg=90, irradiance=1.0, cct_K=D65_CCT_K)], eye=[0, 5, 5])
    np.testing.assert_allclose(colorimetry.luminance(img), 1.0, atol=1e-9)
    np.testing.assert_allclose(img, 1.0, atol=2e-3)


def test_lights_add_and_scale_with_irradiance_and_cosine():
    gb = GBuffer(position=np.zeros((1, 1, 3)), normal=np.array([[[0.0, 1.0, 0.0]]]), mask=np.ones((1, 1), bool))
    a = Light(azimuth_deg=0, elevation_deg=30, irradiance=2.0, cct_K=D65_CCT_K)  # cos(theta_i) = 0.5
    b = Light(azimuth_deg=90, elevation_deg=90, irradiance=0.5, cct_K=D65_CCT_K)
    img = evaluate(gb, WhiteLambert(), [a, b], view_direction=[0, 1, 0])
    np.testing.assert_allclose(colorimetry.luminance(img), 2.0 * 0.5 + 0.5, atol=1e-9)


def test_nan_and_zero_normals_give_no_nan():
    normal = np.array([[[0, 1, 0], [0, 0, 0]], [[np.nan, 1, 0], [np.inf, 0, 0]]], dtype=float)
    position = np.array([[[0, 0, 0], [0, 0, 0]], [[0, 0, 0], [np.nan, 0, 0]]], dtype=float)
    gb = GBuffer(position=position, normal=normal, mask=np.ones((2, 2), bool))
    img = evaluate(gb, SAMPLE_ABC, [Light(azimuth_deg=10, elevation_deg=60)], eye=[0, 3, 3])
    assert np.all(np.isfinite(img)) and np.all(img >= 0)
    assert np.all(img[0, 1] == 0) and np.all(img[1, 0] == 0)  # zero and NaN normals are not paint
    assert img[0, 0].sum() > 0


def test_environment_term_is_fresnel_times_radiance():
    """The coat term alone (ambient off; tests/paint/test_ambient.py covers the ambient term)."""
    class Uniform:
        def radiance(self, directions, blur_rad=0.0):
            return np.full(np.shape(directions), 2.0)

    gb = sphere_gbuffer(16)
    img = evaluate(gb, SAMPLE_ABC, [], view_direction=[0, 0, 1], environment=Uniform(), ambient=False)
    # no paint given: the truth has no coat, so no environment term
    assert np.all(img == 0)

    class Coated(WhiteLambert):
        coat_ior = 1.5

    img = evaluate(gb, Coated(), [], view_direction=[0, 0, 1], environment=Uniform(), ambient=False)
    centre = img[8, 8]
    np.testing.assert_allclose(centre, 2.0 * 0.04, rtol=0.02)  # F(0) = 0.04 at the sphere's centre


def test_measurement_model_path_matches_truth_at_measured_geometries():
    interpolate = pytest.importorskip("server.paint.interpolate")
    from server.paint.catalog import load_builtin_paints, truth_for

    paint = load_builtin_paints()["silver-metallic"]
    model = interpolate.MeasurementModel.from_paint(paint)
    dE = []
    for s in paint.measurement.multi_angle[0].samples[:11]:  # in-plane MA-T12 geometries
        dE.append(colorimetry.delta_E_2000(_panel_lab(model, s.incidence, s.aspecular, s.azimuth), np.array([s.L, s.a, s.b])))
    assert np.mean(dE) < 0.5 and max(dE) < 1.5, dE
    assert truth_for(paint) is not None


def test_display_is_the_shared_transform():
    img = np.array([[[0.5, 0.2, 0.1], [4.0, 4.0, 4.0]]])
    np.testing.assert_array_equal(display(img), np.round(colorimetry.display_encode(img) * 255).astype(np.uint8))
    assert display(img, bits8=False).dtype == np.float64


def test_sphere_gbuffer_is_a_unit_sphere_facing_the_viewer():
    gb = sphere_gbuffer(64, radius=2.0)
    n = gb.normal[gb.mask]
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    assert np.all(n[:, 2] >= 0)  # every visible normal faces +Z
    np.testing.assert_allclose(gb.position[gb.mask], 2.0 * n)
    assert abs(gb.mask.mean() - math.pi / 4) < 0.02  # disk area / square area


def test_gbuffer_shapes_are_checked():
    with pytest.raises(ValueError, match="gbuffer"):
        GBuffer(position=np.zeros((2, 2, 3)), normal=np.zeros((2, 3, 3)), mask=np.ones((2, 2), bool))
    with pytest.raises(ValueError, match="eye"):
        evaluate(sphere_gbuffer(4), WhiteLambert(), [], eye=[0, 0, 1], view_direction=[0, 0, 1])
