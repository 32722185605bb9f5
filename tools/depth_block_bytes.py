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


def main() -> int:
    from server.render.renderer import Renderer
    from server.scene import SceneState
    from server.stream.frames import DEPTH_ROW_DELTA, DEPTH_ZLIB, encode_jpeg, unpack_depth

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=24, help="azimuths round the car")
    args = parser.parse_args()
    renderer = Renderer()
    sizes: dict[str, list[int]] = {"encoding 1 (zlib)": [], "encoding 2 (row deltas, planes, zlib)": [], "jpeg": []}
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
            sizes["jpeg"].append(len(encode_jpeg(rgb, 70, "420")))
        print(f"{args.steps} interactive frames of the default state round the car, {block.width} x {block.height} "
              f"depth samples (stride {block.stride}) of {block.frame_width} x {block.frame_height}")
        for key, values in sizes.items():
            print(f"{key:40s} median {statistics.median(values) / 1024:6.1f} KiB  "
                  f"min {min(values) / 1024:5.1f}  max {max(values) / 1024:5.1f}")
        one, two = (statistics.median(v) for v in list(sizes.values())[:2])
        print(f"encoding 2 / encoding 1: {two / one:.3f} (median bytes)")
    finally:
        renderer.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
