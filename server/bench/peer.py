"""``python -m server bench peer``: our page against trame's VtkRemoteView, in one run (issue 16, item 7).

Both pages are driven the same way, one after the other on the same machine, in the same
headless Chromium (Playwright, Debian's ``/usr/bin/chromium``, ``--disable-gpu``) at the same
window size: mouse down in the middle of the view, pointer moves at ``--hz`` (60) for
``--drag-s`` seconds sweeping across the view, mouse up. One drag first to warm each up, then
``--drags`` measured drags; reported per page: frames delivered to the page per second of drag,
frame-gap p50 / p95 / max, and the pointer events the browser took per second (Playwright's
mouse moves wait for the page to take each one, so a page busy on its main thread takes fewer).

* **Ours**: ``python -m server serve`` and the review page, the built-in car, the default paint;
  frames counted by the page's own frame hook (``server/bench/page.py``'s instrument: one count
  per frame drawn).
* **The peer**: ``server/bench/trame_peer_app.py`` run by ``--trame-python`` (a side virtual
  environment with trame 4, trame-vtk and VTK; never the project's), the same car (the built-in
  mesh as loaded by the server, exported as PLY), in a browser window the size of our page's
  canvas (the view fills it: the same pixels to render), ``interactive_ratio`` 0.5, one sample a
  pixel (``--peer-multisamples``; VTK's default is 8), VTK rendering offscreen on EGL (llvmpipe
  here, as ours). Frames counted as the JPEG images the remote view receives:
  ``URL.createObjectURL`` of an ``image/*`` blob (how vtk.js's remote view shows each image in its
  <img>), hooked before the page loads, each with its pixel size read from the JPEG's header.

The first drag of each page is a warm-up; the measured drags follow, the same series for both
(:func:`drag_series`), with the load average at each drag's start.

The figure is the ratio of delivered fps, ours over the peer's (the issue's goal: >= 3). Writes
``docs/results/peer.json`` and ``docs/results/peer.md``. Without ``--trame-python`` (or when it
cannot import trame) the peer is skipped with a message and only our figures are written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from server.bench.page import CHROMIUM, CHROMIUM_ARGS, INSTRUMENT, _open
from server.bench.stream import ServerProcess, _free_port, machine
from server.bench import common

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO_ROOT / "docs" / "results" / "peer.json"
PEER_APP = Path(__file__).with_name("trame_peer_app.py")
#: Seconds the peer has to start (imports, the PLY read, the first render) and to show an image.
PEER_START_S = 180.0

#: Seconds the peer's page settles after its first full-size image before the first drag.
PEER_SETTLE_S = 1.0

#: Installed before the peer's page loads: a timestamp per image the remote view receives (vtk.js's
#: ViewStream turns every image message into a blob URL for its <img>), with the image's bytes and,
#: read from the JPEG's frame header (SOF0-3; no decode), its pixel size.
PEER_HOOK = """(() => {
  const rec = { frames: [] }; window.__peer = rec;
  const jpegSize = (b) => {
    for (let i = 2; i + 9 < b.length;) {
      if (b[i] !== 0xff) return null;
      const marker = b[i + 1];
      if (marker >= 0xc0 && marker <= 0xc3) return [(b[i + 7] << 8) | b[i + 8], (b[i + 5] << 8) | b[i + 6]];
      i += 2 + ((b[i + 2] << 8) | b[i + 3]);
    }
    return null;
  };
  const create = URL.createObjectURL;
  URL.createObjectURL = function (blob) {
    if (blob && typeof blob.type === 'string' && blob.type.startsWith('image/')) {
      const frame = { t: performance.now(), n: blob.size, w: null, h: null };
      rec.frames.push(frame);
      blob.slice(0, 65536).arrayBuffer().then((a) => {
        const size = jpegSize(new Uint8Array(a));
        if (size) [frame.w, frame.h] = size;
      });
    }
    return create.call(URL, blob);
  };
})()"""

#: Each page's frames so far: time (``performance.now()`` ms), pixel size, bytes.
OURS_FRAMES = "() => window.__bench.frames.map((f) => ({ t: f.t, w: f.w, h: f.h, n: f.bytes }))"
PEER_FRAMES = "() => window.__peer.frames.map((f) => ({ t: f.t, w: f.w, h: f.h, n: f.n }))"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("peer", help="our page against trame's VtkRemoteView: delivered fps while dragging")
    p.add_argument("--trame-python", type=Path, default=None,
                   help="a Python with trame 4, trame-vtk and vtk (a side venv; skipped without it)")  # fmt: skip
    p.add_argument("--size", default="1280x720", help="window WxH in CSS pixels (default 1280x720)")
    p.add_argument("--drag-s", type=float, default=5.0, help="seconds per drag (default 5)")
    p.add_argument("--hz", type=float, default=60.0, help="pointer events per second while dragging (default 60)")
    p.add_argument("--drags", type=int, default=3, help="measured drags per page (default 3)")
    p.add_argument("--warm-drags", type=int, default=1, help="unmeasured drags before them (default 1)")
    p.add_argument("--interactive-ratio", type=float, default=0.5, help="the peer's interactive_ratio (default 0.5)")
    p.add_argument("--peer-multisamples", type=int, default=0,
                   help="MSAA samples of the peer's render window (default 0: one sample a pixel, as our interactive "
                        "frames; VTK's own default is 8)")  # fmt: skip
    p.add_argument("--reproject-off", action="store_true",
                   help="also our page with its reprojection off (?reproject=0), on the same server")
    p.add_argument("--screenshots", type=Path, default=None, help="folder for a mid-drag PNG of each page")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.set_defaults(handler=run)


def drag_series(page, box: dict, frames_js: str, args, shot: Path | None = None) -> list[dict]:
    """``args.warm_drags`` unmeasured drags, then ``args.drags`` measured ones (the first with the
    screenshot ``shot``), a second apart: the same series for both pages."""
    for _ in range(args.warm_drags):
        drag(page, box, frames_js, args.drag_s, args.hz)
        time.sleep(1.0)
    drags = []
    for k in range(args.drags):
        drags.append(drag(page, box, frames_js, args.drag_s, args.hz, shot if k == 0 else None))
        time.sleep(1.0)
    return drags


def drag(page, box: dict, frames_js: str, seconds: float, hz: float, shot: Path | None = None) -> dict:
    """One drag across the middle of the view ``box`` (its client rect, CSS px), sweeping 0.3 of
    its width either way; frames delivered during it (``frames_js``: the page's frame
    timestamps, ``performance.now()`` ms)."""
    load = os.getloadavg()[0]
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    amplitude = 0.3 * box["width"]
    page.mouse.move(cx, cy)
    page.mouse.down()
    t_down = float(page.evaluate("() => performance.now()"))
    n = max(1, int(seconds * hz))
    start = time.perf_counter()
    for i in range(1, n + 1):
        pause = start + i / hz - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        phase = (i / n) * 2 * math.pi * seconds / 2.5
        page.mouse.move(cx + amplitude * math.sin(phase), cy + 0.1 * amplitude * math.sin(2 * phase))
        if shot is not None and i == n // 2:
            page.screenshot(path=str(shot))
    wall = time.perf_counter() - start
    t_up = float(page.evaluate("() => performance.now()"))
    page.mouse.up()
    during = [f for f in page.evaluate(frames_js) if t_down <= f["t"] <= t_up]
    times = np.array([f["t"] for f in during])
    gaps = np.diff(times)
    span_s = (t_up - t_down) / 1000.0
    sized = [f for f in during if f.get("w") and f.get("h")]
    return {
        "load_average": load,
        "seconds": span_s,
        "pointer_events": n,
        "pointer_hz": n / wall,
        "frames": int(len(times)),
        "fps": len(times) / span_s if span_s > 0 else None,
        "frame_gap_p50_ms": float(np.percentile(gaps, 50)) if len(gaps) else None,
        "frame_gap_p95_ms": float(np.percentile(gaps, 95)) if len(gaps) else None,
        "frame_gap_max_ms": float(gaps.max()) if len(gaps) else None,
        # the frames' own pixels (ours: the interactive tier's scale; the peer's: interactive_ratio)
        "frame_px_median": [int(np.median([f["w"] for f in sized])), int(np.median([f["h"] for f in sized]))] if sized else None,
        "kib_per_frame": float(np.mean([f["n"] for f in during])) / 1024 if during else None,
    }


def _summary(drags: list[dict]) -> dict:
    fps = [d["fps"] for d in drags if d["fps"] is not None]
    seconds = sum(d["seconds"] for d in drags)
    return {"drags": drags, "fps_median": float(np.median(fps)) if fps else None,
            # every measured drag's frames over their seconds (non-zero while any frame came)
            "fps_mean": sum(d["frames"] for d in drags) / seconds if seconds > 0 else None,
            "pointer_hz_median": float(np.median([d["pointer_hz"] for d in drags]))}  # fmt: skip


def measure_ours(browser, width: int, height: int, args) -> list[dict]:
    """Our page as the product opens it; with ``args.reproject_off`` then, on the same server, with
    the page's reprojection off (``?reproject=0``: no redraw at display rate in the page)."""
    server = ServerProcess([])
    pages = []
    try:
        ready_s = server.wait_ready()
        variants = [("clearcoat", "/", "peer-ours-drag.png")]
        if args.reproject_off:
            variants.append(("clearcoat, reprojection off", "/?reproject=0", "peer-ours-noreproject-drag.png"))
        for name, path, picture in variants:
            load = os.getloadavg()[0]
            context, page, first_s, _ = _open(browser, server.http + path, width, height, 1.0)
            box = page.evaluate(INSTRUMENT)  # the canvas's client rect
            shot = args.screenshots / picture if args.screenshots else None
            drags = drag_series(page, box, OURS_FRAMES, args, shot)
            context.close()
            pages.append({"page": name, "view_px": [round(box["width"]), round(box["height"])], "ready_s": ready_s,
                          "first_frame_s": first_s, "load_average_start": load,
                          "load_average_end": os.getloadavg()[0], **_summary(drags)})  # fmt: skip
    finally:
        server.stop()
    return pages


