"""Analytic measurement truths: smooth L*a*b* functions of (theta_h, theta_d) sampled at real
instrument geometries and written as the measurement blocks an instrument would give.

The virtual goniometer (:mod:`server.paint.goniometer`) measures a full BRDF; these truths are
colour directly, for cases a BRDF would make awkward to hit exactly: L* 400 in a 1.5 deg lobe, a
colour far outside sRGB, three angles only. The numerical hard cases
(:mod:`server.render.hardcases`) and the colour-table tests (tests/paint/synthetic.py) build their
paints from them. A truth maps (theta_h, theta_d) in degrees to (..., 3) CIELAB; geometries are
(incidence, aspecular, azimuth) in degrees (:func:`server.paint.geometry.instrument_vectors`).
"""

from __future__ import annotations

import numpy as np

from .geometry import angles_from_vectors, instrument_vectors
from .schema import PaintFile, parse_paint

#: X-Rite MA-T12's in-plane geometries at 45 deg incidence.
MA_T12_45 = [(45, a, 0) for a in (-15, 15, 25, 45, 75, 110)]
#: ASTM E2194's minimum three-angle set.
ASTM_MINIMUM = [(45, a, 0) for a in (15, 45, 110)]


def lab_red_solid(theta_h, theta_d):
    """A red solid: a small gloss rise at the specular, a weak theta_d dependence."""
    L = 38.0 + 10.0 * np.exp(-theta_h / 6.0) - 0.03 * theta_d
    return np.stack([L, 55.0 - 0.05 * theta_h, 32.0 + 0 * L], axis=-1)


def lab_specular(theta_h, theta_d):
    """A glossy metallic measured through the specular: L* 400 at theta_h = 0, in a 1.5 deg lobe."""
    L = 30.0 + 370.0 * np.exp(-((theta_h / 1.5) ** 2)) + 90.0 * np.exp(-theta_h / 8.0)
    return np.stack([np.minimum(L, 400.0), 2.0 + 0 * L, -8.0 + 0.1 * theta_h], axis=-1)


def lab_far_out_of_gamut(theta_h, theta_d):
    """L* 60, a* -110, b* 90: a green far outside sRGB."""
    return np.stack([60 + 0 * theta_h, -110 + 0.5 * theta_h, 90 + 0 * theta_h], axis=-1)


def sample_at(truth, geometries) -> np.ndarray:
    """The truth's L*a*b* at each (incidence, aspecular, azimuth), (N, 3)."""
    g = np.asarray(geometries, dtype=float)
    ang = angles_from_vectors(*instrument_vectors(g[:, 0], g[:, 1], g[:, 2]))
    return truth(ang.theta_h, ang.theta_d)


def multi_angle_block(truth, geometries, instrument: str = "MA-T12") -> dict:
    """A multi-angle instrument's block (L*a*b* to 3 decimals, as instruments export them)."""
    samples = [{"incidence": i, "aspecular": a, "azimuth": z,
                "L": round(float(c[0]), 3), "a": round(float(c[1]), 3), "b": round(float(c[2]), 3)}
               for (i, a, z), c in zip(geometries, sample_at(truth, geometries))]
    return {"instrument": instrument, "samples": samples}


def goniometric_block(truth, incidences=(10, 30, 50, 70)) -> dict:
    """A goniometric table: reception in 10 deg steps, 1 deg near the specular (the paper's goniometer)."""
    rows = []
    for i in incidences:
        for r in sorted(set(range(-70, 71, 10)) | set(range(i - 6, i + 7, 1)) | {i - 15, i - 25}):
            if -90 < r < 90:
                rows.append((i, r))
    Lab = sample_at(truth, np.array([(i, i - r, 0.0) for i, r in rows]))
    return {"samples": [{"incidence": i, "reception": r, "L": float(c[0]), "a": float(c[1]), "b": float(c[2])}
                        for (i, r), c in zip(rows, Lab)]}


def make_paint(pid: str, kind: str, measurement: dict, citation: str, **extra) -> PaintFile:
    """A validated paint of ``measurement`` (metallics and pearls get a small flake layer)."""
    data = {"id": pid, "name": pid.replace("-", " "), "kind": kind, "measurement": measurement,
            "source": {"kind": "layered-model", "citation": citation}}
    if kind in ("metallic", "pearl"):
        data["flakes"] = {"size_um": 15.0, "coverage": 0.3, "sparkle": 1.0}
    data.update(extra)
    return parse_paint(data)
