"""MeasurementModel / ThetaAlphaModel: exact, bounded, continuous, plausible where unmeasured."""

from __future__ import annotations

import numpy as np
import pytest

from server.paint import colorimetry as C
from server.paint.geometry import angles_from_vectors, inplane_angles
from server.paint.schema import load_paint
from server.paint.interpolate import CONFLICT_DELTA_E, MAX_DENSE_SAMPLES, MeasurementModel, ThetaAlphaModel
from tests.paint import synthetic as S
from tests.paint.conftest import CATALOG_FILES

MODELS = [MeasurementModel, ThetaAlphaModel]
IDS = ["syn-silver-mat12", "syn-red-astm3", "syn-shift-mat6", "syn-gloss-gonio"]


def own_angles(model, samples=None):
    s = samples or model.samples
    return (s.theta_h, s.theta_d) if isinstance(model, MeasurementModel) else (s.theta, s.alpha)


def full_grid(model, n=91):
    """The whole domain, exact end points included: (theta_h, theta_d) in [0, 90]^2 or
    theta in [0, 90] x alpha in [0, 180]."""
    a = np.linspace(0.0, 90.0, n)
    b = np.linspace(0.0, 90.0 if isinstance(model, MeasurementModel) else 180.0, n)
    return np.meshgrid(a, b, indexing="ij")


@pytest.mark.parametrize("model_cls", MODELS)
@pytest.mark.parametrize("pid", IDS)
def test_exact_at_measured_geometries(synthetic, model_cls, pid):
    m = model_cls.from_paint(synthetic[pid])
    rgb = m.reflectance(*own_angles(m))
    dE = C.delta_E_2000(C.linear_rgb_to_lab(rgb, C.D65_10), m.samples.Lab_mapped)
    assert np.max(dE) < 1e-6


@pytest.mark.parametrize("model_cls", MODELS)
@pytest.mark.parametrize("pid", IDS)
def test_no_nan_and_no_overshoot_over_the_whole_domain(synthetic, model_cls, pid):
    m = model_cls.from_paint(synthetic[pid])
    rgb = m.reflectance(*full_grid(m))
    assert np.all(np.isfinite(rgb))
    lo, hi = m.samples.rgb.min(axis=0), m.samples.rgb.max(axis=0)
    assert np.all(rgb >= lo - 1e-9 * (1 + lo)) and np.all(rgb <= hi + 1e-9 * (1 + hi))


@pytest.mark.parametrize("model_cls", MODELS)
@pytest.mark.parametrize("pid", IDS)
def test_continuous_with_bounded_slope(synthetic, model_cls, pid):
    """Halving the step halves the largest jump between neighbours (no discontinuity: a jump
    would stay the same size), in log RGB, along both axes."""
    m = model_cls.from_paint(synthetic[pid])

    def max_jump(n):
        y = np.log(m.reflectance(*full_grid(m, n)) + 1e-4)
        return max(np.abs(np.diff(y, axis=0)).max(), np.abs(np.diff(y, axis=1)).max())

    coarse, fine = max_jump(181), max_jump(361)
    assert fine < 0.65 * coarse or fine < 1e-3


@pytest.mark.parametrize("pid", IDS)
def test_fills_the_measured_flop_range_close_to_the_truth(synthetic, pid):
    """Between the measured geometries (theta_h within the measured range, in plane, 15..60 deg
    incidence) the interpolated colour is near the smooth truth the samples came from."""
    truth = {"syn-silver-mat12": S.lab_metallic, "syn-red-astm3": S.lab_red_solid,
             "syn-shift-mat6": S.lab_colour_shift, "syn-gloss-gonio": S.lab_specular}[pid]
    m = MeasurementModel.from_paint(synthetic[pid])
    I, A = np.meshgrid(np.arange(15.0, 61.0, 5.0), np.arange(-40.0, 111.0, 2.5))
    ok = (np.abs(I - A) < 80) & (np.abs(A) / 2 >= m.samples.theta_h.min()) & (np.abs(A) / 2 <= m.samples.theta_h.max())
    ang = inplane_angles(I[ok], A[ok])
    reference = C.linear_rgb_to_lab(C.lab_to_linear_rgb(truth(ang.theta_h, ang.theta_d)))
    dE = C.delta_E_2000(C.linear_rgb_to_lab(m.reflectance(ang.theta_h, ang.theta_d)), reference)
    assert dE.mean() < 1.0 and np.percentile(dE, 95) < 3.5


