"""Synthetic measurement sets for the colour-table tests: analytic 'truth' colours sampled at
real instrument geometries (X-Rite MA-T12, ASTM E2194 three-angle, a goniometer), turned into
validated PaintFiles. The truths are smooth functions of (theta_h, theta_d) with the shape of
real paints: a flop curve falling from the specular, a weak theta_d dependence."""

from __future__ import annotations

import numpy as np

from server.paint.geometry import angles_from_vectors, instrument_vectors
from server.paint.schema import PaintFile, parse_paint

MA_T12_45 = [(45, a, 0) for a in (-15, 15, 25, 45, 75, 110)]
MA_T12_15 = [(15, a, 0) for a in (-45, -15, 15, 45, 80)]
MA_T12_OUT = [(45, 60, -125.3), (45, 60, 125.3), (45, 25, -90), (45, 25, 90),
              (15, 46.9, -104.5), (15, 46.9, 104.5), (15, 38.3, -43), (15, 38.3, 43)]
ASTM_MINIMUM = [(45, a, 0) for a in (15, 45, 110)]


def lab_metallic(theta_h, theta_d, L_face=150.0, L_flop=25.0, a0=-1.0, b0=-3.0):
    """A silver-like flop: L* from ~L_face near the specular to ~L_flop far from it."""
    L = L_flop + (L_face - L_flop) * np.exp(-theta_h / 10.0) * (1.0 - 0.12 * np.sin(np.radians(theta_d)))
    return np.stack([L, a0 + 0 * L + 0.02 * theta_h, b0 - 0.03 * theta_h], axis=-1)


def lab_red_solid(theta_h, theta_d):
    L = 38.0 + 10.0 * np.exp(-theta_h / 6.0) - 0.03 * theta_d
    return np.stack([L, 55.0 - 0.05 * theta_h, 32.0 + 0 * L], axis=-1)


def lab_colour_shift(theta_h, theta_d):
    """Hue turns ~120 deg from face to flop, chroma 70: greens and cyans far outside sRGB."""
    h = np.radians(150.0 + 2.5 * theta_h)
    L = 30.0 + 50.0 * np.exp(-theta_h / 14.0)
    return np.stack([L, 70.0 * np.cos(h), 70.0 * np.sin(h)], axis=-1)


def lab_specular(theta_h, theta_d):
    """A glossy metallic measured through the specular: L* 400 at theta_h = 0."""
    L = 30.0 + 370.0 * np.exp(-((theta_h / 1.5) ** 2)) + 90.0 * np.exp(-theta_h / 8.0)
    return np.stack([np.minimum(L, 400.0), 2.0 + 0 * L, -8.0 + 0.1 * theta_h], axis=-1)


def sample_at(truth, geometries):
    g = np.asarray(geometries, dtype=float)
    ang = angles_from_vectors(*instrument_vectors(g[:, 0], g[:, 1], g[:, 2]))
    return truth(ang.theta_h, ang.theta_d)


def multi_angle_block(truth, geometries, instrument="MA-T12"):
    Lab = sample_at(truth, geometries)
    samples = [
        {"incidence": i, "aspecular": a, "azimuth": z, "L": round(float(c[0]), 3), "a": round(float(c[1]), 3), "b": round(float(c[2]), 3)}
        for (i, a, z), c in zip(geometries, Lab)
    ]
    return {"instrument": instrument, "samples": samples}


def goniometric_block(truth, incidences=(10, 30, 50, 70)):
    rows = []
    for i in incidences:
        recs = set(range(-70, 71, 10)) | set(range(i - 6, i + 7, 1)) | {i - 15, i - 25}
        for r in sorted(recs):
            if -90 < r < 90:
                rows.append((i, r))
    g = np.array([(i, i - r, 0.0) for i, r in rows])
    Lab = sample_at(truth, g)
    return {"samples": [{"incidence": i, "reception": r, "L": float(c[0]), "a": float(c[1]), "b": float(c[2])} for (i, r), c in zip(rows, Lab)]}


def make_paint(pid, kind, measurement, **extra) -> PaintFile:
    data = {
        "id": pid,
        "name": pid.replace("-", " "),
        "kind": kind,
        "source": {"kind": "layered-model", "citation": "synthetic test truth (tests/paint/synthetic.py)"},
        "measurement": measurement,
    }
    if kind in ("metallic", "pearl"):
        data["flakes"] = {"size_um": 15.0, "coverage": 0.3, "sparkle": 1.0}
    data.update(extra)
    return parse_paint(data)


def synthetic_paints() -> dict[str, PaintFile]:
    """Four paints covering the measurement layouts the catalog uses."""
    return {
        "syn-silver-mat12": make_paint(
            "syn-silver-mat12", "metallic",
            {"multi_angle": [multi_angle_block(lab_metallic, MA_T12_45 + MA_T12_15 + MA_T12_OUT)]}),
        "syn-red-astm3": make_paint(
            "syn-red-astm3", "solid", {"multi_angle": [multi_angle_block(lab_red_solid, ASTM_MINIMUM, "MA68")]}),
        "syn-shift-mat6": make_paint(
            "syn-shift-mat6", "colour-shift", {"multi_angle": [multi_angle_block(lab_colour_shift, MA_T12_45, "MA-T6")]}),
        "syn-gloss-gonio": make_paint(
            "syn-gloss-gonio", "metallic", {"goniometric": goniometric_block(lab_specular)}),
    }
