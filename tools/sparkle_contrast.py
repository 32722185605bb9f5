"""The sparkle's contrast on the car under the showroom's three lights, by light mode.

    python tools/sparkle_contrast.py [--size 640x360]

The default view of the built-in car, scene-linear, one sample a pixel: the flake factor per
pixel is the frame's luminance over the same frame with the flakes at their mean (only the
flakes differ); over the fully painted pixels, its mean (1: the flakes keep the colour), standard
deviation (the sparkle's contrast) and 99th percentile, for the lights evaluated per pixel
('explicit', the product), at the vertices ('vertex': flakes follow the key light) and for the key
light alone. `bench sparkle` images one light at a time, so it cannot see what a mode that
follows the key light loses: the other lights' glints (docs/page-speed.md sec. 11).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

PAINTS = ("silver-metallic", "blue-metallic")


def main() -> int:
    from server.paint.colorimetry import luminance
    from server.render.renderer import Renderer, configured
    from server.scene import SceneState, default_lights

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="640x360", help="frame WxH (default 640x360)")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    renderer = Renderer()
    try:
        for paint in PAINTS:
            base = SceneState(paints=[paint], mesh="car", viewport={"width_px": size[0], "height_px": size[1]})
            key_only = base.model_copy(update={"lights": [default_lights()[0]]})
            for label, state, mode in (("explicit (product)", base, "explicit"), ("vertex", base, "vertex"),
                                       ("key light alone", key_only, "explicit")):
                def frame(flakes: bool, state=state, mode=mode) -> np.ndarray:
                    def features(f):
                        if mode == "vertex" and f.light_mode == "explicit":
                            f = replace(f, light_mode="vertex")
                        return f if flakes else replace(f, flakes=False)

                    with configured(renderer, feature_filter=features):
                        return renderer.render_linear(state, size, 1)

                on, off = frame(True), frame(False)
                y_on, y_off = luminance(on[..., :3]), luminance(off[..., :3])
                painted = (on[..., 3] > 0.99) & (y_off > 1e-3)
                factor = y_on[painted] / y_off[painted]
                print(f"{paint:16s} {label:20s} pixels {painted.sum():6d}  mean {factor.mean():.3f}  "
                      f"std {factor.std():.3f}  p99 {np.percentile(factor, 99):.3f}", flush=True)
    finally:
        renderer.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