def test_single_incidence_is_extrapolated_flat_along_theta_d(synthetic):
    """Three angles at one incidence say nothing about theta_d: away from them along theta_d the
    colour stays the measured flop curve's, which is shape-preserving along theta_h (per
    channel: each stretch between samples stays between them and is monotone)."""
    m = MeasurementModel.from_paint(synthetic["syn-red-astm3"])
    th = np.linspace(0.0, 90.0, 181)
    Lab = np.stack([C.linear_rgb_to_lab(m.reflectance(th, td)) for td in (0.0, 10.0, 45.0, 90.0)])
    assert np.max(C.delta_E_2000(Lab, Lab[:1])) < 1e-6
    # shape-preserving between the measured theta_h: each stretch stays between its end samples
    # and is monotone there (no wiggle the three samples do not have)
    nodes = np.sort(m.samples.theta_h)
    y_nodes = np.log(m.reflectance(nodes, 0.0))
    y = np.log(m.reflectance(th, 0.0))
    for k in range(len(nodes) - 1):
        inside = (th >= nodes[k]) & (th <= nodes[k + 1])
        lo, hi = np.minimum(y_nodes[k], y_nodes[k + 1]), np.maximum(y_nodes[k], y_nodes[k + 1])
        assert np.all(y[inside] >= lo - 1e-9) and np.all(y[inside] <= hi + 1e-9)
        steps = np.diff(y[inside], axis=0) * np.sign(y_nodes[k + 1] - y_nodes[k])
        assert np.all(steps >= -1e-9)


def test_order_of_samples_does_not_matter(synthetic):
    paint = synthetic["syn-silver-mat12"]
    data = paint.model_dump(mode="json")
    data["measurement"]["multi_angle"][0]["samples"].reverse()
    shuffled = MeasurementModel.from_paint(type(paint).model_validate(data))
    m = MeasurementModel.from_paint(paint)
    grid = full_grid(m, 37)
    np.testing.assert_allclose(shuffled.reflectance(*grid), m.reflectance(*grid), rtol=1e-9, atol=1e-12)


def test_duplicates_are_merged_and_conflicts_reported():
    base = S.multi_angle_block(S.lab_red_solid, S.MA_T12_45)
    same = dict(base["samples"][2])  # 45as25 again, identical colour: merged, no conflict
    other = dict(base["samples"][3], L=base["samples"][3]["L"] + 3.0, aspecular=45.02)  # 45as45, 3 L* apart
    base["samples"] += [same, other]
    m = MeasurementModel.from_paint(S.make_paint("dup", "solid", {"multi_angle": [base]}))
    assert len(m.samples) == 6 and sorted(m.samples.count) == [1, 1, 1, 1, 2, 2]
    assert len(m.conflicts) == 1
    conflict = m.conflicts[0]
    assert len(conflict.geometries) == 2
    Lab_a = np.array([base["samples"][3][k] for k in "Lab"])
    expected = C.delta_E_2000(Lab_a, Lab_a + [3.0, 0.0, 0.0])
    assert conflict.delta_E_2000 == pytest.approx(expected, abs=0.05)
    assert conflict.delta_E_2000 > CONFLICT_DELTA_E
    merged = m.samples.Lab[np.flatnonzero(m.samples.count == 2)]
    assert np.any(np.isclose(merged[:, 0], Lab_a[0] + 1.5, atol=1e-9))  # the mean of the two


def test_theta_alpha_has_its_own_conflicts(synthetic):
    """45as15 and 15as-15 both look from 30 deg at 15 deg from the specular: one (theta, alpha)
    point with two colours, but two points in (theta_h, theta_d)."""
    paint = synthetic["syn-silver-mat12"]
    hd, ta = MeasurementModel.from_paint(paint), ThetaAlphaModel.from_paint(paint)
    assert not hd.conflicts
    assert any({"MA-T12 45as15", "MA-T12 15as-15"} <= set(c.geometries) for c in ta.conflicts)
    assert all(c.delta_E_2000 > CONFLICT_DELTA_E for c in ta.conflicts)


