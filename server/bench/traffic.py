"""``python -m server bench traffic``: the paper's driving-simulation case (sec. 3.4).

A road of 30-100 cars at 5-300 m in mixed paints (server/render/traffic.py), drawn through the
renderer's passes one draw a car; frame rate (median of repeated frames, render + display +
readback, the variants timed round-robin) with LOD automatic (shading tier and clustered geometry per car), automatic shading on
full geometry, all full, and all merged; ΔE00 of automatic against all full over the whole image
and over the pixels that show a car. Target (issue 6): automatic >= 3x the all-full rate at mean
ΔE00 <= 1.0.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from server.bench import common

NAME = "traffic"
#: (label, shading lod, geometry)
MODES = (("auto", "auto", "auto"), ("auto shading, full geometry", "auto", "full"), ("all full", "full", "full"),
         ("all merged", "merged", "auto"))


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(NAME, help="a road of cars: LOD automatic / all full / all merged")
    parser.add_argument("--cars", type=int, default=60, help="cars on the road (30-100)")
    parser.add_argument("--size", default="1280x720", help="frame WIDTHxHEIGHT")
    parser.add_argument("--repeats", type=int, default=5, help="frames timed per mode (median)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cluster-px", type=float, nargs="*", default=[0.5, 2.0],
                        help="also time automatic LOD with these clustering cell limits (pixels)")
    parser.set_defaults(handler=run)


def interleaved_times(variants, draw, repeats: int) -> dict:
    """Median frame time of each variant, timed round-robin (one frame of each in turn, after
    a warm-up frame of each), so a change in the shared machine's load hits every variant alike
    and the ratios between them hold even when the absolute times drift."""
    import statistics
    import time

    for variant in variants:
        draw(variant)
    samples = {v[0]: [] for v in variants}
    for _ in range(max(3, repeats)):
        for variant in variants:
            t0 = time.perf_counter()
            draw(variant)
            samples[variant[0]].append((time.perf_counter() - t0) * 1000.0)
    out = {}
    for label, ms in samples.items():
        median = statistics.median(ms)
        out[label] = {"ms_median": round(median, 2), "fps": round(1000.0 / median, 2), "ms_min": round(min(ms), 2),
                      "ms_max": round(max(ms), 2), "frames": len(ms)}
    return out


def _plot(image: np.ndarray, path) -> None:
    from PIL import Image

    Image.fromarray(image).save(path)


def run(args: argparse.Namespace) -> int:
    from server.render.context import create_context
    from server.render.renderer import Renderer
    from server.render.traffic import CLUSTER_CELLS_M, CLUSTER_MAX_PX, TrafficRenderer, build_traffic

    width, height = (int(v) for v in args.size.lower().split("x"))
    size = (width, height)
    ctx = create_context()
    renderer = Renderer(ctx)
    scene = build_traffic(args.cars, seed=args.seed)
    sweep: list[dict] = []
    traffic = TrafficRenderer(renderer, scene)
    info = common.machine(ctx)
    print(f"machine: {common.machine_line(info)}; {len(scene.cars)} cars, {width}x{height}", flush=True)
    # every timed variant: (label, lod, geometry, clustering limit px)
    variants = [(label, lod_mode, geometry, CLUSTER_MAX_PX) for label, lod_mode, geometry in MODES]
    variants += [(f"auto, cells <= {px:g} px", "auto", "auto", px) for px in args.cluster_px if px != CLUSTER_MAX_PX]

    def draw(variant):
        traffic.max_cell_px = variant[3]
        return traffic.render(size, variant[1], variant[2])

    times = interleaved_times(variants, draw, args.repeats)
    rows, sweep = [], []
    for variant in variants:
        label, lod_mode, geometry, max_px = variant
        draw(variant)
        result = times[label]
        meta = {"triangles": traffic.last_triangles, "tiers": dict(Counter(traffic.last_tiers)),
                "cells_m": {str(k): v for k, v in Counter(traffic.last_cells).items()}}
        if label.startswith("auto, cells"):
            sweep.append({"max_cell_px": max_px, **result, **meta, "image": traffic.render_linear(size, "auto", "auto")})
        else:
            rows.append({"mode": label, "lod": lod_mode, "geometry": geometry, **result, **meta})
        print(f"{label:<30} {result['fps']:6.2f} fps {result['ms_median']:8.1f} ms  {meta['triangles']:>9} triangles  "
              f"{meta['tiers']}", flush=True)
    traffic.max_cell_px = CLUSTER_MAX_PX
    full_linear = traffic.render_linear(size, "full", "full")
    full, full_cars = common.display(full_linear), full_linear[..., 3] > 0.5
    errors = {}
    for label, lod_mode, geometry in MODES:
        if lod_mode == "full":
            continue
        linear = traffic.render_linear(size, lod_mode, geometry)
        image = common.display(linear)
        cars = linear[..., 3] > 0.5
        errors[label] = {"image": common.delta_E_stats(image, full, np.ones(cars.shape, bool)),
                         "car_pixels": common.delta_E_stats(image, full, cars)}
        print(f"ΔE00 {label} vs all full: image {errors[label]['image']}, car pixels {errors[label]['car_pixels']}", flush=True)
    fps = {r["mode"]: r["fps"] for r in rows}
    for row in sweep:
        image = common.display(row.pop("image"))
        row["speedup"] = round(row["fps"] / fps["all full"], 2)
        row["image_dE"] = common.delta_E_stats(image, full, np.ones(image.shape[:2], bool))
        row["car_pixels_dE"] = common.delta_E_stats(image, full, full_cars)
        print(f"auto, cells <= {row['max_cell_px']} px: {row['speedup']}x all full, ΔE00 {row['image_dE']}", flush=True)
    speedup = fps["auto"] / fps["all full"]
    target = {"speedup": round(speedup, 2), "speedup_min": 3.0, "mean_dE_image": errors["auto"]["image"]["mean"],
              "mean_dE_max": 1.0, "met": bool(speedup >= 3.0 and errors["auto"]["image"]["mean"] <= 1.0)}
    print(f"target: auto {speedup:.2f}x all full (>= 3), mean ΔE00 {target['mean_dE_image']} (<= 1.0): "
          f"{'met' if target['met'] else 'MISSED'}", flush=True)
    _plot(traffic.render(size, "auto", "auto"), common.DOCS / "traffic.png")
    command = f"python -m server bench traffic --cars {args.cars} --size {args.size} --repeats {args.repeats}"
    info["load_average_1min_end"] = common.machine()["load_average_1min"]
    payload = {"machine": info, "command": command, "cars": len(scene.cars), "size": args.size,
               "cluster_cells_m": list(CLUSTER_CELLS_M), "cluster_max_px": CLUSTER_MAX_PX,
               "distances_m": [round(c.position_m[2], 1) for c in scene.cars], "rows": rows, "errors": errors, "cluster_px_sweep": sweep,
               "target": target}
    print("wrote", common.write_json(NAME, payload))
    table = common.markdown_table(
        ["mode", "fps", "ms", "triangles", "tiers", "ΔE00 vs all full, image mean / p95", "car pixels mean / p95"],
        [[r["mode"], r["fps"], r["ms_median"], r["triangles"], ", ".join(f"{k} {v}" for k, v in r["tiers"].items()),
          "-" if r["mode"] not in errors else f"{errors[r['mode']]['image']['mean']} / {errors[r['mode']]['image']['p95']}",
          "-" if r["mode"] not in errors else f"{errors[r['mode']]['car_pixels']['mean']} / {errors[r['mode']]['car_pixels']['p95']}"]
         for r in rows])
    md = "\n".join([
        "# Traffic (the paper's sec. 3.4)", "",
        f"{len(scene.cars)} cars at 5-300 m, {args.size}; {common.machine_line(info)}; medians of {args.repeats} frames. "
        f"Command: `{command}`.", "", table, "",
        f"Target: automatic >= 3x all full at mean ΔE00 <= 1.0: speed-up {speedup:.2f}x, mean ΔE00 "
        f"{target['mean_dE_image']} -> {'met' if target['met'] else 'missed'}.", "",
        f"Clustering cell limit (pixels a cell may span; default {CLUSTER_MAX_PX}):", "",
        common.markdown_table(["max cell px", "fps", "speed-up vs all full", "triangles", "ΔE00 image mean / p95 / max",
                               "car pixels mean / p95"],
                              [[CLUSTER_MAX_PX, fps["auto"], round(speedup, 2), rows[0]["triangles"],
                                f"{errors['auto']['image']['mean']} / {errors['auto']['image']['p95']} / {errors['auto']['image']['max']}",
                                f"{errors['auto']['car_pixels']['mean']} / {errors['auto']['car_pixels']['p95']}"]]
                              + [[s["max_cell_px"], s["fps"], s["speedup"], s["triangles"],
                                  f"{s['image_dE']['mean']} / {s['image_dE']['p95']} / {s['image_dE']['max']}",
                                  f"{s['car_pixels_dE']['mean']} / {s['car_pixels_dE']['p95']}"] for s in sweep]),
        "",
        "![traffic](../traffic.png)",
    ])
    print("wrote", common.write_markdown(NAME, md))
    traffic.release()
    renderer.release()
    return 0
