"""``python -m server bench pareto``: speed against error for each configuration (issue 6 item 2).

One factor at a time is varied from the default (a star design around it): colour-table
parametrisation x resolution (32..1024), light mode, environment (cube map / sphere map), multi
or single pass, LOD tier, frame scale (interactive tier 0.5 .. still tier with 4x MSAA), JPEG
quality 50..95. For each:

* **time**: median render + readback of the built-in car at 1280 x 720 plus the JPEG encode,
  paint :data:`TIME_PAINT`; timed in two passes over all configurations, the lower median
  kept (the machine is shared; load changes within a run); the JPEG size is recorded beside it
  (JPEG quality costs bytes on the wire, hardly time);
* **error**: ΔE00 mean / p95 / max, display-referred, against ``reference.evaluate`` on the
  renderer's own G-buffer, on :data:`PAINTS` (a colour-shift one among them) x {car, sphere},
  at :data:`ERROR_SIZE` (the float64 reference costs ~0.1-0.3 s per 7k painted pixels; at
  1280 x 720 the comparison frames alone would take longer than the ~10 minute budget), leaving
  out a :data:`EDGE_BAND_PX` band at silhouettes. A reduced scale is rendered smaller and
  upsampled (bilinear) to the error size, so its cost in sharpness is counted.

The reference has no flakes or orange peel; at the error size both are below their LOD
thresholds (lod.py), so every tier but 'merged' compares like with like.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from server.bench import common

NAME = "pareto"
PAINTS = ("blue-metallic", "red-solid", "merl-colour-shift", "silver-metallic")
TIME_PAINT = "blue-metallic"
TIME_SIZE = (1280, 720)
ERROR_SIZE = (640, 360)
#: Painted pixels within this many pixels of a silhouette are left out of the error: the
#: reference is point-sampled at pixel centres, so an antialiased or upsampled edge pixel (a
#: mix of paint and background) differs from it by design, not by error.
EDGE_BAND_PX = 2
CAMERAS = {
    "car": {"distance_m": 6.5, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 35.0, "elevation_deg": 12.0},
    "sphere": {"distance_m": 2.4, "target_m": (0.0, 0.5, 0.0), "azimuth_deg": 30.0, "elevation_deg": 15.0},
}
#: The product's defaults (table.DEFAULT_RESOLUTION, SceneState, Renderer, settings): the still
#: frame (scale 1, 4x MSAA, JPEG 92) and the interactive frame (scale 0.5, no AA, JPEG 70).
DEFAULT = {"parametrisation": "hd", "resolution": 256, "light_mode": "explicit", "environment": "cube",
           "passes": "single", "lod": "auto", "scale": 1.0, "samples": 4, "jpeg": 92, "subsampling": "420"}
INTERACTIVE = {**DEFAULT, "scale": 0.5, "samples": 1, "jpeg": 70}


def configurations(quick: bool = False) -> list[tuple[str, dict]]:
    """(label, config) pairs: the two defaults and one-factor variations around the still default."""
    out = [("default (still)", DEFAULT), ("default (interactive)", INTERACTIVE)]
    resolutions = (32, 256, 1024) if quick else (32, 64, 128, 256, 512, 1024)
    for param in ("hd", "ta"):
        for res in resolutions if param == "hd" else (32, 64, 256, 1024)[:3 if quick else 4]:
            if (param, res) != ("hd", 256):
                out.append((f"table {param} {res}", {**DEFAULT, "parametrisation": param, "resolution": res}))
    out += [(f"light {m}", {**DEFAULT, "light_mode": m}) for m in ("vertex", "spheremap")]
    out += [("environment sphere map", {**DEFAULT, "environment": "sphere"}), ("multi-pass", {**DEFAULT, "passes": "multi"})]
    out += [(f"lod {t}", {**DEFAULT, "lod": t}) for t in ("full", "no-peel", "merged")]
    out += [(f"scale {s} no AA", {**DEFAULT, "scale": s, "samples": 1}) for s in (0.5, 0.75, 1.0)]
    out += [(f"jpeg {q}", {**DEFAULT, "jpeg": q}) for q in (50, 70, 85, 95)]
    out += [(f"interactive jpeg {q}", {**INTERACTIVE, "jpeg": q}) for q in (50, 92)]
    # the encoder's chroma subsampling (server/api/frames.py uses 4:2:0) and no JPEG at all
    out += [("jpeg 92 4:4:4", {**DEFAULT, "subsampling": "444"}), ("no JPEG", {**DEFAULT, "jpeg": None})]
    return out


def interior(mask: np.ndarray, band_px: int) -> np.ndarray:
    """``mask`` less the pixels within ``band_px`` of its boundary (binary erosion, 3x3 cross)."""
    from scipy import ndimage

    return ndimage.binary_erosion(mask, iterations=band_px) if band_px > 0 else mask


def pareto_front(points: list[tuple[float, float]]) -> list[bool]:
    """True for each (time, error) no other point beats in both (lower is better in each)."""
    return [not any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for t2, e2 in points) for t, e in points]


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(NAME, help="frame time against ΔE00 per configuration; Pareto plot")
    parser.add_argument("--repeats", type=int, default=3, help="frames timed per configuration (median)")
    parser.add_argument("--quick", action="store_true", help="fewer table resolutions, 2 paints (a smoke run)")
    parser.set_defaults(handler=run)


class _Bench:
    def __init__(self, ctx):
        from server.paint.bake import bake_paint
        from server.render.renderer import Renderer

        self.table = {"parametrisation": "hd", "resolution": 256}
        self.renderer = Renderer(ctx, textures=lambda paint: bake_paint(paint, self.table["parametrisation"],
                                                                       self.table["resolution"]))
        self._references: dict = {}

    def configure(self, config: dict) -> None:
        table = {"parametrisation": config["parametrisation"], "resolution": config["resolution"]}
        if table != self.table:
            self.table = table
            self.renderer.release_paints()
        self.renderer.environment_kind = config["environment"]

    def state(self, config: dict, paint: str, mesh: str, size, lod=None):
        from server.scene import SceneState

        return SceneState(paints=[paint], mesh=mesh, camera=CAMERAS[mesh], light_mode=config["light_mode"],
                          passes=config["passes"], lod=lod or config["lod"],
                          viewport={"width_px": size[0], "height_px": size[1]})

    def frame_time(self, config: dict, repeats: int) -> tuple[dict, str]:
        import simplejpeg

        size = tuple(max(1, int(round(s * config["scale"]))) for s in TIME_SIZE)
        state = self.state(config, TIME_PAINT, "car", size)
        result = common.time_frames(lambda: self.renderer.render_at(state, size, config["samples"]), repeats, 20.0)
        tier = self.renderer.last_tiers[0]
        frame = self.renderer.render_at(state, size, config["samples"])
        if config["jpeg"] is None:
            encode, result["jpeg_kB"] = {"ms_median": 0.0}, round(frame.nbytes / 1000.0, 1)
        else:
            def encode_frame():
                return simplejpeg.encode_jpeg(frame, quality=config["jpeg"], colorspace="RGB",
                                              colorsubsampling=config["subsampling"])
            encode = common.time_frames(encode_frame, 5, 5.0)
            result["jpeg_kB"] = round(len(encode_frame()) / 1000.0, 1)
        result["jpeg_ms"] = encode["ms_median"]
        result["total_ms"] = round(result["ms_median"] + encode["ms_median"], 2)
        return result, tier

    def reference(self, paint_id: str, mesh: str):
        from server.paint import environment, reference
        from server.paint.interpolate import MeasurementModel
        from server.render.gbuffer import render_gbuffer

        key = (paint_id, mesh)
        if key not in self._references:
            state = self.state(DEFAULT, paint_id, mesh, ERROR_SIZE, lod="no-peel")
            g = render_gbuffer(self.renderer, state, size=ERROR_SIZE)
            paint = self.renderer.paint_file(paint_id)
            linear = reference.evaluate(g.for_reference(), MeasurementModel.from_paint(paint), state.lights, eye=g.eye,
                                        paint=paint, environment=environment.load_environment(state.environment))
            self._references[key] = (common.display(linear), interior(g.mask, EDGE_BAND_PX))
        return self._references[key]

    def error(self, config: dict, paint_id: str, mesh: str, tier: str) -> dict:
        import simplejpeg
        from PIL import Image

        expected, mask = self.reference(paint_id, mesh)
        size = tuple(max(1, int(round(s * config["scale"]))) for s in ERROR_SIZE)
        state = self.state(config, paint_id, mesh, size, lod=tier)
        frame = self.renderer.render_at(state, size, config["samples"], labels=False)
        if size != ERROR_SIZE:
            frame = np.asarray(Image.fromarray(frame).resize(ERROR_SIZE, Image.BILINEAR))
        if config["jpeg"] is not None:
            frame = simplejpeg.decode_jpeg(simplejpeg.encode_jpeg(np.ascontiguousarray(frame), quality=config["jpeg"],
                                                                  colorspace="RGB", colorsubsampling=config["subsampling"]))
        return common.delta_E_stats(frame, expected, mask)


def _plot(rows: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 6))
    for r in rows:
        on = r["pareto"]
        colour = "tab:red" if r["label"].startswith("default") else ("tab:blue" if on else "0.6")
        ax.scatter(r["total_ms"], r["p95"], s=60 if on else 25, c=colour, marker="*" if r["label"].startswith("default") else "o",
                   zorder=3 if on else 2, edgecolors="k" if on else "none")
        ax.annotate(r["label"], (r["total_ms"], r["p95"]), fontsize=6, xytext=(3, 2), textcoords="offset points")
    front = sorted((r["total_ms"], r["p95"]) for r in rows if r["pareto"])
    ax.plot(*zip(*front), "-", c="tab:blue", lw=1, label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("frame time at 1280x720 incl. JPEG, ms (median; 2-core CPU, llvmpipe)")
    ax.set_ylabel("p95 ΔE00 vs reference (mean over 4 paints x car, sphere)")
    ax.set_title("Speed against error (red stars: the defaults)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from server.render.context import create_context

    ctx = create_context()
    bench = _Bench(ctx)
    info = common.machine(ctx)
    paints = PAINTS[:2] if args.quick else PAINTS
    configs = configurations(args.quick)
    print(f"machine: {common.machine_line(info)}; {len(configs)} configurations x {len(paints)} paints x 2 meshes", flush=True)
    start = time.perf_counter()
    # first pass: time every configuration once, so the second (timed again, the lower median
    # kept) sees warm caches and the load of the machine is sampled twice per configuration
    first = {}
    for k, (label, config) in enumerate(configs):
        bench.configure(config)
        first[label] = bench.frame_time(config, args.repeats)[0]
        print(f"[timing {k + 1}/{len(configs)} {time.perf_counter() - start:5.0f} s] {label:<24} "
              f"{first[label]['total_ms']:8.1f} ms", flush=True)
    rows = []
    for k, (label, config) in enumerate(configs):
        bench.configure(config)
        timing, tier = bench.frame_time(config, args.repeats)
        if first[label]["total_ms"] < timing["total_ms"]:
            timing = {**first[label], "jpeg_kB": timing["jpeg_kB"]}
        timing["total_ms_passes"] = [first[label]["total_ms"], timing["total_ms"]]
        errors = {f"{p}/{m}": bench.error(config, p, m, tier) for p in paints for m in ("car", "sphere")}
        stats = {s: round(float(np.mean([e[s] for e in errors.values()])), 3) for s in ("mean", "p95", "max")}
        row = {"label": label, **config, "tier_at_1280x720": tier, **timing, **stats,
               "p95_worst": max(e["p95"] for e in errors.values()), "per_paint": errors}
        rows.append(row)
        print(f"[{k + 1}/{len(configs)} {time.perf_counter() - start:5.0f} s] {label:<24} {row['total_ms']:8.1f} ms  "
              f"ΔE00 mean {stats['mean']:.3f} p95 {stats['p95']:.3f} max {stats['max']:.1f}  ({tier})", flush=True)
    for row, on in zip(rows, pareto_front([(r["total_ms"], r["p95"]) for r in rows])):
        row["pareto"] = on
    defaults = {r["label"]: r["pareto"] for r in rows if r["label"].startswith("default")}
    print("defaults on the Pareto front:", defaults, flush=True)
    info["load_average_1min_end"] = common.machine()["load_average_1min"]
    command = "python -m server bench pareto" + (" --quick" if args.quick else "")
    payload = {"machine": info, "command": command, "time_size": TIME_SIZE, "error_size": ERROR_SIZE, "paints": paints,
               "time_paint": TIME_PAINT, "defaults_on_front": defaults, "rows": rows}
    print("wrote", common.write_json(NAME, payload))
    table = common.markdown_table(
        ["configuration", "tier", "render ms", "JPEG ms", "total ms", "JPEG kB", "ΔE00 mean", "p95", "max", "worst p95",
         "Pareto"],
        [[r["label"], r["tier_at_1280x720"], r["ms_median"], r["jpeg_ms"], r["total_ms"], r["jpeg_kB"], r["mean"], r["p95"], r["max"],
          r["p95_worst"], "yes" if r["pareto"] else ""] for r in rows])
    md = "\n".join([
        "# Speed against error", "",
        f"{common.machine_line(info)}. Time: median render + readback of the car at {TIME_SIZE[0]}x{TIME_SIZE[1]} "
        f"({TIME_PAINT}) + JPEG encode. Error: ΔE00 against the reference evaluator at {ERROR_SIZE[0]}x{ERROR_SIZE[1]} "
        f"(mean over {', '.join(paints)} x car, sphere; after JPEG; painted pixels more than {EDGE_BAND_PX} px from a "
        f"silhouette). Command: `{command}`.", "",
        table, "", f"Defaults on the Pareto front: {defaults}.", "", "![pareto](../pareto.png)"])
    print("wrote", common.write_markdown(NAME, md))
    _plot(rows, common.DOCS / "pareto.png")
    print("wrote", common.DOCS / "pareto.png")
    bench.renderer.release()
    return 0
