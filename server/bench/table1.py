"""``python -m server bench table1``: the paper's Table 1 (sec. 3.3) on this machine.

Rows colour / + particles / + correction / + environment / colour + orange peel + environment /
all six, x explicit and sphere map, x 1, 4, 16 and 64 lights, x multi-pass and single-pass;
500 x 500, the built-in car, no antialiasing; medians of repeated frames (render + display pass
+ readback). The measuring loop is :func:`server.bench.render.run_table1` (one definition in the
project); this command adds the paper's figures beside ours, the ratio, the markdown table and
``docs/table1.png``.
"""

from __future__ import annotations

import argparse

from server.bench import common
from server.bench.render import BENCH_PAINT, PAPER_TABLE1, TABLE1_FEATURES, run_table1

NAME = "table1"
#: The paper's machine, quoted beside its figures.
PAPER_MACHINE = "Pentium III 800 MHz, GeForce 2 GTS"


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(NAME, help="the paper's Table 1 rows on this machine (500x500, car)")
    parser.add_argument("--repeats", type=int, default=5, help="frames timed per cell (median)")
    parser.add_argument("--budget-s", type=float, default=3.0, help="stop timing a cell after this long (>= 3 frames)")
    parser.add_argument("--lights", default="1,4,16,64", help="comma-separated light counts")
    parser.set_defaults(handler=run)


def _markdown(rows: list[dict], info: dict, command: str) -> str:
    counts = sorted({r["lights"] for r in rows})
    header = ["row", "mode", "passes"] + [f"{n} light{'s' if n > 1 else ''} fps" for n in counts] + \
             ["paper 1 / 4 Hz", "ours / paper (1 light)"]
    table = []
    for row_name in TABLE1_FEATURES:
        for mode in ("explicit", "sphere map"):
            for passes in ("multi", "single"):
                cells = {r["lights"]: r for r in rows if r["row"] == row_name and r["mode"] == mode and r["passes"] == passes}
                if not cells:
                    continue
                paper = PAPER_TABLE1[row_name][0 if mode == "explicit" else 2:][:2]
                ratio = cells[1]["fps"] / paper[0] if 1 in cells and paper[0] else None
                table.append([row_name, mode, passes] + [cells[n]["fps"] if n in cells else None for n in counts]
                             + [" / ".join("-" if p is None else f"{p}" for p in paper),
                                None if ratio is None else round(ratio, 2)])
    return "\n".join([
        "# Table 1 of the paper, reproduced",
        "",
        f"Ours: {common.machine_line(info)}; 500 x 500, the built-in car ({info.get('car_triangles')} triangles, "
        f"paint {BENCH_PAINT}), no AA, median of repeated frames, render + display + readback.",
        f"Paper: {PAPER_MACHINE}, ~52,000 triangles. Command: `{command}`.",
        "",
        common.markdown_table(header, table),
        "",
        "'sphere map' = the spheremap light mode with the environment as the paper's sphere map; "
        "'explicit' = per-pixel lights with the cube-map environment.",
    ])


def _plot(rows: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(TABLE1_FEATURES)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, mode in zip(axes, ("explicit", "sphere map")):
        x = np.arange(len(names))
        series = [("ours single, 1 light", "single", 1), ("ours multi, 1 light", "multi", 1),
                  ("ours single, 4 lights", "single", 4), ("ours multi, 4 lights", "multi", 4)]
        width = 0.15
        for k, (label, passes, n) in enumerate(series):
            fps = [next((r["fps"] for r in rows if r["row"] == nm and r["mode"] == mode and r["passes"] == passes
                         and r["lights"] == n), np.nan) for nm in names]
            ax.bar(x + (k - 2) * width, fps, width, label=label)
        for n, col in ((1, 0), (4, 1)):
            paper = [PAPER_TABLE1[nm][(0 if mode == "explicit" else 2) + col] for nm in names]
            paper = [np.nan if p is None else p for p in paper]
            ax.plot(x + 2 * width, paper, "k" + ("o" if n == 1 else "x"), label=f"paper, {n} light{'s' if n > 1 else ''}")
        ax.set_xticks(x, [n.replace("+", "+\n") for n in names], fontsize=7)
        ax.set_title(mode)
        ax.set_ylabel("frames per second")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Table 1: 500x500 car; ours on a 2-core CPU with Mesa llvmpipe, paper on a GeForce 2 GTS")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from server.render.context import create_context
    from server.render.renderer import Renderer

    ctx = create_context()
    renderer = Renderer(ctx)
    info = {**common.machine(ctx), "car_triangles": renderer.mesh("car").triangles, "paint": BENCH_PAINT}
    print(f"machine: {common.machine_line(info)}", flush=True)
    counts = tuple(int(n) for n in args.lights.split(","))

    def log(row):
        paper = f"  paper {row['paper_hz']} Hz" if row.get("paper_hz") else ""
        print(f"{row['row']:<42} {row['mode']:<10} {row['lights']:>2} lights {row['passes']:<6} "
              f"{row['fps']:7.1f} fps{paper}", flush=True)

    rows = run_table1(renderer, counts, args.repeats, args.budget_s, log)
    info["load_average_1min_end"] = common.machine()["load_average_1min"]
    command = f"python -m server bench table1 --repeats {args.repeats} --lights {args.lights}"
    payload = {"machine": info, "paper_machine": PAPER_MACHINE, "command": command, "rows": rows}
    print("wrote", common.write_json(NAME, payload))
    print("wrote", common.write_markdown(NAME, _markdown(rows, info, command)))
    _plot(rows, common.DOCS / "table1.png")
    print("wrote", common.DOCS / "table1.png")
    renderer.release()
    return 0