def _export_car(folder: Path) -> Path:
    """The built-in car as the server loads it (world frame, 106k triangles), as PLY."""
    import trimesh

    from server.geometry.builtin import resolve_mesh

    mesh = resolve_mesh("car")
    path = folder / "car.ply"
    trimesh.Trimesh(np.asarray(mesh.positions), np.asarray(mesh.indices), vertex_normals=np.asarray(mesh.normals),
                    process=False).export(path)  # fmt: skip
    return path


def peer_unavailable(trame_python: Path | None) -> str | None:
    """Why the peer cannot run (None: it can)."""
    if trame_python is None:
        return "no --trame-python given"
    if not Path(trame_python).exists():
        return f"{trame_python} does not exist"
    check = subprocess.run([str(trame_python), "-c", "import trame, trame_vtk, vtk; print(vtk.vtkVersion.GetVTKVersion())"],
                           capture_output=True, text=True)  # fmt: skip
    if check.returncode != 0:
        return f"{trame_python} cannot import trame, trame_vtk and vtk: {check.stderr.strip().splitlines()[-1:]}"
    return None


def _versions(trame_python: Path) -> dict:
    code = ("import json, importlib.metadata as m; print(json.dumps({p: m.version(p) for p in "
            "('trame', 'trame-vtk', 'trame-client', 'trame-server', 'vtk', 'wslink')}))")  # fmt: skip
    out = subprocess.run([str(trame_python), "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@contextlib.contextmanager
def start_peer(trame_python: Path, folder: Path, view: tuple[int, int], interactive_ratio: float = 0.5,
               multisamples: int = 0) -> Iterator[str]:  # fmt: skip
    """The peer app (``trame_python`` runs :data:`PEER_APP` on our car as PLY, written into
    ``folder`` with the app's log) until the block ends; yields its page's URL once it answers."""
    import httpx

    ply = _export_car(folder)
    port = _free_port()
    log = open(folder / "trame.log", "w")
    proc = subprocess.Popen([str(trame_python), str(PEER_APP), "--ply", str(ply), "--port", str(port),
                             "--width", str(view[0]), "--height", str(view[1]),
                             "--interactive-ratio", str(interactive_ratio), "--multisamples", str(multisamples)],
                            stdout=log, stderr=subprocess.STDOUT)  # fmt: skip
    try:
        t0 = time.monotonic()
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"the trame app exited with {proc.returncode} (log: {folder / 'trame.log'})")
            try:
                if httpx.get(f"http://127.0.0.1:{port}/index.html", timeout=1.0).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() - t0 > PEER_START_S:
                raise RuntimeError("the trame app did not answer")
            time.sleep(0.3)
        yield f"http://127.0.0.1:{port}/index.html"
    finally:
        proc.terminate()  # the process this bench started, by its pid
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()


def measure_peer(browser, args, folder: Path, view: tuple[int, int]) -> dict:
    """The peer in a browser window of ``view`` (CSS px: our canvas's size in our window, so that
    both render the same pixels; trame's remote view fills its window)."""
    load = os.getloadavg()[0]
    t0 = time.monotonic()
    with start_peer(args.trame_python, folder, view, args.interactive_ratio, args.peer_multisamples) as url:
        ready_s = time.monotonic() - t0
        context = browser.new_context(viewport={"width": view[0], "height": view[1]}, device_scale_factor=1.0)
        context.add_init_script(PEER_HOOK)
        page = context.new_page()
        t1 = time.perf_counter()
        page.goto(url)
        page.wait_for_function("() => window.__peer && window.__peer.frames.length > 0", timeout=PEER_START_S * 1000)
        first_s = time.perf_counter() - t1
        # the remote view is mounted once a still image of the view's own size has come (it asks
        # for a 30 px one first, then for its size until it gets it)
        page.wait_for_function(f"() => window.__peer.frames.some((f) => f.w === {view[0]} && f.h === {view[1]})",
                               timeout=PEER_START_S * 1000)  # fmt: skip
        time.sleep(PEER_SETTLE_S)
        box = {"x": 0, "y": 0, "width": view[0], "height": view[1]}
        shot = args.screenshots / "peer-trame-drag.png" if args.screenshots else None
        drags = drag_series(page, box, PEER_FRAMES, args, shot)
        if args.screenshots:
            time.sleep(2.0)  # the still image after the drag
            page.screenshot(path=str(args.screenshots / "peer-trame-still.png"))
        context.close()
    return {"page": "trame VtkRemoteView", "view_px": list(view), "versions": _versions(args.trame_python),
            "interactive_ratio": args.interactive_ratio, "multisamples": args.peer_multisamples,
            "ready_s": ready_s, "first_frame_s": first_s, "load_average_start": load,
            "load_average_end": os.getloadavg()[0], **_summary(drags)}  # fmt: skip


def _f(x, spec: str = ".1f") -> str:
    return common.fmt(x, spec)  # fps to a tenth


def markdown(report: dict) -> str:
    host = report["machine"]
    lines = [
        "# `python -m server bench peer`: our page against trame's VtkRemoteView",
        "",
        f"Machine: {host['cpu']}, {host['cores']} cores, GL {host['gl_renderer']}; headless Chromium (--disable-gpu), "
        f"window {report['window'][0]}×{report['window'][1]}, devicePixelRatio 1. {common.machine_state(host)} "
        f"Command: `{report['command']}`. Drags of {report['drag_s']:g} s, pointer events asked at "
        f"{report['hz']:g} Hz; {report.get('warm_drags', 1)} warm-up drag(s), then {report['drags']} measured, one page after the other in one run.",
        "",
        "| page | delivered fps (median, all drags) | per drag | gap p50 / p95 / max ms (first measured) "
        "| frame px (median) | KiB / frame | pointer events taken /s | load start→end |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in report["pages"]:
        d = r["drags"][0]
        per = ", ".join(_f(x["fps"]) for x in r["drags"])
        name = r["page"] + f" {r['view_px'][0]}×{r['view_px'][1]}"
        if "versions" in r:
            v = r["versions"]
            name += (f" (trame {v['trame']}, trame-vtk {v['trame-vtk']}, VTK {v['vtk']}, interactive_ratio {r['interactive_ratio']:g}, "
                     f"MSAA {r.get('multisamples', 8)})")  # fmt: skip
        gaps = f"{_f(d['frame_gap_p50_ms'], '.0f')} / {_f(d['frame_gap_p95_ms'], '.0f')} / "
        px = [x["frame_px_median"] for x in r["drags"] if x.get("frame_px_median")]
        kib = [x["kib_per_frame"] for x in r["drags"] if x.get("kib_per_frame")]
        lines.append(f"| {name} | {_f(r['fps_median'])}, {_f(r.get('fps_mean'), '.2f')} | {per} | {gaps}"
                     f"{_f(d['frame_gap_max_ms'], '.0f')} | {'×'.join(str(v) for v in px[len(px) // 2]) if px else '–'} | "
                     f"{_f(float(np.median(kib)) if kib else None)} | {_f(r['pointer_hz_median'])} | "
                     f"{r['load_average_start']:.1f}→{r['load_average_end']:.1f} |")  # fmt: skip
    if report.get("peer_skipped"):
        lines += ["", f"Peer skipped: {report['peer_skipped']}."]
    else:
        lines += ["", f"**Ratio of delivered fps, ours / trame: median drag {_f(report.get('fps_ratio'), '.2f')}, "
                      f"all measured drags {_f(report.get('fps_ratio_all_drags'), '.2f')}** (goal ≥ 3; '–': the peer "
                      "delivered no frame in its median drag)."]  # fmt: skip
        if report.get("fps_ratio_reproject_off"):
            lines += ["", f"With our page's reprojection off: {_f(report['fps_ratio_reproject_off'], '.2f')} (median drags)."]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from playwright.sync_api import sync_playwright

    width, height = (int(v) for v in args.size.lower().split("x"))
    skipped = peer_unavailable(args.trame_python)
    if skipped:
        print(f"peer skipped: {skipped} (make one outside the repository: python3 -m venv /work/trame-venv && "
              "/work/trame-venv/bin/pip install trame trame-vtk trame-vuetify vtk; then --trame-python /work/trame-venv/bin/python)")  # fmt: skip
    if args.screenshots:
        args.screenshots.mkdir(parents=True, exist_ok=True)
    host = machine()
    print(f"machine: {host['cpu']}, {host['cores']} cores, GL: {host['gl_renderer']}; load average {os.getloadavg()[0]:.1f}")
    pages = []
    with sync_playwright() as p, tempfile.TemporaryDirectory(prefix="clearcoat-peer-") as tmp:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            print("\nours ...", flush=True)
            pages.extend(measure_ours(browser, width, height, args))
            if not skipped:
                print("\ntrame ...", flush=True)
                pages.append(measure_peer(browser, args, Path(tmp), tuple(pages[0]["view_px"])))
            for r in pages:
                print(f"  {r['page']}: {_f(r['fps_median'])} fps delivered (drags: "
                      + ", ".join(_f(d["fps"]) for d in r["drags"]) + f"), pointer events taken {_f(r['pointer_hz_median'])}/s, "
                      f"load {r['load_average_start']:.1f} -> {r['load_average_end']:.1f}")  # fmt: skip
        finally:
            browser.close()
    ratio = ratio_mean = ratio_off = None
    if not skipped:
        peer = pages[-1]
        if pages[0]["fps_median"] and peer["fps_median"]:
            ratio = pages[0]["fps_median"] / peer["fps_median"]
        if pages[0]["fps_mean"] and peer["fps_mean"]:
            ratio_mean = pages[0]["fps_mean"] / peer["fps_mean"]
        if len(pages) == 3 and pages[1]["fps_median"] and peer["fps_median"]:
            ratio_off = pages[1]["fps_median"] / peer["fps_median"]
        print(f"\nours / trame delivered fps: median {_f(ratio, '.2f')}, all drags {_f(ratio_mean, '.2f')} (goal >= 3)"
              + (f"; reprojection off {_f(ratio_off, '.2f')}" if ratio_off else ""))  # fmt: skip
    report = {
        "bench": "peer",
        "machine": host,
        "command": "python -m server bench peer " + " ".join(sys.argv[3:]),
        "window": [width, height],
        "drag_s": args.drag_s,
        "hz": args.hz,
        "drags": args.drags,
        "warm_drags": args.warm_drags,
        "note": common.machine_state(host).replace("**", "") + " llvmpipe for both renderers.",
        "pages": pages,
        "fps_ratio": ratio,
        "fps_ratio_all_drags": ratio_mean,
        "fps_ratio_reproject_off": ratio_off,
        "peer_skipped": skipped,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    md = args.out.with_suffix(".md")
    md.write_text(markdown(report))
    print(f"\nwrote {args.out} and {md}")
    return 0
