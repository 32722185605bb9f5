"""The error of storing the environment's cubes in a smaller format, against RGB32F (issue 16,
item 6): ``PYTHONPATH=. python tools/env_cube_error.py [--formats rgb16f rgb9e5]``.

For every built-in environment, a few views of the car and two paints (a flaked silver, where
the lights dominate, and a solid black, where the coat's reflection of the environment is most of
what is seen), renders the scene-linear still frame (``Renderer.render_linear``, one sample)
with the cubes in each format and in RGB32F, both through ``colorimetry.display_encode`` in float
(no 8-bit quantisation in the comparison), and prints ΔE00 mean / p95 / max over the painted
pixels (the G-buffer's mask) and over the whole frame (the backdrop shows the sharp cube itself),
with the product's lights and with none (the environment's terms alone: the coat reflection and
the ambient). Also the largest texel of each environment's sharp cube in each format (an
overflow to inf would show there).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from server.paint import colorimetry
from server.paint.environment import BUILTIN_ENVIRONMENTS, load_environment
from server.render.gbuffer import render_gbuffer
from server.render.passes import resources
from server.render.renderer import Renderer
from server.scene import SceneState, Viewport

VIEWS = {
    "default": {"distance_m": 6.5, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 35.0, "elevation_deg": 12.0},
    "rear-high": {"distance_m": 7.5, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 160.0, "elevation_deg": 30.0},
    "side-close": {"distance_m": 3.0, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": -80.0, "elevation_deg": 5.0},
}
PAINTS = ("silver-metallic", "black-solid")


def states(size: tuple[int, int], environments=BUILTIN_ENVIRONMENTS, views=tuple(VIEWS), paints=PAINTS):
    for env in environments:
        for view in views:
            camera = VIEWS[view]
            for paint in paints:
                for lit in (True, False):
                    update = {} if lit else {"lights": []}
                    yield (env, view, paint, "lights" if lit else "environment only"), SceneState(
                        paints=[paint], mesh="car", environment=env, camera=camera,
                        viewport=Viewport(width_px=size[0], height_px=size[1]), **update)


def frames(fmt: str, size: tuple[int, int], **subset) -> tuple[dict, dict, dict]:
    """The display-encoded frames of :func:`states` (``subset``: its keyword arguments) with the
    cubes in ``fmt``; their painted masks (for rgb32f); the largest texel of each sharp cube."""
    resources.ENV_CUBE_FORMAT = fmt
    renderer = Renderer(environments=load_environment)
    try:
        out, masks, peaks = {}, {}, {}
        for key, state in states(size, **subset):
            out[key] = colorimetry.display_encode(renderer.render_linear(state, size=size)[..., :3])
            if fmt == "rgb32f":
                masks[key] = render_gbuffer(renderer, state, size=size).mask
        for env in subset.get("environments", BUILTIN_ENVIRONMENTS):
            cube = renderer.environment(env).cube(0.0)
            texels = np.frombuffer(b"".join(cube.read(face=f, alignment=1) for f in range(6)), dtype=np.float32)
            peaks[env] = float(texels.max()) if np.isfinite(texels).all() else float("inf")
        return out, masks, peaks
    finally:
        renderer.release()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--formats", nargs="+", default=["rgb16f", "rgb9e5"], choices=[f for f in resources.ENV_CUBE_FORMATS if f != "rgb32f"])
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--environments", nargs="+", default=list(BUILTIN_ENVIRONMENTS), choices=BUILTIN_ENVIRONMENTS)
    parser.add_argument("--views", nargs="+", default=list(VIEWS), choices=list(VIEWS))
    parser.add_argument("--out", default="")
    args = parser.parse_args()
    size = (args.width, args.width * 9 // 16)
    subset = {"environments": tuple(args.environments), "views": tuple(args.views)}
    base, masks, base_peaks = frames("rgb32f", size, **subset)
    print(f"sharp cube peak, rgb32f: {base_peaks}")
    results = []
    for fmt in args.formats:
        got, _, peaks = frames(fmt, size, **subset)
        print(f"sharp cube peak, {fmt}: {peaks}")
        for key, expected in base.items():
            dE = colorimetry.delta_E_2000(colorimetry.display_to_lab(got[key]), colorimetry.display_to_lab(expected))
            paint = colorimetry.error_stats(dE, masks[key])
            frame = colorimetry.error_stats(dE)
            results.append({"format": fmt, "environment": key[0], "view": key[1], "paint": key[2], "light": key[3],
                            "paint_pixels": paint.as_dict(), "frame": frame.as_dict()})
            print(f"{fmt:7s} {key[0]:9s} {key[1]:10s} {key[2]:16s} {key[3]:16s} painted mean {paint.mean:.4f} "
                  f"p95 {paint.p95:.4f} max {paint.max:.3f} | frame mean {frame.mean:.4f} p95 {frame.p95:.4f} max {frame.max:.3f}")
        mine = [r for r in results if r["format"] == fmt]
        for where in ("paint_pixels", "frame"):
            print(f"{fmt} worst over all cases, {where}: mean {max(r[where]['mean'] for r in mine):.4f}, "
                  f"p95 {max(r[where]['p95'] for r in mine):.4f}, max {max(r[where]['max'] for r in mine):.3f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"size": size, "peaks": {"rgb32f": base_peaks}, "cases": results}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
