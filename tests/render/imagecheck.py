"""Image comparison for render tests: ΔE00 statistics, and on failure the actual, expected and a
ΔE heat map written to a temporary folder whose path the assertion prints."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from server.paint import colorimetry


def delta_E_map(actual_display: np.ndarray, expected_display: np.ndarray) -> np.ndarray:
    return colorimetry.delta_E_2000(colorimetry.display_to_lab(actual_display), colorimetry.display_to_lab(expected_display))


def _to8(display: np.ndarray) -> np.ndarray:
    d = np.asarray(display)
    return d if d.dtype == np.uint8 else np.round(np.clip(d, 0.0, 1.0) * 255.0).astype(np.uint8)


def write_failure(name: str, actual: np.ndarray, expected: np.ndarray, delta_E: np.ndarray, mask=None) -> Path:
    """Write actual.png, expected.png and heatmap.png (ΔE 0 black .. 5 and above white)."""
    folder = Path(tempfile.mkdtemp(prefix=f"clearcoat-{name}-"))
    Image.fromarray(_to8(actual)).save(folder / "actual.png")
    Image.fromarray(_to8(expected)).save(folder / "expected.png")
    heat = np.clip(np.nan_to_num(delta_E) / 5.0, 0.0, 1.0)
    if mask is not None:
        heat = np.where(mask, heat, 0.0)
    rgb = np.stack([heat, np.clip(2.0 * heat - 1.0, 0, 1), np.clip(4.0 * heat - 3.0, 0, 1)], axis=-1)
    Image.fromarray(_to8(rgb)).save(folder / "heatmap.png")
    return folder


def assert_delta_E(name: str, actual: np.ndarray, expected: np.ndarray, mask: np.ndarray,
                   mean_max: float, p95_max: float | None = None) -> colorimetry.ErrorStats:
    """Assert mean (and p95) ΔE00 over ``mask``; on failure write the images and name the folder."""
    dE = delta_E_map(actual, expected)
    stats = colorimetry.error_stats(dE, mask)
    ok = stats.pixels > 0 and stats.mean <= mean_max and (p95_max is None or stats.p95 <= p95_max)
    if not ok:
        folder = write_failure(name, actual, expected, dE, mask)
        raise AssertionError(
            f"{name}: ΔE00 mean {stats.mean:.3f} (<= {mean_max}), p95 {stats.p95:.3f} (<= {p95_max}), "
            f"max {stats.max:.2f} over {stats.pixels} px; images in {folder}"
        )
    return stats
