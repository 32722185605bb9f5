"""Reading paint colour back from a frame, in perceptual units (colour-science through
server.paint.colorimetry).

The showroom around the car is neutral grey, so the pixels whose chroma C*ab exceeds
CHROMA_MASK are the ones that show a chromatic test paint; their mean a*, b* gives the hue the
viewer sees there.
"""

from __future__ import annotations

import numpy as np

from server.paint.colorimetry import display_to_lab
from tests.webui.paints import TEST_PAINTS, hue_deg

#: C*ab above which a pixel counts as showing paint: the studio's greys stay under ~5, the test
#: paints are at C* 55-70 and keep well over 15 even in shade and under the coat's reflections.
CHROMA_MASK = 15.0
#: How far (deg) the seen hue may be from the paint's measured hue: light colour (5600-7500 K),
#: the environment's reflection and JPEG chroma subsampling turn it by up to ~20 deg; the test
#: paints are 45+ deg apart, so this still tells every pair apart.
HUE_TOLERANCE_DEG = 25.0


def hue_difference(h1: float, h2: float) -> float:
    """Smallest angle between two hue angles, degrees in [0, 180]."""
    d = abs(h1 - h2) % 360.0
    return min(d, 360.0 - d)


def seen_hue(pixels: np.ndarray, region: np.ndarray | None = None) -> tuple[float, int]:
    """Hue angle (deg) of the mean a*, b* over the chromatic pixels of ``region``, and their count."""
    Lab = display_to_lab(pixels)
    chromatic = np.hypot(Lab[..., 1], Lab[..., 2]) > CHROMA_MASK
    if region is not None:
        chromatic &= region
    n = int(chromatic.sum())
    if n == 0:
        return float("nan"), 0
    return hue_deg(float(Lab[..., 1][chromatic].mean()), float(Lab[..., 2][chromatic].mean())), n


def paint_hue(paint_id: str) -> float:
    _, _, a, b = TEST_PAINTS[paint_id]
    return hue_deg(a, b)


def assert_shows(pixels: np.ndarray, paint_id: str, region: np.ndarray | None = None, min_fraction: float = 0.01) -> None:
    """The chromatic pixels of ``region`` show ``paint_id``'s hue, and there are enough of them."""
    h, n = seen_hue(pixels, region)
    total = int(region.sum()) if region is not None else pixels.shape[0] * pixels.shape[1]
    assert n >= min_fraction * total, f"{paint_id}: only {n} of {total} pixels show paint (C* > {CHROMA_MASK})"
    diff = hue_difference(h, paint_hue(paint_id))
    assert diff <= HUE_TOLERANCE_DEG, f"{paint_id}: seen hue {h:.0f} deg, paint's {paint_hue(paint_id):.0f} deg (off by {diff:.0f})"
