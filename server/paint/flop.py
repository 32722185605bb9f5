"""Flop: L*a*b* at the standard aspecular angles, the X-Rite flop index, ΔE00 between paints.

The standard geometries are the MA-T6 / MA-T12 / BYK-mac i in-plane set at 45 deg incidence:
aspecular -15, 15, 25, 45, 75, 110 deg (ASTM E2194 / E2539). Values come from the paint's
:class:`~server.paint.interpolate.MeasurementModel`, so a paint measured at other geometries (a
goniometer, a 15 deg set) still gets comparable numbers; at a measured geometry they are the
(gamut-mapped) measurement itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from server.paint import colorimetry
from server.paint.geometry import inplane_angles
from server.paint.interpolate import MeasurementModel
from server.paint.schema import PaintFile

STANDARD_INCIDENCE_DEG = 45.0
STANDARD_ASPECULAR_DEG = (-15.0, 15.0, 25.0, 45.0, 75.0, 110.0)


@dataclass(frozen=True)
class FlopReport:
    """A paint at the standard geometries.

    Attributes
    ----------
    aspecular : tuple of float
        Degrees from the specular at 45 deg incidence.
    Lab : ndarray (6, 3)
        CIELAB (D65, 10 deg) of the reflectance factor at each geometry (L* may exceed 100).
    flop_index : float
        X-Rite flop index, >= 0 (solids ~0-2, metallics ~8-20).
    """

    aspecular: tuple[float, ...]
    Lab: np.ndarray
    flop_index: float

    def L_at(self, aspecular: float) -> float:
        return float(self.Lab[self.aspecular.index(float(aspecular)), 0])

    def as_dict(self) -> dict:
        return {
            "incidence_deg": STANDARD_INCIDENCE_DEG,
            "geometries": [
                {"name": f"45as{a:g}", "aspecular_deg": a, "L": float(L), "a": float(A), "b": float(B),
                 "C": float(np.hypot(A, B)), "h_deg": float(np.degrees(np.arctan2(B, A)) % 360.0)}
                for a, (L, A, B) in zip(self.aspecular, self.Lab)
            ],
            "flop_index": self.flop_index,
        }


def flop_index(L15: np.ndarray, L45: np.ndarray, L110: np.ndarray) -> np.ndarray:
    """X-Rite flop index.

    ``FI = 2.69 (L*15 - L*110)^1.11 / L*45^0.86`` (X-Rite, MA-T12 / MA68 documentation).

    The base of the first power is clipped at 0 (a paint that is lighter at 110 than at 15 deg,
    e.g. a reverse-flop pearl, has no flop in this index's sense: FI = 0, not NaN), and L*45 at
    1e-6 so a perfect black gives a large finite index instead of a division by zero.
    """
    # X-Rite flop index: 2.69 * (L15 - L110)^1.11 / L45^0.86
    L15, L45, L110 = (np.asarray(x, dtype=np.float64) for x in (L15, L45, L110))
    return 2.69 * np.maximum(L15 - L110, 0.0) ** 1.11 / np.maximum(L45, 1e-6) ** 0.86


def _model(paint_or_model) -> MeasurementModel:
    if isinstance(paint_or_model, MeasurementModel):
        return paint_or_model
    if isinstance(paint_or_model, PaintFile):
        return MeasurementModel.from_paint(paint_or_model)
    raise TypeError(f"paint: needs a PaintFile or a MeasurementModel, got {type(paint_or_model).__name__}")


def standard_lab(paint_or_model) -> np.ndarray:
    """(6, 3) CIELAB (D65 / 10 deg) at 45 deg incidence, aspecular STANDARD_ASPECULAR_DEG."""
    model = _model(paint_or_model)
    ang = inplane_angles(STANDARD_INCIDENCE_DEG, np.asarray(STANDARD_ASPECULAR_DEG))
    return colorimetry.linear_rgb_to_lab(model.reflectance(ang.theta_h, ang.theta_d), colorimetry.D65_10)


def flop_report(paint_or_model) -> FlopReport:
    """L*a*b* at the standard geometries and the flop index of one paint."""
    Lab = standard_lab(paint_or_model)
    L = dict(zip(STANDARD_ASPECULAR_DEG, Lab[:, 0]))
    return FlopReport(STANDARD_ASPECULAR_DEG, Lab, float(flop_index(L[15.0], L[45.0], L[110.0])))


def compare(paints: list) -> dict:
    """ΔE00 between every pair of paints at each standard geometry (for GET /api/compare).

    Parameters
    ----------
    paints : list of PaintFile or MeasurementModel
        2..4 paints (any number >= 2 works).

    Returns
    -------
    dict
        ``aspecular_deg`` (6,), ``Lab`` (n, 6, 3) and ``delta_E`` (n, n, 6): ΔE00 between paint i
        and paint j at each geometry (symmetric, zero diagonal), as nested lists.
    """
    if len(paints) < 2:
        raise ValueError(f"paints: needs at least 2 to compare, got {len(paints)}")
    Lab = np.stack([standard_lab(p) for p in paints])
    dE = colorimetry.delta_E_2000(Lab[:, None, :, :], Lab[None, :, :, :])
    return {"aspecular_deg": list(STANDARD_ASPECULAR_DEG), "Lab": Lab.tolist(), "delta_E": np.asarray(dE).tolist()}
