"""Synthetic measurement sets for the colour-table tests: analytic 'truth' colours sampled at
real instrument geometries (X-Rite MA-T12, ASTM E2194 three-angle, a goniometer), turned into
validated PaintFiles. The truths are smooth functions of (theta_h, theta_d) with the shape of
real paints: a flop curve falling from the specular, a weak theta_d dependence."""

from __future__ import annotations

import numpy as np

from server.paint.analytic import (ASTM_MINIMUM, MA_T12_45, goniometric_block, lab_red_solid, lab_specular,
                                   multi_angle_block, sample_at)
from server.paint.analytic import make_paint as _make_paint
from server.paint.schema import PaintFile

__all__ = ["ASTM_MINIMUM", "MA_T12_45", "MA_T12_15", "MA_T12_OUT", "goniometric_block", "lab_colour_shift", "lab_metallic",
           "lab_red_solid", "lab_specular", "make_paint", "multi_angle_block", "sample_at", "synthetic_paints"]

MA_T12_15 = [(15, a, 0) for a in (-45, -15, 15, 45, 80)]
MA_T12_OUT = [(45, 60, -125.3), (45, 60, 125.3), (45, 25, -90), (45, 25, 90),
              (15, 46.9, -104.5), (15, 46.9, 104.5), (15, 38.3, -43), (15, 38.3, 43)]


def lab_metallic(theta_h, theta_d, L_face=150.0, L_flop=25.0, a0=-1.0, b0=-3.0):
    """A silver-like flop: L* from ~L_face near the specular to ~L_flop far from it."""
    L = L_flop + (L_face - L_flop) * np.exp(-theta_h / 10.0) * (1.0 - 0.12 * np.sin(np.radians(theta_d)))
    return np.stack([L, a0 + 0 * L + 0.02 * theta_h, b0 - 0.03 * theta_h], axis=-1)


def lab_colour_shift(theta_h, theta_d):
    """Hue turns ~120 deg from face to flop, chroma 70: greens and cyans far outside sRGB."""
    h = np.radians(150.0 + 2.5 * theta_h)
    L = 30.0 + 50.0 * np.exp(-theta_h / 14.0)
    return np.stack([L, 70.0 * np.cos(h), 70.0 * np.sin(h)], axis=-1)


def make_paint(pid, kind, measurement, **extra) -> PaintFile:
    return _make_paint(pid, kind, measurement, "synthetic test truth (tests/paint/synthetic.py)", **extra)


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
