"""Bytes of the depth block the page gets with each interactive frame, by encoding (docs/api.md,
"depth block"), over an orbit of the bench car.

    python tools/depth_block_bytes.py [--steps 24]

The default state's interactive frames (the built-in car in the showroom, 640 x 360, stride 4:
160 x 90 samples) at ``--steps`` azimuths round the car; per frame the block (header + data) in
encoding 1 (zlib of the u16 codes, as before) and 2 (zlib of the row deltas as two byte planes,
what the server sends), each decoded back and checked equal to the codes, and the frame's JPEG
(quality 70, 4:2:0, as streamed); medians printed.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np


def gradient_packed(codes: np.ndarray) -> bytes:
    """A lossless alternative measured against encoding 2 (docs/page-speed.md sec. 11): each code
    less its gradient prediction (left + up - up-left, 0 outside), the residuals zig-zag coded to
    u16, as two byte planes, zlib at the server's level. Its data only (no header)."""
    import zlib

    from server.stream.frames import DEPTH_ZLIB_LEVEL

    c = codes.astype(np.int32)
    left, up, up_left = np.zeros_like(c), np.zeros_like(c), np.zeros_like(c)
    left[:, 1:], up[1:, :], up_left[1:, 1:] = c[:, :-1], c[:-1, :], c[:-1, :-1]
    residual = c - (left + up - up_left)
    zigzag = (((residual << 1) ^ (residual >> 31)) & 0xFFFF).astype("<u2")
    planes = zigzag.view(np.uint8).reshape(-1, 2).T
    return zlib.compress(np.ascontiguousarray(planes).tobytes(), DEPTH_ZLIB_LEVEL)


def main() -> int:
    from server.render.renderer import Renderer
    from server.scene import SceneState
    from server.stream.frames import DEPTH_ROW_DELTA, DEPTH_ZLIB, encode_jpeg, unpack_depth

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=24, help="azimuths round the car")
    args = parser.parse_args()
    renderer = Renderer()
    sizes: dict[str, list[int]] = {"encoding 1 (zlib)": [], "encoding 2 (row deltas, planes, zlib)": [],
                                   "gradient predictor, zig-zag, planes, zlib (not sent)": [], "jpeg": []}
    try:
        base = SceneState(interacting=True)
        for azimuth in np.linspace(0.0, 360.0, args.steps, endpoint=False):
            state = base.model_copy(update={"camera": base.camera.model_copy(update={"azimuth_deg": float(azimuth)})})
            rgb, block = renderer.render_with_depth(state, "interactive")
            assert block is not None
            for key, encoding in zip(sizes, (DEPTH_ZLIB, DEPTH_ROW_DELTA)):
                packed = block.pack(encoding)
                assert np.array_equal(unpack_depth(packed).codes, block.codes)
                sizes[key].append(len(packed))
            sizes["gradient predictor, zig-zag, planes, zlib (not sent)"].append(len(gradient_packed(block.codes)))
            sizes["jpeg"].append(len(encode_jpeg(rgb, 70, "420")))
        print(f"{args.steps} interactive frames of the default state round the car, {block.width} x {block.height} "
              f"depth samples (stride {block.stride}) of {block.frame_width} x {block.frame_height}")
        for key, values in sizes.items():
            print(f"{key:40s} median {statistics.median(values) / 1024:6.1f} KiB  "
                  f"min {min(values) / 1024:5.1f}  max {max(values) / 1024:5.1f}")
        one, two, three = (statistics.median(v) for v in list(sizes.values())[:3])
        print(f"encoding 2 / encoding 1: {two / one:.3f}; the gradient predictor / encoding 2: {three / two:.3f} (median bytes)")
    finally:
        renderer.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
