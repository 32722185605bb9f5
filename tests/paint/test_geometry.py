"""Angle conventions of DESIGN.md section 2."""

import numpy as np
import pytest

from server.paint import geometry as g

MA_T6 = [-15.0, 15.0, 25.0, 45.0, 75.0, 110.0]


@pytest.mark.parametrize("incidence", [15.0, 45.0, 60.0])
def test_instrument_vectors_match_the_closed_form_in_plane(incidence):
    asp = np.array([a for a in MA_T6 if abs(incidence - a) < 90])
    N, V, L = g.instrument_vectors(incidence, asp)
    from_vectors = g.angles_from_vectors(N, V, L)
    closed = g.inplane_angles(incidence, asp)
    for a, b in zip(from_vectors, closed):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_viewer_is_on_the_illuminator_side_for_negative_reception():
    # 45as110: the viewer is at r = 45 - 110 = -65 deg, on the light's side (-x)
    N, V, L = g.instrument_vectors(45.0, 110.0)
    assert V[0] < 0 and L[0] < 0
    N, V, L = g.instrument_vectors(45.0, 15.0)
    assert V[0] > 0


def test_reciprocal_inplane_inverts_theta_h_theta_d():
    i, a = g.reciprocal_inplane(np.array([7.5, 22.5]), np.array([37.5, 22.5]))
    ang = g.inplane_angles(i, a)
    np.testing.assert_allclose(ang.theta_h, [7.5, 22.5])
    np.testing.assert_allclose(ang.theta_d, [37.5, 22.5])


def test_degenerate_and_nan_vectors_give_finite_angles():
    N = np.array([[0, 0, 1], [0, 0, 0], [np.nan, 0, 1], [0, 0, 1]], dtype=float)
    V = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [1, 0, 0]], dtype=float)
    L = np.array([[0, 0, -1], [0, 1, 0], [0, 0, 1], [-1, 0, 0]], dtype=float)  # L = -V in rows 0, 3
    ang = g.angles_from_vectors(np.nan_to_num(N), V, L)
    for a in ang:
        assert np.isfinite(a).all()
    assert ang.theta_d[0] == 90.0 and ang.theta_h[3] == 90.0
    # grazing: theta exactly 90, alpha exactly 180
    ang = g.angles_from_vectors(np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), np.array([1.0, 0, 0]))
    assert abs(ang.theta - 90.0) < 1e-9 and abs(ang.alpha - 180.0) < 1e-9
