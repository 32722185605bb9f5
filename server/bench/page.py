"""``python -m server bench page``: the review page itself as the benchmark (issue 16, item 1).

Starts ``python -m server serve`` (a fresh server per window configuration), waits until
``/healthz`` says ready (the warm-up done), then drives the real page in headless Chromium
(Playwright; Debian's ``/usr/bin/chromium``) and measures what a user feels:

* time to first frame: from navigation on the just-ready server (``cold``) and again from a new
  tab on the same server (``warm``); the seconds from server start to ready beside them;
* drags 1, 2 and 5 (of five): mouse down in the canvas, pointer moves at ``--hz`` (60) for
  ``--drag-s`` (5 s), mouse up; frames received per second during the drag, frame-gap p50 / p95 /
  max, input-to-frame latency p50 / p95 (a pointer event to the first frame whose ``client_seq``
  covers the state it produced), and mouse-up to the still frame of the final state;
* paint switch, environment switch, light preset: click to the still frame of the new state
  (``data-badge`` 'still': a still-tier frame of the present state, never a pending stand-in);
* the load average at the start and the end of each configuration (the machine may be shared:
  every figure is only as quiet as that load).

Frames are timed in the page (``performance.now()`` when the page draws a frame, via the
stream's ``onFrame`` hook), pointer events by a capture listener on the canvas. Writes JSON to
``docs/results/page.json`` and a Markdown table to ``docs/results/page.md``. The default run is
one window (1280 x 720, devicePixelRatio 1); ``--full`` runs 1280 x 720 and 1440 x 900 at
devicePixelRatio 1 and 2.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from server.bench.stream import ServerProcess, machine
from server.bench import common
from server.bench.cpu import CpuAccount
from server.bench.common import fmt

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO_ROOT / "docs" / "results" / "page.json"
CHROMIUM = os.environ.get("CLEARCOAT_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]  # fmt: skip
#: Drags timed of the five made (the issue's 1st, 2nd and 5th).
REPORTED_DRAGS = (1, 2, 5)
DRAGS = 5
#: The longest wait for a still frame or a first frame before a figure is reported missing (s).
WAIT_S = 60.0
FULL_MATRIX = [(1280, 720, 1.0), (1440, 900, 1.0), (1280, 720, 2.0), (1440, 900, 2.0)]

#: Installed in the page after boot: timestamps of frames and pointer events.
INSTRUMENT = """() => {
  const c = window.clearcoat; const rec = { frames: [], inputs: [], ups: [], sends: [], arrivals: [], origin: performance.timeOrigin };
  window.__bench = rec;
  const hooks = c.stream.hooks; const onFrame = hooks.onFrame;
  hooks.onFrame = (bitmap, header, bytes, latency, current) => {
    onFrame(bitmap, header, bytes, latency, current);
    rec.frames.push({ t: performance.now(), seq: header.client_seq, tier: header.tier, pending: Boolean(header.pending),
                      w: header.width, h: header.height, render_ms: header.render_ms, encode_ms: header.encode_ms,
                      frame_id: header.frame_id, server_ms: header.server_time_ms, bytes, badge: document.body.dataset.badge });
  };
  // when each state message leaves and each frame message arrives (the still's breakdown)
  const stream = c.stream; const wsSend = stream.wsSend.bind(stream); const onBinary = stream.onBinary.bind(stream);
  stream.wsSend = (text) => {
    if (text.startsWith('{"type":"state"')) rec.sends.push({ t: performance.now(), seq: JSON.parse(text).seq });
    wsSend(text);
  };
  stream.onBinary = (buf) => { rec.arrivals.push({ t: performance.now(), frame_id: new DataView(buf).getUint32(8, true) }); return onBinary(buf); };
  const canvas = document.getElementById('frame');
  // bubbling listeners on window run after the canvas's own handlers: the store holds the new state
  window.addEventListener('pointermove', (e) => { if (e.buttons) rec.inputs.push({ t: e.timeStamp, v: c.store.version }); });
  window.addEventListener('pointerup', (e) => { rec.ups.push({ t: e.timeStamp, v: c.store.version }); });
  return canvas.getBoundingClientRect().toJSON();
}"""

STILL_CURRENT = "() => document.body.dataset.badge === 'still' && document.body.dataset.connection === 'open'"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("page", help="the review page in headless Chromium: first frame, drags, switches")
    p.add_argument("--size", default="1280x720", help="window WxH in CSS pixels (default 1280x720)")
    p.add_argument("--dpr", type=float, default=1.0, help="devicePixelRatio (default 1)")
    p.add_argument("--full", action="store_true", help="1280x720 and 1440x900 at devicePixelRatio 1 and 2")
    p.add_argument("--drag-s", type=float, default=5.0, help="seconds per drag (default 5)")
    p.add_argument("--hz", type=float, default=60.0, help="pointer events per second while dragging (default 60)")
    p.add_argument("--cold-caches", action="store_true",
                   help="start the server on empty bake and LOD caches (the first start on a machine)")
    p.add_argument("--server-arg", action="append", default=[], help="extra flag for 'serve' (repeatable)")
    p.add_argument("--query", default="", help="the page address's query, e.g. 'reproject=0' (default: none)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--trace", type=Path, default=None,
                   help="keep the server's frame trace (server/stream/trace.py, JSON lines) of the last window here")
    p.add_argument("--reproject", action="store_true",
                   help="instead: the page's reprojection (server/bench/reproject.py): input-to-photon latency with it "
                        "off and on, with and without --link-delay-ms, and its error against the true frame")
    p.add_argument("--link-delay-ms", type=float, default=100.0,
                   help="--reproject: the slow link's round trip, half each way in the page (default 100)")
    p.add_argument("--screenshots", action="store_true", help="--reproject: mid-drag pictures into docs/")
    p.add_argument("--skip-error", action="store_true", help="--reproject: the latency only")
    p.add_argument("--reproject-out", type=Path, default=REPO_ROOT / "docs" / "results" / "page_reproject.json")
    p.set_defaults(handler=run)


def _pct(values, q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def _wait(page, predicate: str, timeout_s: float = WAIT_S) -> bool:
    try:
        page.wait_for_function(predicate, timeout=timeout_s * 1000)
        return True
    except Exception:
        return False


def _records(page) -> dict:
    return page.evaluate("() => { const r = window.__bench; const out = structuredClone(r); "
                         "for (const k of ['frames', 'inputs', 'ups', 'sends', 'arrivals']) r[k].length = 0; return out; }")  # fmt: skip


def _now(page) -> float:
    return float(page.evaluate("() => performance.now()"))


def still_breakdown(rec: dict, t_up: float, up_version: int, still: dict, trace: list[dict]) -> dict | None:
    """Where mouse-up to the still frame went (ms), from the page's records and the server's
    frame trace (server/stream/trace.py; both clocks Unix time on one machine).

    ``send``: pointer-up to the state message that carries it leaving the page (the page sends at
    most once an animation frame); ``to_server``: to the server having merged it; ``in_flight``:
    the rest of the render the GL thread was busy with then; ``interactive_after``: frames
    rendered after it before the still (count and ms); ``wait``: what is left before the still was
    claimed (the still delay, acknowledgements of frames in flight); ``render``: the still's render
    and read-back (the GL thread's measure, pipe included); ``encode_queue`` / ``encode``: its JPEG;
    ``to_page``: sent to arrived in the page; ``decode_draw``: arrived to drawn. None when a
    record is missing.
    """
    origin = rec["origin"]
    send = next((m for m in rec["sends"] if m["seq"] >= up_version and m["t"] >= t_up - 1.0), None)
    if send is None:
        return None
    merged = next((e for e in trace if e["kind"] == "state" and e["seq"] == send["seq"]), None)
    frames = [e for e in trace if e["kind"] == "frame"]
    arrival = next((a for a in rec["arrivals"] if a["frame_id"] == still["frame_id"] and a["t"] <= still["t"]), None)
    candidates = [e for e in frames if e["frame_id"] == still["frame_id"] and e["tier"] == "still"]
    if merged is None or arrival is None or not candidates:
        return None
    own = min(candidates, key=lambda e: abs(e["sent_ms"] - origin - arrival["t"]))
    t_merged = merged["t_ms"]
    session = [e for e in frames if e["session"] == own["session"]]
    busy = [e for e in session if e["claim_ms"] < t_merged < e["render_end_ms"]]
    between = [e for e in session if t_merged <= e["claim_ms"] < own["claim_ms"]]
    in_flight = busy[0]["render_end_ms"] - t_merged if busy else 0.0
    between_ms = sum(e["render_end_ms"] - e["claim_ms"] for e in between)
    return {
        "send_ms": send["t"] - t_up,
        "to_server_ms": t_merged - origin - send["t"],
        "in_flight_ms": in_flight,
        "interactive_frames_after": len(between),
        "interactive_after_ms": between_ms,
        "wait_ms": own["claim_ms"] - t_merged - in_flight - between_ms,
        "render_ms": own["render_end_ms"] - own["claim_ms"],
        "encode_queue_ms": own["encode_start_ms"] - own["render_end_ms"],
        "encode_ms": own["encode_ms"],
        "to_page_ms": arrival["t"] - (own["sent_ms"] - origin),
        "decode_draw_ms": still["t"] - arrival["t"],
        "kib": own["bytes"] / 1024,
        "size": [own["width"], own["height"]],
    }


def _drag(page, box: dict, seconds: float, hz: float, index: int, trace_path: Path | None = None,
          account: CpuAccount | None = None) -> dict:
    """One drag across the canvas's middle, then the wait for the still frame; with ``account``,
    the CPU each process group spent during the drag (server/bench/cpu.py)."""
    _records(page)  # forget what came before
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    amplitude = 0.3 * box["width"]
    page.mouse.move(cx, cy)
    page.mouse.down()
    t_down = _now(page)
    cpu0 = account.snapshot() if account else None
    n = max(1, int(seconds * hz))
    start = time.perf_counter()
    for i in range(1, n + 1):
        due = start + i / hz
        pause = due - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        # a sweep back and forth: the camera keeps orbiting, every event a new state
        phase = (i / n) * 2 * np.pi * seconds / 2.5
        page.mouse.move(cx + amplitude * np.sin(phase), cy + 0.1 * amplitude * np.sin(2 * phase))
    cpu1 = account.snapshot() if account else None
    page.mouse.up()
    still = _wait(page, STILL_CURRENT)
    rec = _records(page)
    ups = rec["ups"]
    t_up = ups[-1]["t"] if ups else _now(page)
    up_version = ups[-1]["v"] if ups else 0
    during = [f for f in rec["frames"] if t_down <= f["t"] <= t_up]
    times = np.array([f["t"] for f in during])
    gaps = np.diff(times) if len(times) > 1 else np.array([])
    # input-to-frame: each pointer event to the first frame whose client_seq covers its state
    latencies = []
    frames = rec["frames"]
    j = 0
    for event in rec["inputs"]:
        while j < len(frames) and (frames[j]["t"] < event["t"] or frames[j]["seq"] < event["v"]):
            j += 1
        if j < len(frames):
            latencies.append(frames[j]["t"] - event["t"])
    after = [f for f in frames if f["t"] > t_up and f["badge"] == "still"]
    drag_s = (t_up - t_down) / 1000.0
    breakdown = None
    if still and after and trace_path is not None and trace_path.exists():
        from server.stream.trace import read_trace

        breakdown = still_breakdown(rec, t_up, up_version, after[0], read_trace(trace_path))
    return {
        "drag": index,
        "seconds": drag_s,
        "pointer_events": len(rec["inputs"]),
        "pointer_hz": len(rec["inputs"]) / drag_s if drag_s > 0 else None,
        "frames": len(during),
        "fps": len(during) / drag_s if drag_s > 0 else None,
        "frame_gap_p50_ms": _pct(gaps, 50),
        "frame_gap_p95_ms": _pct(gaps, 95),
        "frame_gap_max_ms": float(gaps.max()) if len(gaps) else None,
        "latency_p50_ms": _pct(latencies, 50),
        "latency_p95_ms": _pct(latencies, 95),
        "interactive_frame_px": [during[-1]["w"], during[-1]["h"]] if during else None,
        "render_ms_p50": _pct([f["render_ms"] for f in during], 50),
        "kib_per_frame": float(np.mean([f["bytes"] for f in during])) / 1024 if during else None,
        "mouse_up_to_still_ms": (after[0]["t"] - t_up) if (still and after) else None,
        "cpu": CpuAccount.between(cpu0, cpu1, len(during)) if cpu0 and cpu1 else None,
        "up_to_still_breakdown": breakdown,
    }


def _gl_log(trace_path: Path | None, origin: float, t0: float, t1: float) -> list:
    """What the GL thread did from page time ``t0`` to ``t1`` (ms): (what, ms after t0 it began,
    its ms), from the frame trace: session frames ('frame <tier>') and other tasks (swatches are
    'background')."""
    if trace_path is None or not trace_path.exists():
        return []
    from server.stream.trace import read_trace

    out = []
    for e in read_trace(trace_path):
        if e["kind"] == "frame":
            what, start, end = f"frame {e['tier']}", e["claim_ms"], e["render_end_ms"]
        elif e["kind"] == "task":
            what, start, end = e["what"], e["start_ms"], e["end_ms"]
        else:
            continue
        if end - origin >= t0 and start - origin <= t1:
            out.append((what, round(start - origin - t0), round(end - start)))
    return sorted(out, key=lambda x: x[1])


def _switch(page, action, what: str, trace_path: Path | None = None) -> dict:
    """``action(page)`` changes the state; the time to the still frame of the new state."""
    _wait(page, STILL_CURRENT)
    _records(page)
    t0 = _now(page)
    action(page)
    ok = _wait(page, "() => document.body.dataset.badge !== 'still'", 5.0) and _wait(page, STILL_CURRENT)
    rec = _records(page)
    stills = [f for f in rec["frames"] if f["badge"] == "still" and not f["pending"]]
    pending = [f for f in rec["frames"] if f["pending"]]
    return {
        "switch": what,
        "to_still_ms": (stills[0]["t"] - t0) if (ok and stills) else None,
        "first_frame_ms": (rec["frames"][0]["t"] - t0) if rec["frames"] else None,
        "pending_frames": len(pending),
        "frames": len(rec["frames"]),
        # each frame up to the still: tier, its render ms (header), when the page drew it (ms after the click)
        "frame_log": [(f["tier"], round(f["render_ms"], 1), round(f["t"] - t0, 1)) for f in rec["frames"]
                      if not stills or f["t"] <= stills[0]["t"]],
        "gl_log": _gl_log(trace_path, rec["origin"], t0, stills[0]["t"]) if stills else [],
    }


def _pick_other_paint(page) -> None:
    current = page.evaluate("() => window.clearcoat.store.get().paints[0]")
    ids = page.evaluate("() => [...document.querySelectorAll('button.pick')].map((b) => b.dataset.paint)")
    target = next(pid for pid in ids if pid != current)
    page.click(f'button.pick[data-paint="{target}"]')


def _other_environment(page) -> None:
    values = page.evaluate("() => [...document.querySelectorAll('#environment option')].map((o) => o.value)")
    current = page.evaluate("() => window.clearcoat.store.get().environment")
    page.select_option("#environment", next(v for v in values if v != current))


def _light_preset(page) -> None:
    """Click the last light preset, or the first if the last is what the page shows already."""
    buttons = page.evaluate("() => [...document.querySelectorAll('[data-light-preset]')].map((b) => b.dataset.lightPreset)")
    before = page.evaluate("() => JSON.stringify(window.clearcoat.store.get().lights)")
    page.click(f'[data-light-preset="{buttons[-1]}"]')
    if page.evaluate("() => JSON.stringify(window.clearcoat.store.get().lights)") == before:
        page.click(f'[data-light-preset="{buttons[0]}"]')


def _open(browser, url: str, width: int, height: int, dpr: float):
    context = browser.new_context(viewport={"width": width, "height": height}, device_scale_factor=dpr, bypass_csp=True)
    page = context.new_page()
    t0 = time.perf_counter()
    page.goto(url)
    first = _wait(page, "() => Number(document.body.dataset.frames) > 0")
    first_s = time.perf_counter() - t0 if first else None
    still = _wait(page, STILL_CURRENT)
    still_s = time.perf_counter() - t0 if still else None
    return context, page, first_s, still_s


def run_config(browser, width: int, height: int, dpr: float, args) -> dict:
    load_start = os.getloadavg()
    env_backup = dict(os.environ)
    caches = None
    if args.cold_caches:
        caches = tempfile.mkdtemp(prefix="clearcoat-page-caches-")
        os.environ["CLEARCOAT_CACHE_DIR"] = str(Path(caches) / "textures")
        os.environ["CLEARCOAT_LOD_CACHE_DIR"] = str(Path(caches) / "lod")
        os.environ["CLEARCOAT_STAGE_CACHE_DIR"] = str(Path(caches) / "stage")  # floor bakes, environment arrays
    trace_dir = tempfile.mkdtemp(prefix="clearcoat-page-trace-")
    trace_path = Path(trace_dir) / "frames.jsonl"
    os.environ["CLEARCOAT_FRAME_TRACE_PATH"] = str(trace_path)
    t_start = time.perf_counter()
    server = ServerProcess(list(args.server_arg))
    os.environ.clear()
    os.environ.update(env_backup)
    try:
        ready_s = server.wait_ready()
        import httpx

        health = httpx.get(server.http + "/healthz", timeout=5.0).json()
        context, page, first_cold, still_cold = _open(browser, server.http + "/" + (f"?{args.query}" if args.query else ""), width, height, dpr)
        box = page.evaluate(INSTRUMENT)
        account = CpuAccount(server.proc.pid)
        drags = [_drag(page, box, args.drag_s, args.hz, k, trace_path, account) for k in range(1, DRAGS + 1)]
        switches = [_switch(page, _pick_other_paint, "paint", trace_path),
                    _switch(page, _other_environment, "environment", trace_path),
                    _switch(page, _light_preset, "light preset", trace_path)]  # fmt: skip
        context.close()
        context, page, first_warm, still_warm = _open(browser, server.http + "/" + (f"?{args.query}" if args.query else ""), width, height, dpr)
        context.close()
        total_s = time.perf_counter() - t_start
    finally:
        server.stop()
        if caches:
            shutil.rmtree(caches, ignore_errors=True)
        if args.trace is not None and trace_path.exists():
            shutil.copyfile(trace_path, args.trace)
        shutil.rmtree(trace_dir, ignore_errors=True)
    by_index = {d["drag"]: d for d in drags}
    first, fifth = by_index[1]["fps"], by_index[DRAGS]["fps"]
    return {
        "window": [width, height], "device_pixel_ratio": dpr, "cold_caches": bool(args.cold_caches),
        "server_start_to_ready_s": ready_s, "warmup_s": health.get("warmup", {}).get("seconds"),
        "first_frame_cold_s": first_cold, "first_still_cold_s": still_cold,
        "first_frame_warm_s": first_warm, "first_still_warm_s": still_warm,
        "drags": [by_index[k] for k in REPORTED_DRAGS],
        "first_over_fifth_fps": (first / fifth) if first and fifth else None,
        "switches": switches,
        "load_average_start": load_start[0], "load_average_end": os.getloadavg()[0],
        "seconds": total_s,
    }  # fmt: skip




def markdown(report: dict) -> str:
    host = report["machine"]
    lines = [
        "# `python -m server bench page`: the review page in headless Chromium",
        "",
        f"Machine: {host['cpu']}, {host['cores']} cores, GL {host['gl_renderer']}; Chromium headless "
        f"(--disable-gpu). {common.machine_state(host)} "
        f"Command: `{report['command']}`. Drags of {report['drag_s']:.0f} s, pointer events at {report['hz']:.0f} Hz.",
        "",
        "| window | dpr | ready s | 1st frame cold / warm s | drag | fps | gap p50 / p95 / max ms | input→frame p50 / p95 ms "
        "| up→still ms | load start→end |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in report["runs"]:
        for i, d in enumerate(r["drags"]):
            head = (f"{r['window'][0]}×{r['window'][1]} | {r['device_pixel_ratio']:g} | {fmt(r['server_start_to_ready_s'], '.1f')} | "
                    f"{fmt(r['first_frame_cold_s'], '.2f')} / {fmt(r['first_frame_warm_s'], '.2f')}") if i == 0 else " | | | "  # fmt: skip
            load = f"{r['load_average_start']:.1f}→{r['load_average_end']:.1f}" if i == 0 else ""
            lines.append(f"| {head} | {d['drag']} | {fmt(d['fps'], '.1f')} | {fmt(d['frame_gap_p50_ms'])} / {fmt(d['frame_gap_p95_ms'])} / "
                         f"{fmt(d['frame_gap_max_ms'])} | {fmt(d['latency_p50_ms'])} / {fmt(d['latency_p95_ms'])} | "
                         f"{fmt(d['mouse_up_to_still_ms'])} | {load} |")  # fmt: skip
    lines += ["", "| window | dpr | first drag / fifth (fps) | paint → still ms | environment → still ms | light preset → still ms |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for r in report["runs"]:
        s = {x["switch"]: x for x in r["switches"]}
        lines.append(f"| {r['window'][0]}×{r['window'][1]} | {r['device_pixel_ratio']:g} | {fmt(r['first_over_fifth_fps'], '.2f')} | "
                     f"{fmt(s['paint']['to_still_ms'])} | {fmt(s['environment']['to_still_ms'])} | "
                     f"{fmt(s['light preset']['to_still_ms'])} |")  # fmt: skip
    lines += ["", "Where a drag's CPU goes (server/bench/cpu.py): CPU ms per frame shown, by process group, and the "
              "frame rate the machine's cores allow for the product's share (server, its render and bake processes, "
              "the browser; the bench's driver and other jobs left out): cores × 1000 / that sum; 'browser elsewhere': "
              "the same for the server's share alone (a remote user's browser runs on their own machine).", "",
              "| window | dpr | drag | fps | server | render etc. | browser | driver | other jobs, cores | ceiling fps | browser elsewhere |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in report["runs"]:
        for d in r["drags"]:
            c = d.get("cpu")
            if not c:
                continue
            ms = c["cpu_ms_per_frame"]
            lines.append(f"| {r['window'][0]}×{r['window'][1]} | {r['device_pixel_ratio']:g} | {d['drag']} | {fmt(d['fps'], '.1f')} | "
                         f"{fmt(ms['server'])} | {fmt(ms['server children'])} | {fmt(ms['browser'])} | {fmt(ms['driver'])} | "
                         f"{fmt(c['cores_busy']['other'], '.2f')} | {fmt(c['ceiling_fps'], '.1f')} | "
                         f"{fmt(c['server_ceiling_fps'], '.1f')} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    if args.reproject:
        from server.bench.reproject import run as run_reproject

        return run_reproject(args, sys.modules[__name__])  # it drives the page with this module's drags
    from playwright.sync_api import sync_playwright

    configs = FULL_MATRIX if args.full else [(*(int(v) for v in args.size.lower().split("x")), args.dpr)]
    host = machine()
    print(f"machine: {host['cpu']}, {host['cores']} cores, GL: {host['gl_renderer']}; load average {os.getloadavg()[0]:.1f}")
    runs = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            for width, height, dpr in configs:
                print(f"\n{width}x{height} at devicePixelRatio {dpr:g} ...", flush=True)
                r = run_config(browser, width, height, dpr, args)
                runs.append(r)
                print(f"  ready {fmt(r['server_start_to_ready_s'], '.1f')} s; first frame cold {fmt(r['first_frame_cold_s'], '.2f')} s, "
                      f"warm {fmt(r['first_frame_warm_s'], '.2f')} s; load {r['load_average_start']:.1f} -> {r['load_average_end']:.1f}")  # fmt: skip
                for d in r["drags"]:
                    print(f"  drag {d['drag']}: {fmt(d['fps'], '.1f')} fps, gap p50/p95/max {fmt(d['frame_gap_p50_ms'])}/"
                          f"{fmt(d['frame_gap_p95_ms'])}/{fmt(d['frame_gap_max_ms'])} ms, input->frame p50/p95 "
                          f"{fmt(d['latency_p50_ms'])}/{fmt(d['latency_p95_ms'])} ms, up->still {fmt(d['mouse_up_to_still_ms'])} ms")  # fmt: skip
                    if d.get("cpu"):
                        ms = d["cpu"]["cpu_ms_per_frame"]
                        print(f"    cpu ms/frame: server {ms['server']:.0f}, render etc. {ms['server children']:.0f}, "
                              f"browser {ms['browser']:.0f}, driver {ms['driver']:.0f}; other jobs "
                              f"{d['cpu']['cores_busy']['other']:.2f} cores; ceiling {fmt(d['cpu']['ceiling_fps'], '.1f')} fps, "
                              f"{fmt(d['cpu']['server_ceiling_fps'], '.1f')} with the browser elsewhere")  # fmt: skip
                    b = d.get("up_to_still_breakdown")
                    if b:
                        print("    up->still ms: " + ", ".join(f"{k.removesuffix('_ms')} {v:.0f}" if isinstance(v, float) else f"{k} {v}"
                                                         for k, v in b.items()))  # fmt: skip
                for s in r["switches"]:
                    print(f"  {s['switch']} -> still {fmt(s['to_still_ms'])} ms ({s['pending_frames']} pending frames; "
                          f"tier, render ms, drawn at ms: {s['frame_log']}; GL thread: {s['gl_log']})")
        finally:
            browser.close()
    report = {
        "bench": "page",
        "machine": host,
        "command": "python -m server bench page " + " ".join(sys.argv[3:]),
        "drag_s": args.drag_s,
        "hz": args.hz,
        "runs": runs,
    }
    report["note"] = common.machine_state(host).replace("**", "")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    md = args.out.with_suffix(".md")
    md.write_text(markdown(report))
    print(f"\nwrote {args.out} and {md}")
    return 0
