"""The sparkle's contrast on the car under the showroom's three lights, by light mode.

    python tools/sparkle_contrast.py [--size 640x360] [--timing N]

The default view of the built-in car, scene-linear, one sample a pixel: the flake factor per
pixel is the frame's luminance over the same frame with the flakes at their mean (only the
flakes differ); over the fully painted pixels, its mean (1: the flakes keep the colour), standard
deviation (the sparkle's contrast) and 99th percentile, for the lights evaluated per pixel
('explicit', the product), at the vertices ('vertex': flakes follow the key light) and for the key
light alone. `bench sparkle` images one light at a time, so it cannot see what a mode that
follows the key light loses: the other lights' glints (docs/page-speed.md sec. 11).

``--timing N``: also the product's interactive frame (``Renderer.render(state, 'interactive')``,
the default state) with the lights per pixel and at the vertices, on the coarse car and on the
full one, timed round robin N times in this process (medians, and each against the product's).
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
    parser.add_argument("--timing", type=int, default=0, help="round-robin repeats of the interactive frame timing")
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
                        if mode == "vertex":
                            f = vertex_lights(f)
                        return f if flakes else replace(f, flakes=False)

                    with configured(renderer, feature_filter=features):
                        return renderer.render_linear(state, size, 1)

                on, off = frame(True), frame(False)
                y_on, y_off = luminance(on[..., :3]), luminance(off[..., :3])
                painted = (on[..., 3] > 0.99) & (y_off > 1e-3)
                factor = y_on[painted] / y_off[painted]
                print(f"{paint:16s} {label:20s} pixels {painted.sum():6d}  mean {factor.mean():.3f}  "
                      f"std {factor.std():.3f}  p99 {np.percentile(factor, 99):.3f}", flush=True)
        if args.timing:
            time_interactive(renderer, args.timing)
    finally:
        renderer.release()
    return 0


def vertex_lights(features):
    """``features`` with the lights at the vertices where the scene asks for them per pixel."""
    return replace(features, light_mode="vertex") if features.light_mode == "explicit" else features


def time_interactive(renderer, repeats: int) -> None:
    import os
    import time

    from server.render.renderer import configured
    from server.scene import SceneState

    state = SceneState(interacting=True)
    variants = {"per pixel, coarse car (product)": {}, "vertex, coarse car": {"feature_filter": vertex_lights},
                "per pixel, full car": {"interactive_max_error_px": 0.0},
                "vertex, full car": {"feature_filter": vertex_lights, "interactive_max_error_px": 0.0}}
    times: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(repeats + 1):  # the first round compiles and uploads: not timed
        for label, changes in variants.items():
            with configured(renderer, **changes):
                t0 = time.perf_counter()
                renderer.render(state, "interactive")
                times[label].append(time.perf_counter() - t0)
    product = float(np.median(times["per pixel, coarse car (product)"][1:]))
    for label, values in times.items():
        ms = float(np.median(values[1:]))
        print(f"interactive frame, {label:32s} {1000 * ms:7.1f} ms  {ms / product:.2f}x", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    raise SystemExit(main())
