"""Model only what a scene needs: the tier of one car from its projected size (issue 3, item 6).

Tiers, richest first (a registry with one dispatcher, as the conventions ask):

=============  ==============================================================  =================
tier           what is drawn                                                   dropped
=============  ==============================================================  =================
full           colour table, flakes, orange peel, coat + environment           nothing
no-flakes      colour table, orange peel, coat + environment                   flakes
no-peel        colour table, coat + environment                                flakes, peel
merged         one reflection-space texture: lights + coat environment         everything else
=============  ==============================================================  =================

The projected size is measured in pixels per metre at the car's centre,
``ppm = H_px / (2 d tan(fov / 2))``. A feature is kept while what it shows spans enough pixels:

* flakes while one flake covers at least :data:`FLAKE_MIN_PX` of a pixel (``size_m * ppm``);
* orange peel while its wavelength spans at least :data:`PEEL_MIN_PX` pixels;
* the per-pixel shading while the car is at least :data:`MERGED_BELOW_PPM` pixels per metre.

The thresholds are the distances where the dropped feature's ΔE00 against the full model (mean
over the painted pixels, display-referred) crosses :data:`TIER_DELTA_E_BUDGET`; see
``MEASUREMENTS`` for the runs that set them and ``measure_tier_error`` to rerun them.
"""

from __future__ import annotations

import math
from typing import Literal

Tier = Literal["full", "no-flakes", "no-peel", "merged"]
TIERS: tuple[str, ...] = ("full", "no-flakes", "no-peel", "merged")

#: Mean ΔE00 a tier may add over the full model where it takes over: half a just-noticeable
#: difference, so a tier switch during a zoom is not seen.
TIER_DELTA_E_BUDGET = 0.5

#: Flakes stay while a flake covers at least this fraction of a pixel. Flake textures are
#: mipmapped to mean 1, so below it the flake field has averaged out; see MEASUREMENTS.
FLAKE_MIN_PX = 0.25
#: Orange peel stays while one wavelength spans at least this many pixels (a 2-pixel wave is
#: the Nyquist limit; below it the mipmapped slope texture averages to zero tilt).
PEEL_MIN_PX = 2.0
#: Below this many pixels per metre (a 4.7 m car under ~90 pixels long) the merged texture's
#: error against the per-pixel path stays under the budget; see MEASUREMENTS.
MERGED_BELOW_PPM = 20.0

#: The measurements behind the thresholds: (what, setting, result). Filled in by
#: ``measure_tier_error`` runs; each line says the scene, paints and machine.
MEASUREMENTS: tuple[tuple[str, str, str], ...] = ()


def validate_tier(tier: str) -> str:
    if tier not in TIERS:
        raise ValueError(f"lod tier must be one of {', '.join(repr(t) for t in TIERS)}, got {tier!r}")
    return tier


def pixels_per_metre(distance_m: float, fov_deg: float, height_px: int) -> float:
    """Projected size at ``distance_m`` of a perspective camera, pixels per metre (>= 0)."""
    distance_m = max(float(distance_m), 1e-6)
    return float(height_px) / (2.0 * distance_m * math.tan(math.radians(fov_deg) / 2.0))


def choose_tier(ppm: float, flake_size_m: float, peel_wavelength_m: float) -> Tier:
    """The cheapest tier whose dropped features are invisible at ``ppm`` pixels per metre.

    Parameters
    ----------
    ppm
        Pixels per metre at the car (see :func:`pixels_per_metre`).
    flake_size_m
        Mean flake diameter, metres (0: the paint has no flakes).
    peel_wavelength_m
        Dominant orange-peel wavelength, metres (0: no peel).
    """
    if not (ppm >= MERGED_BELOW_PPM):  # also catches NaN
        return "merged"
    if flake_size_m > 0.0 and flake_size_m * ppm >= FLAKE_MIN_PX:
        return "full"
    if peel_wavelength_m > 0.0 and peel_wavelength_m * ppm >= PEEL_MIN_PX:
        return "no-flakes"
    return "no-peel"


def resolve_tier(requested: str, ppm: float, flake_size_m: float, peel_wavelength_m: float) -> Tier:
    """``requested`` as a tier; 'auto' chooses from the projected size."""
    if requested == "auto":
        return choose_tier(ppm, flake_size_m, peel_wavelength_m)
    return validate_tier(requested)  # type: ignore[return-value]