def test_specular_L400_and_colours_far_outside_srgb():
    far = S.multi_angle_block(lambda th, td: np.stack([60 + 0 * th, -110 + 0.5 * th, 90 + 0 * th], axis=-1), S.MA_T12_45)
    spec = {"samples": [{"incidence": 45, "reception": 45, "L": 400.0, "a": 0.0, "b": 0.0},
                        {"incidence": 45, "reception": 44, "L": 250.0, "a": 1.0, "b": -2.0},
                        {"incidence": 45, "reception": 0, "L": 30.0, "a": 1.0, "b": -2.0}]}
    for measurement in ({"multi_angle": [far]}, {"goniometric": spec}):
        for cls in MODELS:
            m = cls.from_paint(S.make_paint("hard", "solid", measurement))
            rgb = m.reflectance(*full_grid(m, 61))
            assert np.all(np.isfinite(rgb)) and np.all(rgb >= 0.0)
            assert rgb.max() <= m.samples.rgb.max() * (1 + 1e-9)


@pytest.mark.parametrize("model_cls", MODELS)
def test_nan_and_inf_inputs(synthetic, model_cls):
    m = model_cls.from_paint(synthetic["syn-silver-mat12"])
    out = m.reflectance(np.array([np.nan, 0.0, np.inf, -np.inf]), np.array([10.0, np.nan, 10.0, 10.0]))
    assert np.all(np.isnan(out[:2]))  # NaN in, NaN out, no exception
    assert np.all(np.isfinite(out[2:]))  # +-inf is clipped to the domain's edge
    np.testing.assert_allclose(out[2], m.reflectance(90.0, 10.0))
    np.testing.assert_allclose(out[3], m.reflectance(0.0, 10.0))


def test_viewer_below_the_surface_is_dropped_with_a_reason():
    block = S.multi_angle_block(S.lab_red_solid, S.MA_T12_45)
    # out of plane, 1 deg off the away-from-normal side: 45 + 60 deg puts the viewer below
    block["samples"].append({"incidence": 45, "aspecular": 60, "azimuth": 1.0, "L": 40.0, "a": 50.0, "b": 30.0})
    m = MeasurementModel.from_paint(S.make_paint("below", "solid", {"multi_angle": [block]}))
    assert len(m.samples) == 6 and len(m.dropped) == 1
    assert "below the surface" in m.dropped[0].reason


def test_dense_goniometer_many_samples_stays_exact_and_fast():
    """Over the dense-solve limit (4000) the residual switches to a sparse solve."""
    rows = [(i, r) for i in np.arange(0.0, 70.0, 1.0) for r in np.arange(-70.0, 70.0, 2.5)]  # 3724 geometries
    g = np.array([(i, i - r, 0.0) for i, r in rows])
    Lab = S.sample_at(S.lab_metallic, g)
    samples = [{"incidence": i, "reception": r, "L": float(c[0]), "a": float(c[1]), "b": float(c[2])} for (i, r), c in zip(rows, Lab)]
    m = MeasurementModel.from_paint(S.make_paint("dense", "metallic", {"goniometric": {"samples": samples}}))
    assert len(m.samples) > MAX_DENSE_SAMPLES
    rgb = m.reflectance(m.samples.theta_h, m.samples.theta_d)
    np.testing.assert_allclose(rgb, m.samples.rgb, rtol=1e-6, atol=1e-9)
    assert np.all(np.isfinite(m.reflectance(*full_grid(m, 33))))


