"""``python -m server.bench.report``: the headline figures of docs/speed-error.md from the
results the four benchmark commands wrote (docs/results/{table1,pareto,traffic,hardcases}.json).

The section between ``<!-- HEADLINE -->`` and ``<!-- /HEADLINE -->`` in docs/speed-error.md is
rewritten; the rest of the report is prose and stays as written. Each figure carries the
machine and the command that reproduces it.
"""

from __future__ import annotations

import json
import re

from server.bench import common

REPORT = common.DOCS / "speed-error.md"
START, END = "<!-- HEADLINE -->", "<!-- /HEADLINE -->"


def _load(name: str) -> dict | None:
    path = common.RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.is_file() else None


def headline() -> str:
    lines = ["| figure | value | machine | command |", "|---|---|---|---|"]
    t1 = _load("table1")
    if t1:
        m = common.machine_line(t1["machine"])
        for mode in ("explicit", "sphere map"):
            row = next((r for r in t1["rows"] if r["row"] == "all six" and r["mode"] == mode and r["lights"] == 1
                        and r["passes"] == "single"), None)
            if row:
                lines.append(f"| Table 1 'all six', {mode}, 1 light, single pass, 500x500 | {row['fps']} fps "
                             f"(paper {row['paper_hz']} Hz) | {m} | `{t1['command']}` |")
    pa = _load("pareto")
    if pa:
        m = common.machine_line(pa["machine"])
        for r in pa["rows"]:
            if r["label"].startswith("default"):
                fronts = f"time and p95: {'yes' if r['pareto'] else 'no'}"
                if "pareto_with_bytes" in r:
                    fronts += f"; with bytes: {'yes' if r['pareto_with_bytes'] else 'no'}"
                lines.append(f"| {r['label']}: car 1280x720 frame + JPEG; ΔE00 mean / p95 vs the supersampled reference, "
                             f"silhouettes included | {r['total_ms']} ms, {r['jpeg_kB']} kB; {r['mean']} / {r['p95']} "
                             f"(on the Pareto front, {fronts}) | {m} | `{pa['command']}` |")
    tr = _load("traffic")
    if tr:
        m = common.machine_line(tr["machine"])
        t = tr["target"]
        lines.append(f"| traffic, {tr['cars']} cars, {tr['size']}: automatic LOD vs all full | {t['speedup']}x at mean ΔE00 "
                     f"{t['mean_dE_image']} (target >= 3x at <= 1.0: {'met' if t['met'] else 'missed'}) | {m} | `{tr['command']}` |")
    hc = _load("hardcases")
    if hc:
        m = common.machine_line(hc["machine"])
        ok = sum(r["within_5"] for r in hc["continuity"])
        lines.append(f"| hard cases within ΔE00 {hc['bound_dE']:g} under a {hc['step_deg']} deg step | {ok} of {len(hc['continuity'])} "
                     f"| {m} | `{hc['command']}` |")
    return "\n".join(lines)


def main() -> int:
    text = REPORT.read_text() if REPORT.is_file() else f"# Speed against error\n\n{START}\n{END}\n"
    block = f"{START}\n{headline()}\n{END}"
    text = re.sub(re.escape(START) + ".*?" + re.escape(END), lambda _: block, text, flags=re.S) if START in text \
        else text + "\n" + block + "\n"
    REPORT.write_text(text)
    print("wrote", REPORT)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
