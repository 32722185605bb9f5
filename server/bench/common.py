"""What the speed-against-error benchmarks share: the machine, frame timing, ΔE00 of frames,
result files (issue 6).

Timing and the machine description come from :mod:`server.bench.render` (one definition of each
in the project); this module adds the load average beside them, the display-referred ΔE00 of a
rendered frame against the reference evaluator, and the JSON / markdown writers.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from server.bench.render import machine as _machine
from server.bench.render import time_frames  # noqa: F401  (re-exported: one timing helper)

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "docs" / "results"
DOCS = REPO / "docs"


def machine(ctx=None) -> dict:
    """CPU, cores, Python, platform (bench.render.machine), the 1-minute load average and, with a
    context, GL_RENDERER / GL_VERSION."""
    info = _machine()
    try:
        info["load_average_1min"] = round(os.getloadavg()[0], 2)
    except OSError:
        pass
    if ctx is not None:
        from server.render.context import renderer_name

        info["gl_renderer"] = renderer_name(ctx)
        info["gl_version"] = ctx.info.get("GL_VERSION")
    return info


#: A 1-minute load average under this when a page bench starts (under the 2 cores, and it decays
#: over minutes from what ran before): no other job was running.
QUIET_LOAD = 2.0


def machine_state(info: dict) -> str:
    """What shared the machine in a browser bench, from :func:`machine`'s load at its start: quiet
    (nothing but the bench's own server, Chromium and driver, which load the 2 cores to 3-4 while a
    drag runs) or loaded by other jobs; markdown, for the results' header."""
    load = info.get("load_average_1min")
    if load is not None and load < QUIET_LOAD:
        return ("**Quiet machine**: no other job ran; the load per row is the bench's own (server, Chromium and "
                "the bench share the 2 cores).")
    return "**Loaded machine**: other jobs shared its 2 cores (load average per row)."


def machine_line(info: dict) -> str:
    """'2-core AMD EPYC, llvmpipe (...), load 4.2': the words printed beside every figure."""
    load = f", load average {info['load_average_1min']}" if "load_average_1min" in info else ""
    return f"{info.get('cores')}-core {info.get('cpu')}, {info.get('gl_renderer', 'no GL')}{load}"


def display(linear: np.ndarray, plan=None) -> np.ndarray:
    """Scene-linear (H, W, >=3) -> display-referred float RGB 0..1 (colorimetry.display_encode),
    with the exposure and white balance of ``plan`` (a ``server.plan.frame`` plan, e.g. a
    renderer's ``last_plan``: compare a reference with a frame in the frame's own display
    transform) or none."""
    from server.paint import colorimetry

    if plan is None:
        return colorimetry.display_encode(np.asarray(linear)[..., :3])
    return colorimetry.display_encode(np.asarray(linear)[..., :3], plan.exposure_ev, plan.adaptation_matrix)


def fmt(x, spec: str = ".0f") -> str:
    """A figure for a results table: ``format(x, spec)``, '–' where it was not measured (None)."""
    return "–" if x is None else format(x, spec)


def delta_E_stats(actual_display: np.ndarray, expected_display: np.ndarray, mask: np.ndarray) -> dict:
    """ΔE00 mean / p95 / max over ``mask`` of two display-referred images (floats 0..1 or uint8)."""
    from server.paint import colorimetry

    a, b = (np.asarray(x, np.float64) / (255.0 if np.asarray(x).dtype == np.uint8 else 1.0)
            for x in (actual_display, expected_display))
    stats = colorimetry.image_delta_E(a, b, mask)
    return {"mean": round(stats.mean, 3), "p95": round(stats.p95, 3), "max": round(stats.max, 2), "pixels": stats.pixels}


def write_json(name: str, payload: dict) -> Path:
    path = RESULTS / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1, default=float) + "\n")
    return path


def write_markdown(name: str, text: str) -> Path:
    path = RESULTS / f"{name}.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text if text.endswith("\n") else text + "\n")
    return path


def markdown_table(header: list[str], rows: list[list]) -> str:
    def cell(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)
