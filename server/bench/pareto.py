"""``python -m server bench pareto``: speed against error for each configuration (issue 6 item 2).

One factor at a time is varied from the default (a star design around it): colour-table
parametrisation x resolution (32..1024), light mode, environment (cube map / sphere map), multi
or single pass, LOD tier, frame scale (interactive tier 0.5 .. still tier with 4x MSAA), JPEG
quality 50..95. For each:

* **time**: median render + readback of the built-in car at 1280 x 720 plus the JPEG encode,
  paint :data:`TIME_PAINT`; timed in two passes over all configurations, the lower median
  kept (the machine is shared; load changes within a run); the JPEG size is recorded beside it
  (JPEG quality costs bytes on the wire, hardly time);
* **error**: ΔE00 mean / p95 / max, display-referred, against ``reference.evaluate`` on
  :data:`PAINTS` (a colour-shift one among them) x {car, sphere} at :data:`ERROR_SIZE` (the
  float64 reference costs ~0.1-0.3 s per 7k painted pixels; at 1280 x 720 the comparison
  frames alone would take longer than the ~10 minute budget). The reference is supersampled:
  evaluated on the renderer's G-buffer at :data:`REFERENCE_SUPERSAMPLE` x the error size in
  each axis, composited over the renderer's own frame at that size where no paint is (glass,
  tyres, background: the reference knows only paint), box-filtered in scene-linear light (as
  the MSAA resolve does) and display-encoded. So a silhouette pixel is compared with what a
  perfectly antialiased paint edge shows, and the error is taken over every pixel paint covers
  at all (``edges`` metric, the one the Pareto front uses). The ``interior`` metric leaves out
  pixels within :data:`EDGE_BAND_PX` of a silhouette, as the shading comparison of the
  accuracy tests does. A reduced scale is rendered smaller and upsampled (bilinear) to the error
  size, so its cost in sharpness is counted.

Colour in expectation, sparkle by its statistics. The reference's flake factor is its mean, 1:
a pixel's glints are a random draw whose expectation is the measured colour, and no per-pixel
difference can tell a right draw from a wrong one. So the ΔE00 frames of every configuration are
rendered with the flakes at their expectation (``Features.flakes`` off: factor 1, which the
average-preserving correction makes the mean of both the resolved flakes and the sub-pixel count;
timing uses the configuration as the product draws it). Until this, the reference charged the
renderer's sparkle as colour error, and a configuration that dropped flakes scored *better*.
Sparkle is measured instead as a **sparkle error** (:data:`SPARKLE_PAINT` on a flat panel at the
0.5 m footprint of server/bench/sparkle.py, one light at 15 deg and diffuse light, the
configuration's light mode, passes, table and LOD request): the largest relative error of its
sparkle area, sparkle intensity and graininess against the flake-level truth (1 where the
configuration draws no flakes). It is a bound as well as an objective: a configuration whose
sparkle error is over :data:`SPARKLE_BOUND` (the acceptance of ``bench sparkle``) does not draw
the paint the user asked for, so it is off every front however fast it is (a faster frame that
drops a visible feature is a different picture, not a cheaper one); among the rest the front is
over time, p95 and the sparkle error.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from server.bench import common
from server.paint.table import DEFAULT_RESOLUTION
from server.scene import SceneState
from server.settings import Settings

NAME = "pareto"
PAINTS = ("blue-metallic", "red-solid", "merl-colour-shift", "silver-metallic")
TIME_PAINT = "blue-metallic"
TIME_SIZE = (1280, 720)
ERROR_SIZE = (640, 360)
#: The ``interior`` metric leaves out painted pixels within this many pixels of a silhouette.
EDGE_BAND_PX = 2
#: The reference is evaluated at this many samples per pixel in each axis (3 x 3 = 9, more
#: than the still tier's 4x MSAA, so an antialiased edge is compared with a finer one).
REFERENCE_SUPERSAMPLE = 3
CAMERAS = {
    "car": {"distance_m": 6.5, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 35.0, "elevation_deg": 12.0},
    "sphere": {"distance_m": 2.4, "target_m": (0.0, 0.5, 0.0), "azimuth_deg": 30.0, "elevation_deg": 15.0},
}
#: The product's defaults: the still frame (scale 1, 4x MSAA, JPEG 95 4:4:4) and the interactive
#: frame (scale 0.5, no AA, the coarse car, JPEG 70 4:2:0). Table resolution, still samples,
#: JPEG qualities, interactive scale and the scene's light mode, passes and LOD come from where
#: the product keeps them (table, Settings, SceneState); the 'hd' parametrisation, the cube map
#: and the chroma choices are the defaults of bake_paint, RenderConfig and the scheduler
#: (stream/scheduler.py). The still frame's quality was 92 until this study showed 95 on the
#: front and 92 off it (docs/speed-error.md section 2).
_SETTINGS, _SCENE = Settings.model_fields, SceneState.model_fields
DEFAULT = {"parametrisation": "hd", "resolution": DEFAULT_RESOLUTION, "light_mode": _SCENE["light_mode"].default,
           "environment": "cube", "passes": _SCENE["passes"].default, "lod": _SCENE["lod"].default, "scale": 1.0,
           "samples": _SETTINGS["still_samples"].default, "jpeg": _SETTINGS["frame_quality_still"].default, "subsampling": "444", "coarse": False}
INTERACTIVE = {**DEFAULT, "scale": _SETTINGS["interactive_scale"].default, "samples": 1,
               "jpeg": _SETTINGS["frame_quality_interactive"].default, "subsampling": "420", "coarse": True}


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
    out += [(f"jpeg {q}", {**DEFAULT, "jpeg": q}) for q in (50, 70, 85, 92)]
    out += [(f"interactive jpeg {q}", {**INTERACTIVE, "jpeg": q}) for q in (50, 92)]
    out += [("interactive full car", {**INTERACTIVE, "coarse": False})]
    # the lights at the vertices while dragging (docs/page-speed.md sec. 11: faster, and on the full
    # car closer in colour, but the fill and rim lights' glints go: tools/sparkle_contrast.py)
    out += [("interactive light vertex", {**INTERACTIVE, "light_mode": "vertex"}),
            ("interactive light vertex full car", {**INTERACTIVE, "light_mode": "vertex", "coarse": False})]
    # the still frame's chroma subsampling (stream/scheduler.py: 4:4:4) against 4:2:0, and no JPEG at all
    out += [("jpeg 95 4:2:0", {**DEFAULT, "subsampling": "420"}), ("no JPEG", {**DEFAULT, "jpeg": None})]
    return out


def interior(mask: np.ndarray, band_px: int) -> np.ndarray:
    """``mask`` less the pixels within ``band_px`` of its boundary (binary erosion, 3x3 cross)."""
    from scipy import ndimage

    return ndimage.binary_erosion(mask, iterations=band_px) if band_px > 0 else mask


#: Differences the measurement cannot resolve: identical configurations timed in the two passes
#: differ by up to a few percent on the quiet machine (the same render as the still default, timed
#: as 'lod no-peel', came out 0-2 % apart), and repeated ΔE00 figures agree to ~0.01. A point
#: dominates another only where it is better by more than this in some objective.
NOISE = {"total_ms": ("relative", 0.05), "p95": ("absolute", 0.05), "jpeg_kB": ("relative", 0.02),
         "sparkle": ("absolute", 0.1)}
#: The paint of the sparkle error, and its objective key.
SPARKLE_PAINT = "silver-metallic"
SPARKLE_FRONT = ("total_ms", "p95", "sparkle")
#: The largest sparkle error a configuration on a front may have: ``bench sparkle``'s acceptance
#: (every figure within +-20 % of the flake-level truth).
SPARKLE_BOUND = 0.2


def _margin(key: str, value: float) -> float:
    kind, size = NOISE[key]
    return size * abs(value) if kind == "relative" else size


def dominates(a: dict, b: dict, keys: tuple[str, ...]) -> bool:
    """``a`` is no worse than ``b`` within the noise in every objective of ``keys`` and better by
    more than the noise in at least one (lower is better; epsilon-dominance, Laumanns et al. 2002)."""
    return (all(a[k] <= b[k] + _margin(k, b[k]) for k in keys)
            and any(a[k] < b[k] - _margin(k, b[k]) for k in keys))


def pareto_front(rows: list[dict], keys: tuple[str, ...] = ("total_ms", "p95")) -> list[bool]:
    """True for each row no other row dominates (:func:`dominates`) in ``keys``."""
    return [not any(other is not row and dominates(other, row, keys) for other in rows) for row in rows]


def deliverable(row: dict) -> bool:
    """A frame the server could send: JPEG-encoded ('no JPEG', 2.8 MB a 720p frame, is the
    renderer's own floor, shown beside the front but not on it)."""
    return row.get("jpeg") is not None


def acceptable_fronts(rows: list[dict], keys: tuple[str, ...]) -> list[bool]:
    """:func:`pareto_front` over the rows whose sparkle error is within :data:`SPARKLE_BOUND`;
    False for the others (module docstring: a configuration that drops visible flakes is off)."""
    ok = [row["sparkle"] <= SPARKLE_BOUND for row in rows]
    on = iter(pareto_front([row for row, good in zip(rows, ok) if good], keys))
    return [next(on) if good else False for good in ok]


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
        self._sparkle_truth: dict | None = None
        self._sparkle_renderer = None

    def configure(self, config: dict) -> None:
        table = {"parametrisation": config["parametrisation"], "resolution": config["resolution"]}
        if table != self.table:
            self.table = table
            self.renderer.release_paints()
        self.renderer.config = replace(self.renderer.config, environment_kind=config["environment"])

    def state(self, config: dict, paint: str, mesh: str, size, lod=None):
        return SceneState(paints=[paint], mesh=mesh, camera=CAMERAS[mesh], light_mode=config["light_mode"],
                          passes=config["passes"], lod=lod or config["lod"],
                          viewport={"width_px": size[0], "height_px": size[1]})

    def frame_time(self, config: dict, repeats: int) -> tuple[dict, str]:
        import simplejpeg

        size = tuple(max(1, int(round(s * config["scale"]))) for s in TIME_SIZE)
        state = self.state(config, TIME_PAINT, "car", size)
        def render():
            return self.renderer.render_at(state, size, config["samples"], coarse=config["coarse"])

        result = common.time_frames(render, repeats, 20.0)
        tier = self.renderer.last_plan.tiers[0]
        frame = render()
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

    def reference(self, paint_id: str, mesh: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The supersampled reference at ERROR_SIZE (display-referred) and the error masks:
        'edges' (every pixel paint covers at all) and 'interior' (fully painted pixels more than
        EDGE_BAND_PX from a silhouette)."""
        from server.paint import environment, reference
        from server.paint.factored import choose_colour_model
        from server.render.gbuffer import render_gbuffer

        key = (paint_id, mesh)
        if key not in self._references:
            k = REFERENCE_SUPERSAMPLE
            fine = (ERROR_SIZE[0] * k, ERROR_SIZE[1] * k)
            state = self.state(DEFAULT, paint_id, mesh, fine, lod="no-peel")
            g = render_gbuffer(self.renderer, state, size=fine)
            paint = self.renderer.paint_file(paint_id)
            # the paint's model as the product draws it: factored where bake 'auto' chooses it
            model = reference.measured_model(paint, choose_colour_model(paint).model == "factored")
            painted = reference.evaluate(g.for_reference(), model, state.lights, eye=g.eye,
                                         paint=paint, environment=environment.load_environment(state.environment))
            linear = np.where(g.mask[..., None], painted, self.renderer.render_linear(state, size=fine)[..., :3])
            plan = self.renderer.last_plan  # the frame's exposure and white balance (the scene's 'lights' white)
            h, w = ERROR_SIZE[1], ERROR_SIZE[0]
            resolved = linear.reshape(h, k, w, k, 3).mean(axis=(1, 3))
            coverage = g.mask.reshape(h, k, w, k).mean(axis=(1, 3))
            masks = {"edges": coverage > 0.0, "interior": interior(coverage >= 1.0, EDGE_BAND_PX)}
            self._references[key] = (common.display(resolved, plan), masks)
        return self._references[key]

    def sparkle(self, config: dict) -> float:
        """The configuration's sparkle error (module docstring): max |relative error| of sparkle
        area and intensity at 15 deg and graininess, at the 0.5 m footprint; 1 without flakes."""
        from server.bench import sparkle as sb
        from server.render.renderer import Renderer

        case = next(c for c in sb.footprints() if c.key == "0.5 m")
        if self._sparkle_truth is None:
            self._sparkle_truth = sb.readings(sb.truth_images(self.renderer.paint_file(SPARKLE_PAINT), case))
        if self._sparkle_renderer is None:
            self._sparkle_renderer = Renderer(self.renderer.ctx, textures=self.renderer._bake,
                                              environments={"dark": sb._Uniform(0.0), "uniform": sb._Uniform(1.0)})
        r = self._sparkle_renderer
        r.config = replace(self.renderer.config, feature_filter=lambda f: replace(f, peel=False))
        r.release_paints()
        try:
            gpu = sb.readings(sb.gpu_images(r, SPARKLE_PAINT, case, size=192, incidences=(15.0,),
                                            fields={"light_mode": config["light_mode"], "passes": config["passes"],
                                                    "lod": config["lod"]}))
        except sb.NoFlakes:
            return 1.0
        truth = self._sparkle_truth
        return round(max(abs(gpu[k] / truth[k] - 1.0) for k in ("area_15", "intensity_15", "graininess")), 3)

    def error(self, config: dict, paint_id: str, mesh: str, tier: str) -> dict[str, dict]:
        """ΔE00 statistics of one configuration's frame (after JPEG) per metric ('edges', 'interior')."""
        import simplejpeg
        from PIL import Image

        expected, masks = self.reference(paint_id, mesh)
        size = tuple(max(1, int(round(s * config["scale"]))) for s in ERROR_SIZE)
        state = self.state(config, paint_id, mesh, size, lod=tier)
        drawn = self.renderer.config
        # colour in expectation (module docstring): the flakes' factor at its mean, 1
        self.renderer.config = replace(drawn, feature_filter=_flakes_at_expectation(drawn.feature_filter))
        try:
            frame = self.renderer.render_at(state, size, config["samples"], labels=False, coarse=config["coarse"])
        finally:
            self.renderer.config = drawn
        if size != ERROR_SIZE:
            frame = np.asarray(Image.fromarray(frame).resize(ERROR_SIZE, Image.BILINEAR))
        if config["jpeg"] is not None:
            frame = simplejpeg.decode_jpeg(simplejpeg.encode_jpeg(np.ascontiguousarray(frame), quality=config["jpeg"],
                                                                  colorspace="RGB", colorsubsampling=config["subsampling"]))
        return {metric: common.delta_E_stats(frame, expected, mask) for metric, mask in masks.items()}


def _flakes_at_expectation(then=None):
    """A ``RenderConfig.feature_filter`` that turns the flakes off after ``then``."""
    def feature_filter(features):
        return replace(then(features) if then is not None else features, flakes=False)
    return feature_filter


def _mark(on: bool | None) -> str:
    return "reference" if on is None else ("yes" if on else "")


def _plot(rows: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    fig, ax = plt.subplots(figsize=(10, 6.5))
    for r in rows:
        on, default = r["pareto"], r["label"].startswith("default")
        if default:
            continue  # drawn last, on top
        if on is None:  # not sent by the server: the renderer's own floor
            ax.scatter(r["total_ms"], r["p95"], s=30, c="none", marker="s", edgecolors="0.3", zorder=2)
            ax.annotate(f"{r['label']} ({r['jpeg_kB'] / 1000:.1f} MB a frame: not sent)", (r["total_ms"], r["p95"]),
                        fontsize=7, xytext=(-6, -2), textcoords="offset points", ha="right")
            continue
        ax.scatter(r["total_ms"], r["p95"], s=45 if on else 22, c="tab:blue" if on else "0.65", zorder=3 if on else 2,
                   edgecolors="k" if on else "none", linewidths=0.5)
        ax.annotate(r["label"], (r["total_ms"], r["p95"]), fontsize=6, color="0.25", xytext=(4, 2), textcoords="offset points")
    for r in rows:
        if r["label"].startswith("default"):
            fast = r["total_ms"] < 100.0  # the interactive one sits at the left edge: label to its right
            ax.scatter(r["total_ms"], r["p95"], s=220, c="tab:red", marker="*", zorder=5, edgecolors="k", linewidths=0.6)
            ax.annotate(f"{r['label']}: {r['total_ms']:.0f} ms, p95 {r['p95']:.2f}", (r["total_ms"], r["p95"]), fontsize=8,
                        fontweight="bold", color="tab:red", xytext=(12, 22) if fast else (-12, -28), textcoords="offset points",
                        ha="left" if fast else "right", arrowprops={"arrowstyle": "-", "color": "tab:red", "lw": 0.6})
    front = sorted((r["total_ms"], r["p95"]) for r in rows if r["pareto"])
    ax.plot(*zip(*front), "-", c="tab:blue", lw=1, label="Pareto front (JPEG frames; ties within the noise)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_formatter(plain)
    ax.tick_params(which="minor", labelsize=7)
    ax.set_yticks([1.5, 2, 3, 4, 5, 7, 10, 15, 20, 30])
    ax.yaxis.set_major_formatter(plain)
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
    ax.set_xlabel("frame time at 1280x720 incl. JPEG, ms (median; 2-core CPU, llvmpipe)")
    ax.set_ylabel("p95 ΔE00 vs supersampled reference, silhouettes included\n(mean over 4 paints x car, sphere)")
    ax.set_title("Speed against error (red stars: the defaults)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def replot() -> None:
    """Redraw docs/pareto.png from docs/results/pareto.json (no measuring)."""
    import json

    _plot(json.loads((common.RESULTS / f"{NAME}.json").read_text())["rows"], common.DOCS / "pareto.png")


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

        def averaged(metric, errors=errors):
            return {s: round(float(np.mean([e[metric][s] for e in errors.values()])), 3) for s in ("mean", "p95", "max")}

        stats, inner = averaged("edges"), averaged("interior")
        row = {"label": label, **config, "tier_at_1280x720": tier, **timing, **stats, "sparkle": bench.sparkle(config),
               "p95_worst": max(e["edges"]["p95"] for e in errors.values()),
               "interior": {**inner, "p95_worst": max(e["interior"]["p95"] for e in errors.values())}, "per_paint": errors}
        rows.append(row)
        print(f"[{k + 1}/{len(configs)} {time.perf_counter() - start:5.0f} s] {label:<24} {row['total_ms']:8.1f} ms  "
              f"ΔE00 mean {stats['mean']:.3f} p95 {stats['p95']:.3f} max {stats['max']:.1f}; "
              f"interior p95 {inner['p95']:.3f}  ({tier})", flush=True)
    sent = [r for r in rows if deliverable(r)]
    for row, on in zip(sent, acceptable_fronts(sent, SPARKLE_FRONT)):
        row["pareto"] = on
    for row, on in zip(sent, acceptable_fronts(sent, (*SPARKLE_FRONT, "jpeg_kB"))):
        row["pareto_with_bytes"] = on
    inner = [{"total_ms": r["total_ms"], "p95": r["interior"]["p95"], "sparkle": r["sparkle"]} for r in sent]
    for row, on in zip(sent, acceptable_fronts(inner, SPARKLE_FRONT)):
        row["interior"]["pareto"] = on
    for row in rows:
        if not deliverable(row):
            row["pareto"] = row["pareto_with_bytes"] = row["interior"]["pareto"] = None
    defaults = {r["label"]: {"time, p95": r["pareto"], "time, p95, bytes": r["pareto_with_bytes"]}
                for r in rows if r["label"].startswith("default")}
    print("defaults on the Pareto front:", defaults, flush=True)
    info["load_average_1min_end"] = common.machine()["load_average_1min"]
    command = "python -m server bench pareto" + (" --quick" if args.quick else "")
    payload = {"machine": info, "command": command, "time_size": TIME_SIZE, "error_size": ERROR_SIZE,
               "reference_supersample": REFERENCE_SUPERSAMPLE, "edge_band_px": EDGE_BAND_PX,
               "noise": {k: {"kind": kind, "size": size} for k, (kind, size) in NOISE.items()}, "paints": paints,
               "time_paint": TIME_PAINT, "defaults_on_front": defaults, "rows": rows}
    print("wrote", common.write_json(NAME, payload))
    table = common.markdown_table(
        ["configuration", "tier", "render ms", "JPEG ms", "total ms", "JPEG kB", "ΔE00 mean", "p95", "max", "worst p95",
         "sparkle error", "front", "front with bytes", "interior mean", "interior p95", "front (interior)"],
        [[r["label"], r["tier_at_1280x720"], r["ms_median"], r["jpeg_ms"], r["total_ms"], r["jpeg_kB"], r["mean"], r["p95"], r["max"],
          r["p95_worst"], r["sparkle"], _mark(r["pareto"]), _mark(r["pareto_with_bytes"]), r["interior"]["mean"], r["interior"]["p95"],
          _mark(r["interior"]["pareto"])] for r in rows])
    md = "\n".join([
        "# Speed against error", "",
        f"{common.machine_line(info)}. Time: median render + readback of the car at {TIME_SIZE[0]}x{TIME_SIZE[1]} "
        f"({TIME_PAINT}) + JPEG encode. Error: ΔE00 against the reference evaluator at {ERROR_SIZE[0]}x{ERROR_SIZE[1]} "
        f"(mean over {', '.join(paints)} x car, sphere; after JPEG), the reference supersampled "
        f"{REFERENCE_SUPERSAMPLE}x{REFERENCE_SUPERSAMPLE} per pixel and box-filtered in linear light; ΔE00 mean / p95 / max "
        f"over every pixel paint covers (silhouettes included; the Pareto front is on this p95), and the interior metric "
        f"over fully painted pixels more than {EDGE_BAND_PX} px from a silhouette. Fronts over the JPEG-encoded "
        f"configurations (what the server can send), a point dominated only where another is better by more than the "
        f"noise (5 % of time, 0.05 ΔE00 of p95, 0.1 of sparkle error, 2 % of bytes), over time, p95 and the sparkle "
        f"error ({SPARKLE_PAINT} at the 0.5 m footprint against the flake-level truth: the largest relative error of "
        f"sparkle area, intensity and graininess; 1 = no flakes drawn; over {SPARKLE_BOUND:g} is off every front), the "
        f"ΔE00 frames drawn with the flakes at their expectation (colour in expectation, sparkle by its statistics); "
        f"'front with bytes' adds the frame's size. "
        f"Command: `{command}`.", "",
        table, "", f"Defaults on the Pareto front: {defaults}.", "", "![pareto](../pareto.png)"])
    print("wrote", common.write_markdown(NAME, md))
    _plot(rows, common.DOCS / "pareto.png")
    print("wrote", common.DOCS / "pareto.png")
    bench.renderer.release()
    return 0
