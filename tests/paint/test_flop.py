"""Flop: L*a*b* at the standard angles, the X-Rite flop index, ΔE00 between paints."""

from __future__ import annotations

import numpy as np
import pytest

from server.paint import colorimetry as C
from server.paint.flop import STANDARD_ASPECULAR_DEG, compare, flop_index, flop_report, standard_lab
from tests.paint import synthetic as S


def test_flop_index_formula_and_guards():
    L15, L45, L110 = 120.0, 50.0, 25.0
    assert flop_index(L15, L45, L110) == pytest.approx(2.69 * (L15 - L110) ** 1.11 / L45**0.86, rel=1e-12)
    assert flop_index(40.0, 40.0, 40.0) == 0.0  # a perfectly flat solid
    assert flop_index(30.0, 40.0, 45.0) == 0.0  # lighter at 110 than at 15: guarded, not NaN
    assert np.isfinite(flop_index(50.0, 0.0, 10.0))  # perfect black at 45
    out = flop_index(np.array([120.0, 30.0]), np.array([50.0, 40.0]), np.array([25.0, 45.0]))
    assert out.shape == (2,) and np.all(np.isfinite(out))


def test_standard_lab_is_the_measurement_at_measured_geometries(synthetic):
    """The red solid is in gamut: at its measured 15/45/110 the standard L*a*b* is the file's."""
    paint = synthetic["syn-red-astm3"]
    Lab = standard_lab(paint)
    assert Lab.shape == (6, 3) and np.all(np.isfinite(Lab))
    measured = {s.aspecular: (s.L, s.a, s.b) for s in paint.measurement.multi_angle[0].samples}
    for k, aspecular in enumerate(STANDARD_ASPECULAR_DEG):
        if aspecular in measured:
            assert C.delta_E_2000(Lab[k], measured[aspecular]) < 1e-6


def test_metallic_has_a_large_flop_index_solid_a_small_one(synthetic):
    metallic = flop_report(synthetic["syn-silver-mat12"])
    solid = flop_report(synthetic["syn-red-astm3"])
    assert metallic.flop_index > 8.0 > 2.0 > solid.flop_index >= 0.0
    assert metallic.L_at(15) > metallic.L_at(45) > metallic.L_at(110)
    d = metallic.as_dict()
    assert [g["name"] for g in d["geometries"]] == ["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"]


def test_compare_is_symmetric_with_zero_diagonal(synthetic):
    red = synthetic["syn-red-astm3"]
    lighter = S.make_paint("red-b", "solid", {"multi_angle": [S.multi_angle_block(
        lambda th, td: S.lab_red_solid(th, td) + np.array([2.0, 0.0, 0.0]), S.ASTM_MINIMUM)]})
    out = compare([red, lighter, synthetic["syn-silver-mat12"]])
    dE = np.asarray(out["delta_E"])
    assert dE.shape == (3, 3, 6)
    np.testing.assert_allclose(dE[np.arange(3), np.arange(3)], 0.0, atol=1e-9)
    np.testing.assert_allclose(dE, dE.transpose(1, 0, 2), atol=1e-6)
    # two L* apart at every geometry (flat along theta_d, so at the unmeasured ones too)
    Lab = np.asarray(out["Lab"])
    np.testing.assert_allclose(dE[0, 1], C.delta_E_2000(Lab[0], Lab[1]))
    assert np.all((dE[0, 1] > 1.0) & (dE[0, 1] < 2.5))
    with pytest.raises(ValueError, match="paints: needs at least 2"):
        compare([red])