@pytest.mark.parametrize("path", CATALOG_FILES, ids=[p.stem for p in CATALOG_FILES])
def test_builtin_paints_follow_their_truth_brdf_where_measured(path):
    """3-D truth, out of plane included: random light and view directions with theta and
    theta_i within the goniometer's 70 deg. The (theta_h, theta_d) model ignores phi_d and only
    knows the sampled geometries, so this is a bound on the whole approach, not on interpolation
    alone (measured worst on the catalog: mean 1.5)."""
    catalog = pytest.importorskip("server.paint.catalog")
    paint = load_paint(path)
    truth = catalog.truth_for(paint)
    if truth is None:
        pytest.skip("no truth BRDF behind this paint")
    rng = np.random.default_rng(11)

    def hemisphere(n):
        z = rng.uniform(np.cos(np.radians(70.0)), 1.0, n)
        phi = rng.uniform(0.0, 2.0 * np.pi, n)
        r = np.sqrt(1.0 - z * z)
        return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)

    V, L = hemisphere(1500), hemisphere(1500)
    N = np.broadcast_to([0.0, 0.0, 1.0], V.shape)
    ang = angles_from_vectors(N, V, L)
    reference = C.linear_rgb_to_lab(C.gamut_map(truth.reflectance(N, V, L)))
    model = MeasurementModel.from_paint(paint)
    dE = C.delta_E_2000(C.linear_rgb_to_lab(model.reflectance(ang.theta_h, ang.theta_d)), reference)
    assert np.all(np.isfinite(dE)) and dE.mean() < 2.0


def test_blocks_under_different_whites_merge_in_the_colour_signal():
    """The same geometry measured under D65 and D50: merged by the mean linear RGB (each block
    converted with its own white), the result lies between the two, and the disagreement the
    white change leaves (Lab's white scaling is not CAT02) is reported when it exceeds 0.1."""
    d65 = S.multi_angle_block(S.lab_red_solid, S.MA_T12_45)
    d50 = dict(S.multi_angle_block(S.lab_red_solid, S.MA_T12_45), illuminant="D50", instrument="second")
    m = MeasurementModel.from_paint(S.make_paint("whites", "solid", {"multi_angle": [d65, d50]}))
    alone = MeasurementModel.from_paint(S.make_paint("d65", "solid", {"multi_angle": [d65]}))
    other = MeasurementModel.from_paint(S.make_paint("d50", "solid", {"multi_angle": [d50]}))
    assert len(m.samples) == 6 and np.all(m.samples.count == 2)
    order = lambda mod: np.argsort(mod.samples.aspecular)  # noqa: E731
    expected = 0.5 * (alone.samples.rgb[order(alone)] + other.samples.rgb[order(other)])
    np.testing.assert_allclose(m.samples.rgb[order(m)], expected, rtol=1e-9)
    for c in m.conflicts:
        assert c.delta_E_2000 > CONFLICT_DELTA_E and any(g.startswith("second ") for g in c.geometries)


def test_one_sample_gives_a_constant_table_and_no_usable_sample_is_an_error():
    one = S.make_paint("one", "solid", {"multi_angle": [{"instrument": "x", "samples": [
        {"incidence": 45, "aspecular": 45, "L": 40.0, "a": 10.0, "b": 1.0}]}]})
    m = MeasurementModel.from_paint(one)
    rgb = m.reflectance(*full_grid(m, 11))
    np.testing.assert_allclose(rgb, np.broadcast_to(m.samples.rgb[0], rgb.shape), rtol=1e-12)
    below = S.make_paint("below-only", "solid", {"multi_angle": [{"instrument": "x", "samples": [
        {"incidence": 45, "aspecular": 60, "azimuth": 1.0, "L": 40.0, "a": 10.0, "b": 1.0}]}]})
    with pytest.raises(ValueError, match="measurement: no usable sample"):
        MeasurementModel.from_paint(below)


@pytest.mark.parametrize("illuminant", ["D65", "D50", "A", "F2", "F11"])
@pytest.mark.parametrize("observer", ["2", "10"])
def test_every_schema_illuminant_and_observer_builds(illuminant, observer):
    block = dict(S.multi_angle_block(S.lab_red_solid, S.ASTM_MINIMUM), illuminant=illuminant, observer=observer)
    m = MeasurementModel.from_paint(S.make_paint("whites", "solid", {"multi_angle": [block]}))
    assert np.all(np.isfinite(m.samples.rgb))
    # the measured L*a*b* comes back under the block's own white
    Lab = C.linear_rgb_to_lab(m.reflectance(m.samples.theta_h, m.samples.theta_d), m.samples.white[0])
    assert np.max(C.delta_E_2000(Lab, m.samples.Lab_mapped)) < 1e-6
