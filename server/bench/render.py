"""``python -m server bench render``: render + readback frame rates of the built-in car.

Rows (medians of repeated frames, each frame = draw + display pass + glReadPixels to a NumPy
array, the work a streamed frame costs before JPEG encoding):

* ``matrix``: 500 x 500 and 1280 x 720 x pass mode (single, multi, merged) x light mode
  (explicit, vertex, spheremap) x lights (1, 4, 16, 64), full model, no AA; plus the quality
  tiers (interactive: scale 0.5, no AA; still: full size, 4x MSAA).
* ``ablation``: the still frame at 1280 x 720 with one feature changed at a time (2x MSAA, one
  sample, no ambient term, one program for the unpainted parts, the stage off (and with it the
  car in the floor), the car in the floor off with the stage on, the studio stage), and the
  interactive tier with the stage on and off, timed round-robin; prints the stage's and the
  reflection's cost ratios.
* ``table1``: the paper's Table 1 (sec. 3.3): 500 x 500, the car body, rows colour / + particles /
  + correction / + environment / colour + orange peel + environment / all six, explicit and
  sphere map (the paper's "sphere map" = our ``spheremap`` light mode with the environment as a
  sphere map), 1 and 4 lights (16 and 64 added), multi-pass and single-pass; the paper's Hz beside.

Writes ``docs/results/bench_render.json`` with the machine (CPU model, cores, GL_RENDERER).
Figures depend on the machine and its load: quote them with the machine they came from.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO / "docs" / "results" / "bench_render.json"

#: The paper's Table 1 (Hz; Pentium III 800 MHz, GeForce 2 GTS, 500 x 500, ~52k triangles):
#: row -> (explicit 1 light, explicit 4 lights, sphere map 1 light, sphere map 4 lights).
PAPER_TABLE1 = {
    "colour": (10.6, 3.9, 28.3, 28.3),
    "colour+particles": (9.4, 3.7, 21.2, 21.2),
    "colour+particles+correction": (7.7, 3.4, 6.1, 6.1),
    "colour+particles+correction+environment": (7.7, 3.4, 6.1, 6.1),
    "colour+peel+environment": (7.7, None, 6.1, None),
    "all six": (6.1, None, 5.0, None),
}
#: row -> (flakes, correction pass, peel, environment)
TABLE1_FEATURES = {
    "colour": (False, False, False, False),
    "colour+particles": (True, False, False, False),
    "colour+particles+correction": (True, True, False, False),
    "colour+particles+correction+environment": (True, True, False, True),
    "colour+peel+environment": (False, False, True, True),
    "all six": (True, True, True, True),
}
#: A paint with flakes and orange peel, so every Table 1 feature has textures behind it.
BENCH_PAINT = "blue-metallic"


def machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}


def _lights(n: int):
    from server.scene import Light

    # a golden-angle spiral over the upper hemisphere, total irradiance about 2
    return [Light(azimuth_deg=(137.5 * i) % 360.0 - 180.0, elevation_deg=10.0 + 70.0 * (i + 0.5) / n,
                  irradiance=2.0 / n, cct_K=4000.0 + 50.0 * i) for i in range(n)]


def time_frames(render, repeats: int, budget_s: float) -> dict:
    """Median and spread of ``render()`` wall times (ms) after one warm-up frame."""
    render()  # warm-up: shader compile, bake, light-map bake
    times = []
    start = time.perf_counter()
    while len(times) < repeats and (len(times) < 3 or time.perf_counter() - start < budget_s):
        t0 = time.perf_counter()
        render()
        times.append((time.perf_counter() - t0) * 1000.0)
    median = statistics.median(times)
    return {"ms_median": round(median, 2), "fps": round(1000.0 / median, 2), "ms_min": round(min(times), 2),
            "ms_max": round(max(times), 2), "frames": len(times)}


def run_matrix(renderer, sizes, light_counts, repeats, budget_s, log) -> list[dict]:
    from server.scene import SceneState

    rows = []
    for width, height in sizes:
        for passes in ("single", "multi", "merged"):
            for light_mode in ("explicit", "vertex", "spheremap"):
                if passes == "merged" and light_mode != "spheremap":
                    continue  # merged is one baked texture: light mode does not apply
                for n in light_counts:
                    state = SceneState(paints=[BENCH_PAINT], mesh="car", lights=_lights(n),
                                       viewport={"width_px": width, "height_px": height},
                                       passes="single" if passes == "merged" else passes, light_mode=light_mode,
                                       lod="merged" if passes == "merged" else "full")
                    result = time_frames(lambda state=state, size=(width, height): renderer.render_at(state, size, 1),
                                         repeats, budget_s)
                    row = {"size": f"{width}x{height}", "passes": passes, "light_mode": light_mode, "lights": n,
                           "tier": "full-res-noaa", **result}
                    rows.append(row)
                    log(row)
    for width, height in sizes:
        for tier in ("interactive", "still"):
            state = SceneState(paints=[BENCH_PAINT], mesh="car", viewport={"width_px": width, "height_px": height}, lod="auto")
            result = time_frames(lambda state=state, tier=tier: renderer.render(state, quality=tier), repeats, budget_s)
            row = {"size": f"{width}x{height}", "passes": "single", "light_mode": "explicit", "lights": len(state.lights),
                   "tier": tier, "lod": renderer.last_plan.tiers, **result}
            rows.append(row)
            log(row)
    return rows


def run_table1(renderer, light_counts, repeats, budget_s, log) -> list[dict]:
    from server.render.renderer import configured
    from server.scene import SceneState

    rows = []
    # the paper's rows time the particle passes even where flakes are sub-pixel; the product
    # leaves them out there (exactly: the glint weight is 0), so the planner keeps them here
    for row_name, (flakes, correction, peel, env) in TABLE1_FEATURES.items():
        for mode in ("explicit", "sphere map"):
            for n in light_counts:
                for passes in ("multi", "single"):
                    def row_features(f, flakes=flakes, peel=peel, env=env):
                        return replace(f, flakes=f.flakes and flakes, peel=f.peel and peel,
                                       environment=f.environment if env else "none")
                    state = SceneState(paints=[BENCH_PAINT], mesh="car", lights=_lights(n), viewport={"width_px": 500, "height_px": 500},
                                       passes=passes, light_mode="spheremap" if mode == "sphere map" else "explicit", lod="full")
                    with configured(renderer, environment_kind="sphere" if mode == "sphere map" else "cube",
                                    correction_pass=correction, drop_invisible_flakes=False, feature_filter=row_features):
                        result = time_frames(lambda state=state: renderer.render_at(state, (500, 500), 1), repeats, budget_s)
                    paper = PAPER_TABLE1[row_name]
                    column = (0 if mode == "explicit" else 2) + (1 if n == 4 else 0)
                    row = {"row": row_name, "mode": mode, "lights": n, "passes": passes,
                           "paper_hz": paper[column] if n in (1, 4) else None, **result}
                    rows.append(row)
                    log(row)
    return rows


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("render", help="render+readback frame rates of the built-in car")
    parser.add_argument("--part", choices=("all", "matrix", "table1", "ablation", "reflection"), default="all",
                        help="reflection: the car in the floor on / off, still and interactive (not in 'all')")
    parser.add_argument("--repeats", type=int, default=7, help="frames timed per configuration (median)")
    parser.add_argument("--budget-s", type=float, default=4.0, help="stop timing a configuration after this long (>= 3 frames)")
    parser.add_argument("--quick", action="store_true", help="1 and 64 lights, 500x500 only (a smoke run)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.set_defaults(handler=run)


#: What one feature of the still frame costs: (label, samples, SceneState update, switches). Each
#: against the first row, the product's still frame. Samples 0: the interactive tier
#: (``Renderer.render(state, 'interactive')``: its scale, one sample, the coarse car), so the
#: stage's cost is measured in both tiers. Switches (absent: as the product runs): ``whole`` one
#: program for the unpainted parts too; ``opaque_glass`` the glass drawn opaque
#: (``SurfacePass.glass_apart`` False), which with the stage off is the frame before issue 17
#: (flat background, dark opaque glass): the baseline of the stage's cost; ``reflection`` False:
#: no car in the floor (``StageRenderer.car_reflection``), the floor reflecting the environment
#: alone. The stage off has no floor, so no reflection either: the stage's rows toggle it with
#: the stage, the reflection's row toggles it alone.
BEFORE_STILL = "before the stage: stage off, glass opaque"
BEFORE_INTERACTIVE = "interactive tier, before the stage: stage off, glass opaque"
STILL = "still frame: 4x MSAA, ambient, unpainted parts apart, stage, glass, car in the floor"
STAGE_OFF = "stage off (flat background, no floor, no reflection)"
NO_REFLECTION = "car in the floor off (stage on)"
INTERACTIVE = "interactive tier, stage, glass"
#: The interactive frame with the flakes at their mean (no sparkle, no flake texture): what the
#: sparkle costs a drag (docs/page-speed.md sec. 9), the lever the issue-16 note names.
NO_SPARKLE_INTERACTIVE = "interactive tier, flakes at their mean (no sparkle)"
ABLATION: tuple[tuple[str, int, dict, dict], ...] = (
    (STILL, 4, {}, {}),
    ("2x MSAA", 2, {}, {}),
    ("1 sample", 1, {}, {}),
    ("ambient term off", 4, {"ambient": False}, {}),
    ("one program for unpainted parts too", 4, {}, {"whole": True}),
    (STAGE_OFF, 4, {"stage": "off"}, {}),
    (NO_REFLECTION, 4, {}, {"reflection": False}),
    ("studio stage", 4, {"stage": "studio"}, {}),
    (BEFORE_STILL, 4, {"stage": "off"}, {"opaque_glass": True}),
    (INTERACTIVE, 0, {}, {}),
    ("interactive tier, stage off", 0, {"stage": "off"}, {}),
    (BEFORE_INTERACTIVE, 0, {"stage": "off"}, {"opaque_glass": True}),
    (NO_SPARKLE_INTERACTIVE, 0, {}, {"flakes": False}),
)
#: The ratios printed after the rows: (label, numerator row, denominator row). The second is
#: issue 17's budget for the still frame (the stage with everything it brings against none: 1.3x).
ABLATION_RATIOS = (
    ("stage and glass, still: after / before", STILL, BEFORE_STILL),
    ("stage and glass, interactive: after / before", INTERACTIVE, BEFORE_INTERACTIVE),
    ("stage with the car in the floor, still: stage on / stage off", STILL, STAGE_OFF),
    ("car in the floor, still: on / off (stage on)", STILL, NO_REFLECTION),
    ("sparkle, interactive: flakes drawn / at their mean", INTERACTIVE, NO_SPARKLE_INTERACTIVE),
)


def run_ablation(renderer, repeats, budget_s, log, size=(1280, 720)) -> list[dict]:
    """Frame time of the default still state at ``size`` with one feature changed at a time
    (ABLATION), the variants timed round-robin in one process so machine load hits each alike;
    then the ratios of ABLATION_RATIOS."""
    import time

    import numpy as np

    from dataclasses import replace

    from server.render.renderer import configured
    from server.scene import SceneState, Stage

    base = SceneState(paints=[BENCH_PAINT], mesh="car", viewport={"width_px": size[0], "height_px": size[1]})
    variants = [(label, samples, base.model_copy(update={k: Stage(kind=v) if k == "stage" else v
                                                         for k, v in update.items()}), switches)
                for label, samples, update, switches in ABLATION]
    product_reflection = renderer.stage.car_reflection

    def render(samples, state, switches):
        renderer.surface.split_unpainted = not switches.get("whole", False)
        renderer.surface.glass_apart = not switches.get("opaque_glass", False)
        renderer.stage.car_reflection = switches.get("reflection", product_reflection)
        flakes_off = (lambda f: replace(f, flakes=False)) if switches.get("flakes", True) is False else None
        try:
            with configured(renderer, feature_filter=flakes_off):
                if samples == 0:
                    renderer.render(state, "interactive")
                else:
                    renderer.render_at(state, size, samples)
        finally:
            renderer.surface.split_unpainted = True
            renderer.surface.glass_apart = True
            renderer.stage.car_reflection = product_reflection

    for _, samples, state, switches in variants:  # compile and upload outside the timing
        render(samples, state, switches)
    times: dict[str, list[float]] = {label: [] for label, *_ in variants}
    start = time.perf_counter()
    for round_ in range(max(repeats, 3)):
        if round_ >= 3 and time.perf_counter() - start > budget_s * len(variants):
            break
        for label, samples, state, switches in variants:
            t0 = time.perf_counter()
            render(samples, state, switches)
            times[label].append(time.perf_counter() - t0)
    reference = float(np.median(times[variants[0][0]]))
    rows = []
    for label, samples, _, _ in variants:
        ms = float(np.median(times[label])) * 1000.0
        row = {"size": f"{size[0]}x{size[1]}", "tier": "ablation", "variant": label, "samples": samples,
               "ms_median": round(ms, 2), "fps": round(1000.0 / ms, 2), "frames": len(times[label]),
               "ratio_to_still": round(ms / (reference * 1000.0), 3)}
        rows.append(row)
        log(row)
    by_label = {row["variant"]: row["ms_median"] for row in rows}
    for label, on, off in ABLATION_RATIOS:
        if on in by_label and off in by_label and by_label[off] > 0:
            row = {"size": f"{size[0]}x{size[1]}", "tier": "ablation", "variant": label,
                   "ratio": round(by_label[on] / by_label[off], 3), "ms_median": by_label[on], "fps": 0.0}
            rows.append(row)
            print(f"{label}: {by_label[on]:.1f} / {by_label[off]:.1f} ms = {row['ratio']:.3f}x (one run)", flush=True)
    return rows


def run_reflection(renderer, repeats, budget_s, log, size=(1280, 720)) -> list[dict]:
    """The floor's reflection of the car (docs/stage.md, "Car in the floor"): the default state's
    still frame at ``size`` (4x MSAA) and its interactive tier with the car in the floor and
    without it (the floor reflecting the environment alone, as before), round-robin in one
    process; the ratios."""
    import time

    import numpy as np

    from server.scene import SceneState

    state = SceneState(paints=[BENCH_PAINT], mesh="car", viewport={"width_px": size[0], "height_px": size[1]})
    variants = [("still, car in the floor", "still", True), ("still, environment only (before)", "still", False),
                ("interactive, car in the floor", "interactive", True),
                ("interactive, environment only (before)", "interactive", False)]

    defaults = renderer.stage.car_reflection, renderer.stage.interactive_reflection

    def render(tier: str, on: bool) -> None:
        renderer.stage.car_reflection = renderer.stage.interactive_reflection = on
        try:
            renderer.render_at(state, size, 4) if tier == "still" else renderer.render(state, "interactive")
        finally:
            renderer.stage.car_reflection, renderer.stage.interactive_reflection = defaults

    for _, tier, on in variants:  # compile, bake and upload outside the timing
        render(tier, on)
    times: dict[str, list[float]] = {label: [] for label, *_ in variants}
    start = time.perf_counter()
    for round_ in range(max(repeats, 3)):
        if round_ >= 3 and time.perf_counter() - start > budget_s * len(variants):
            break
        for label, tier, on in variants:
            t0 = time.perf_counter()
            render(tier, on)
            times[label].append(time.perf_counter() - t0)
    rows = []
    for label, tier, _on in variants:
        ms = float(np.median(times[label])) * 1000.0
        row = {"size": f"{size[0]}x{size[1]}", "tier": tier, "variant": label, "ms_median": round(ms, 2),
               "fps": round(1000.0 / ms, 2), "frames": len(times[label]),
               "times_ms": [round(t * 1000.0, 1) for t in times[label]]}
        rows.append(row)
        log(row)
    for tier, (on, off) in (("still", (variants[0][0], variants[1][0])), ("interactive", (variants[2][0], variants[3][0]))):
        ratio = float(np.median(times[on]) / np.median(times[off]))
        rows.append({"size": f"{size[0]}x{size[1]}", "tier": tier, "variant": f"{tier}: car in the floor / without",
                     "ratio": round(ratio, 3)})
        print(f"{tier}: car in the floor / without = {ratio:.3f}x (one run)", flush=True)
    return rows


def _print_row(row: dict) -> None:
    keys = [k for k in ("size", "row", "mode", "passes", "light_mode", "lights", "tier", "variant") if k in row]
    label = "  ".join(f"{row[k]}" for k in keys)
    paper = f"  paper {row['paper_hz']} Hz" if row.get("paper_hz") else ""
    print(f"{label:<70} {row['fps']:>7.1f} fps  {row['ms_median']:>8.1f} ms{paper}", flush=True)


def run(args: argparse.Namespace) -> int:
    from server.render.context import create_context, renderer_name
    from server.render.renderer import Renderer

    ctx = create_context()
    renderer = Renderer(ctx)
    mesh = renderer.mesh("car")
    info = {**machine(), "gl_renderer": renderer_name(ctx), "gl_version": ctx.info.get("GL_VERSION"),
            "car_triangles": mesh.triangles, "paint": BENCH_PAINT,
            "note": "render + display pass + readback to NumPy, medians; machine shared with other work while measured"}
    print(f"machine: {info['cpu']}, {info['cores']} cores, {info['gl_renderer']}; car {mesh.triangles} triangles")
    sizes = [(500, 500)] if args.quick else [(500, 500), (1280, 720)]
    light_counts = (1, 64) if args.quick else (1, 4, 16, 64)
    # the parts not run keep their rows from the file, and the machine each part was measured on
    result: dict = {"machine": info, "machines": {}, "matrix": [], "table1": [], "ablation": []}
    if args.out.exists():
        try:
            result.update({k: v for k, v in json.loads(args.out.read_text()).items()
                           if k in ("machines", "matrix", "table1", "ablation", "reflection")})
        except (ValueError, OSError):
            pass
    parts = {"matrix": lambda: run_matrix(renderer, sizes, light_counts, args.repeats, args.budget_s, _print_row),
             "table1": lambda: run_table1(renderer, light_counts, args.repeats, args.budget_s, _print_row),
             "ablation": lambda: run_ablation(renderer, args.repeats, args.budget_s, _print_row),
             "reflection": lambda: run_reflection(renderer, args.repeats, args.budget_s, _print_row)}
    for part, run_part in parts.items():
        if args.part == part or (args.part == "all" and part != "reflection"):
            load = os.getloadavg()[0]
            result[part] = run_part()
            result["machines"][part] = {**info, "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                        "repeats": args.repeats, "budget_s": args.budget_s,
                                        "load_average_1min": [round(load, 1), round(os.getloadavg()[0], 1)]}
    result["machine"] = info
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    renderer.release()
    return 0
