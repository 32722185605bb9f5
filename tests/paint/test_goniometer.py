"""Virtual goniometer and the out-of-plane azimuth convention of geometry.instrument_vectors."""

from __future__ import annotations

import numpy as np
import pytest

from server.paint import colorimetry, goniometer
from server.paint.geometry import angles_from_vectors, inplane_angles, instrument_vectors
from server.paint.schema import GoniometricTable, MultiAngleSet

from tests.paint._truth_fixtures import SAMPLE_ABC


def _polar_azimuth(V):
    return np.degrees(np.arccos(V[..., 2])), np.degrees(np.arctan2(V[..., 1], V[..., 0]))


@pytest.mark.parametrize(
    "g45, g15",
    [((45.0, 60.0, 125.3), (15.0, 46.9, 104.5)), ((45.0, 25.0, 90.0), (15.0, 38.3, 43.0)),
     ((45.0, 60.0, -125.3), (15.0, 46.9, -104.5)), ((45.0, 25.0, -90.0), (15.0, 38.3, -43.0))],
)
def test_ma_t12_out_of_plane_names_share_the_instruments_detectors(g45, g15):
    # The MA-T12 has fixed detectors and two illuminators (45 and 15 deg, same side); each 15 deg
    # out-of-plane name is one of the 45 deg detectors, as the in-plane 45as-15 / 15as-45 are.
    _, V45, _ = instrument_vectors(*g45)
    _, V15, _ = instrument_vectors(*g15)
    gap = np.degrees(np.arccos(np.clip(V45 @ V15, -1, 1)))
    assert gap < 0.2


def test_45as25az90_lands_on_the_detector_at_50_deg_azimuth_33():
    N, V, L = instrument_vectors(45.0, 25.0, 90.0)
    polar, azimuth = _polar_azimuth(V)
    assert abs(polar - 50.1) < 0.2 and abs(azimuth - 33.4) < 0.2
    # still 25 deg from the specular direction, and out of the plane of illumination
    S = np.array([np.sin(np.radians(45)), 0, np.cos(np.radians(45))])
    np.testing.assert_allclose(np.degrees(np.arccos(V @ S)), 25.0, atol=1e-9)
    _, V60, _ = instrument_vectors(45.0, 60.0, 125.3)
    assert abs(_polar_azimuth(V60)[0] - 45.0) < 0.1  # not the grazing 90 deg of the other sign


def test_in_plane_sets_share_detectors_between_illuminators():
    _, Va, _ = instrument_vectors(45.0, -15.0)
    _, Vb, _ = instrument_vectors(15.0, -45.0)
    np.testing.assert_allclose(Va, Vb, atol=1e-12)


def test_azimuth_180_is_the_in_plane_point_toward_the_normal():
    a = instrument_vectors(45.0, 30.0, 180.0)[1]
    b = instrument_vectors(45.0, 30.0, 0.0)[1]
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_goniometer_set_follows_the_paper():
    pairs = goniometer.goniometer_geometries()
    incidences = sorted({i for i, _ in pairs})
    assert incidences == [float(x) for x in range(0, 71, 10)]
    at40 = sorted(r for i, r in pairs if i == 40)
    assert set(range(35, 46)) <= set(at40)  # 1 deg steps near the specular (r = i)
    assert {-70.0, 70.0} <= set(at40)
    assert all(abs(r) < 90 for _, r in pairs) and len(pairs) == len(set(pairs))


def test_measure_goniometric_table_reproduces_the_truth():
    table = goniometer.measure(SAMPLE_ABC, "goniometer")
    assert isinstance(table, GoniometricTable)
    s = [x for x in table.samples if x.incidence == 40 and x.reception == 40 - 30][0]  # as = 30
    N, V, L = instrument_vectors(40.0, 30.0)
    expected = colorimetry.linear_rgb_to_lab(SAMPLE_ABC.reflectance(N, V, L))
    assert colorimetry.delta_E_2000(np.array([s.L, s.a, s.b]), expected) < 0.02


def test_measure_ma_t12_has_names_and_out_of_plane_points():
    block = goniometer.measure(SAMPLE_ABC, "MA-T12")
    assert isinstance(block, MultiAngleSet) and len(block.samples) == 19
    names = {s.name for s in block.samples}
    assert {"45as-15", "45as110", "15as80", "45as25az90", "15as46.9az-104.5"} <= names
    by_name = {s.name: s for s in block.samples}
    # mirror-symmetric out-of-plane pairs read the same on an isotropic paint
    assert abs(by_name["45as25az90"].L - by_name["45as25az-90"].L) < 1e-6
    # flop: the near-specular angle is far lighter than the flop angle
    assert by_name["45as15"].L > 2 * by_name["45as110"].L


def test_measure_rejects_unknown_sets():
    with pytest.raises(ValueError, match="geometry_set"):
        goniometer.measure(SAMPLE_ABC, "MA-T99")


def test_in_plane_vectors_still_match_the_closed_form():
    asp = np.array([-15.0, 15.0, 25.0, 45.0, 75.0, 110.0])
    N, V, L = instrument_vectors(45.0, asp)
    for a, b in zip(angles_from_vectors(N, V, L), inplane_angles(45.0, asp)):
        np.testing.assert_allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("name, count", [("ASTM-E2194", 3), ("MA68", 5), ("BYK-mac-i", 6), ("MA-T6", 6), ("MA-T12-in-plane", 11)])
def test_every_named_set_measures(name, count):
    block = goniometer.measure(SAMPLE_ABC, name)
    assert len(block.samples) == count and all(np.isfinite([s.L, s.a, s.b]).all() for s in block.samples)
    assert block.illuminant == "D65" and block.observer == "10"
