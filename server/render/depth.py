"""The depth of an interactive frame, read back for the page's reprojection (docs/api.md, "depth block").

The page redraws the last frame it received for the camera it has now (webui/js/reproject.js)
until the server's frame for that camera arrives; for that it needs, per pixel, how far the
surface is. The renderer already has the depth: the frame's depth renderbuffer (window depth in
[0, 1], the cleared 1.0 where nothing was drawn). It is read at every ``stride``-th pixel
(nearest, at the centre of each ``stride`` x ``stride`` block: never an average across a
silhouette, which would put a point between the car and the wall), turned into linear eye depth
(metres along the view axis) and quantised to 16 bits over the range the frame covers.
"""

from __future__ import annotations

import numpy as np

from server.plan.camera import CameraPlan
from server.stream.frames import DEPTH_BACKGROUND, DepthBlock

#: Depth samples every 4 frame pixels each way: the reprojected error at 6 deg of lag is within
#: 0.13 ΔE00 mean (1.0 p95) of stride 1's on three views, for 14 KiB against 200 KiB
#: (docs/speed-error.md section 6, ``python -m server bench page --reproject``); 8.4 KiB since the
#: block's row-delta encoding (server/stream/frames.py ``pack_codes``).
DEPTH_STRIDE = 4
#: Fewest samples per row: a frame the adaptive interactive scale made small (320 px wide on a
#: loaded machine, server/stream/scale.py) keeps 160 columns (stride 2), not 80 (silhouettes in
#: 8-pixel steps of the page's canvas).
MIN_DEPTH_COLUMNS = 160


def stride_for(width_px: int, largest: int = DEPTH_STRIDE) -> int:
    """The depth stride of a frame ``width_px`` wide: ``largest`` at most, at least
    :data:`MIN_DEPTH_COLUMNS` samples a row where the frame has them."""
    return max(1, min(largest, width_px // MIN_DEPTH_COLUMNS))


def linear_depth(window: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """Window depth in [0, 1] of a gluPerspective projection -> eye depth in metres (inf at 1).

    z_ndc = 2 d - 1; z_eye = 2 n f / (f + n - z_ndc (f - n)).
    """
    ndc = 2.0 * np.asarray(window, np.float64) - 1.0
    with np.errstate(divide="ignore"):
        z = 2.0 * near_m * far_m / (far_m + near_m - ndc * (far_m - near_m))
    return np.where(np.asarray(window) >= 1.0, np.inf, z)


def quantise(z_m: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Linear depth (inf: nothing drawn) -> (u16 codes, z_min_m, z_max_m).

    Codes 0..65534 span [z_min, z_max] linearly; :data:`DEPTH_BACKGROUND` (65535) marks a pixel
    where nothing was drawn. A car 4 m deep gets 0.06 mm steps.
    """
    drawn = np.isfinite(z_m)
    if not drawn.any():
        return np.full(z_m.shape, DEPTH_BACKGROUND, np.uint16), 0.0, 0.0
    lo, hi = float(z_m[drawn].min()), float(z_m[drawn].max())
    span = max(hi - lo, 1e-6)
    codes = np.full(z_m.shape, DEPTH_BACKGROUND, np.uint16)
    codes[drawn] = np.round((z_m[drawn] - lo) / span * (DEPTH_BACKGROUND - 1)).astype(np.uint16)
    return codes, lo, lo + span


def depth_block(window_depth: np.ndarray, camera: CameraPlan, stride: int = DEPTH_STRIDE) -> DepthBlock:
    """The frame's :class:`DepthBlock` from its window depth ``(H, W)`` float32, top row first."""
    h, w = window_depth.shape
    offset = stride // 2
    sampled = window_depth[offset::stride, offset::stride]
    codes, z_min, z_max = quantise(linear_depth(sampled, camera.near_m, camera.far_m))
    return DepthBlock(
        width=codes.shape[1], height=codes.shape[0], stride=stride, frame_width=w, frame_height=h,
        z_min_m=z_min, z_max_m=z_max, view=camera.view, projection=camera.projection, codes=codes,
    )  # fmt: skip
