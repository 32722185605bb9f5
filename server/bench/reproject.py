"""``python -m server bench page --reproject``: what the page's reprojection buys (issue 16, item 4).

Two measurements, both through the page's own code in headless Chromium:

* **Error** of a reprojected frame against the true one. The GL renderer draws the interactive
  frame of a view and, with its depth block, packs it as the server sends it
  (:func:`server.stream.frames.pack_frame`); the page's WebGL path (webui/js/reproject.js, on a
  canvas of its own) redraws it for the camera 1, 2 and 4 display frames later at a typical drag
  speed (:data:`DRAG_DEG_PER_S` at 60 Hz); that image is compared with the renderer's own frame
  of the later camera (ΔE00 over every pixel, mean and p95), beside the stale frame a page
  without reprojection shows meanwhile.
* **Latency** a user feels: ``python -m server serve``, the real page with ``?reproject=0`` and
  ``1``, with and without a slow link (``?link_delay_ms``: half of it on each way, in the page's
  send and receive paths); per case input-to-photon p50 / p95 (a pointer event to the first
  drawn canvas that shows it: a reprojected redraw or a frame) and input-to-frame p50 / p95 (to
  the first server frame that covers it: the server's own latency), frames per second.

Writes ``docs/results/page_reproject.json`` and ``.md``.
"""

from __future__ import annotations

import base64
import functools
import http.server
import io
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
from server.bench import common
from server.bench.common import fmt

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO_ROOT / "docs" / "results" / "page_reproject.json"
#: A typical orbit drag: 300 CSS px/s at the page's 0.3 deg/px (webui/js/camera.js) = 90 deg/s,
#: 1.5 deg per 60 Hz display frame.
DRAG_DEG_PER_S = 90.0
DISPLAY_HZ = 60.0
LAGS = (1, 2, 4)
#: The views the error is averaged over (server/presets.py keys), and the window they are seen in.
VIEWS = ("front34", "side", "rear34")
WINDOW = (1280, 720)

#: In the page: the frame message (base64) reprojected for `camera` by reproject.js on a canvas of
#: its own; the drawn pixels as a PNG data URL.
REPROJECT_JS = """async ([b64, camera, planeM]) => {
  const { parseFrame } = await import('/js/frame.js');
  const { Reprojector, parseDepth, inflateDepth, viewMatrix, matrixDistance } = await import('/js/reproject.js');
  const buf = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0)).buffer;
  const { header, jpeg, depth } = parseFrame(buf);
  const block = parseDepth(buf, depth);
  const codes = await inflateDepth(block);
  const bitmap = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
  const canvas = document.createElement('canvas');
  const r = window.__reprojector ??= Reprojector.create(canvas);
  r.setSource(bitmap, block, codes, planeM);
  r.draw(viewMatrix(camera));
  return { png: r.canvas.toDataURL('image/png'), header, stride: block.stride, size: [block.width, block.height],
           viewError: matrixDistance(viewMatrix(camera), block.view) };
}"""


#: The page's display rate while it runs: requestAnimationFrame times (the floor of a redraw's latency).
RAF_JS = """() => { window.__raf = []; window.__rafStop = false;
  const tick = (t) => { window.__raf.push(t); if (!window.__rafStop) requestAnimationFrame(tick); };
  requestAnimationFrame(tick); }"""


def _png(data_url: str) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(base64.b64decode(data_url.split(",", 1)[1]))).convert("RGB"))


def static_server(root: Path = REPO_ROOT / "webui") -> tuple[http.server.ThreadingHTTPServer, str]:
    """The page's files on a loopback port (the error study needs its modules, not a session)."""
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args) -> None:
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(root)))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd, f"http://127.0.0.1:{httpd.server_address[1]}/"


def frame_message(renderer, state, stride: int | None = None) -> tuple[bytes, np.ndarray]:
    """The interactive frame of ``state`` as the server sends it with depth, and its pixels."""
    from server.stream.frames import FrameHeader, encode_jpeg, pack_frame

    rgb, block = renderer.render_with_depth(state, "interactive", stride=stride)
    jpeg = encode_jpeg(rgb, 70, "420")  # Settings.frame_quality_interactive, the interactive subsampling
    header = FrameHeader(0, 1, 1, 1, rgb.shape[1], rgb.shape[0], 0.0, 0.0, 0.0, 0)
    return pack_frame(header, jpeg, block), rgb


def reproject_in_page(page, message: bytes, camera: dict, plane_m: float | None = None) -> tuple[np.ndarray, dict]:
    """``message`` reprojected by the page's WebGL path for ``camera`` (a SceneState camera dict);
    ``plane_m`` the background's proxy depth (the page passes its frame camera's ``distance_m``)."""
    out = page.evaluate(REPROJECT_JS, [base64.b64encode(message).decode(), camera, plane_m])
    return _png(out.pop("png")), out


def orbited(state, d_azimuth_deg: float):
    camera = state.camera.model_copy(update={"azimuth_deg": state.camera.azimuth_deg + d_azimuth_deg})
    return state.model_copy(update={"camera": camera})


def error_case(renderer, page, state, lag_frames: int, stride: int | None = None) -> dict:
    """ΔE00 of the reprojection ``lag_frames`` display frames on, against the true frame, beside
    the stale frame (no reprojection) and the JPEG of the true frame (the floor)."""
    import simplejpeg

    from server.paint.colorimetry import image_delta_E
    from server.stream.frames import encode_jpeg

    step = DRAG_DEG_PER_S / DISPLAY_HZ * lag_frames
    message, _ = frame_message(renderer, state, stride)
    later = orbited(state, step)
    true = renderer.render(later, "interactive")
    stale = simplejpeg.decode_jpeg(encode_jpeg(renderer.render(state, "interactive"), 70, "420"), colorspace="RGB")
    jpeg_floor = simplejpeg.decode_jpeg(encode_jpeg(true, 70, "420"), colorspace="RGB")
    warped, info = reproject_in_page(page, message, later.camera.model_dump(), state.camera.distance_m)
    r, s, f = image_delta_E(warped, true), image_delta_E(stale, true), image_delta_E(jpeg_floor, true)
    return {
        "lag_frames": lag_frames, "step_deg": step, "stride": info["stride"],
        "reprojected": {"mean": r.mean, "p95": r.p95}, "stale": {"mean": s.mean, "p95": s.p95},
        "jpeg_only": {"mean": f.mean, "p95": f.p95}, "frame_px": [true.shape[1], true.shape[0]],
        "images": (warped, true, stale),
    }  # fmt: skip


def error_study(browser, strides=(4, 2, 1)) -> list[dict]:
    from server.presets import CAMERA_PRESETS
    from server.render.renderer import Renderer
    from server.scene import SceneState

    httpd, url = static_server()
    renderer = Renderer()
    cases = []
    try:
        context = browser.new_context(viewport={"width": 800, "height": 600})
        page = context.new_page()
        page.goto(url + "css/app.css")  # any document of that origin: the modules import from it
        for key in VIEWS:
            camera = CAMERA_PRESETS[key].camera.model_dump()
            state = SceneState.model_validate({"camera": camera, "interacting": True,
                                               "viewport": {"width_px": WINDOW[0], "height_px": WINDOW[1]}})
            for stride in strides:
                for lag in LAGS if stride == strides[0] else (LAGS[-1],):
                    case = error_case(renderer, page, state, lag, stride)
                    images = case.pop("images")
                    case["view"] = key
                    cases.append(case)
                    print(f"  {key} stride {stride} lag {lag} ({case['step_deg']:.1f} deg): reprojected ΔE00 mean "
                          f"{case['reprojected']['mean']:.2f} p95 {case['reprojected']['p95']:.2f}; stale "
                          f"{case['stale']['mean']:.2f} / {case['stale']['p95']:.2f}", flush=True)  # fmt: skip
                    if key == VIEWS[0] and lag == 4 and stride == strides[0]:
                        _save_strip(images, REPO_ROOT / "docs" / "reproject-error.png")
        context.close()
    finally:
        renderer.release()
        httpd.shutdown()
    return cases


def _save_strip(images, path: Path) -> None:
    """Reprojected | true | stale frame, side by side."""
    from PIL import Image

    Image.fromarray(np.concatenate(images, axis=1)).save(path)


def latency_study(browser, args, bench) -> list[dict]:
    """The real page against a real server: reprojection off / on, with and without a slow link
    (``bench``: :mod:`server.bench.page`, whose drags and instrumentation it uses; passed in, not
    imported, as that module dispatches here)."""
    from server.bench.stream import ServerProcess

    INSTRUMENT, _drag, _open = bench.INSTRUMENT, bench._drag, bench._open

    server = ServerProcess(list(args.server_arg))
    rows = []
    try:
        server.wait_ready()
        for delay in (0.0, float(args.link_delay_ms)):
            for reproject in (0, 1):
                url = f"{server.http}/?reproject={reproject}&link_delay_ms={delay:g}"
                context, page, _, _ = _open(browser, url, *WINDOW, 1.0)
                box = page.evaluate(INSTRUMENT)
                if reproject:  # a drag frame from the default view: the picture of what the user sees
                    _shot(page, box, delay, args)
                _drag(page, box, min(args.drag_s, 2.0), args.hz, 0)  # a first drag: the interactive tier warm
                page.evaluate("() => window.clearcoat.photons.reset()")
                page.evaluate(RAF_JS)
                drag = _drag(page, box, args.drag_s, args.hz, 1)
                photons = page.evaluate("() => window.clearcoat.photons.samples")
                raf = np.diff(page.evaluate("() => { window.__rafStop = true; return window.__raf; }"))
                context.close()
                ms = [p["ms"] for p in photons]
                row = {
                    "link_delay_ms": delay, "reproject": bool(reproject),
                    "photon_p50_ms": _pct(ms, 50), "photon_p95_ms": _pct(ms, 95), "photon_samples": len(ms),
                    "reprojected_share": (sum(p["how"] == "reprojected" for p in photons) / len(ms)) if ms else None,
                    "frame_p50_ms": drag["latency_p50_ms"], "frame_p95_ms": drag["latency_p95_ms"],
                    "fps": drag["fps"], "kib_per_frame": drag["kib_per_frame"], "render_ms_p50": drag["render_ms_p50"],
                    "display_interval_p50_ms": _pct(raf, 50), "display_interval_p95_ms": _pct(raf, 95),
                    "load_average": os.getloadavg()[0],
                }  # fmt: skip
                rows.append(row)
                print(f"  link {delay:g} ms, reprojection {'on' if reproject else 'off'}: input->photon p50 "
                      f"{fmt(row['photon_p50_ms'])} p95 {fmt(row['photon_p95_ms'])} ms; input->frame p50 "
                      f"{fmt(row['frame_p50_ms'])} p95 {fmt(row['frame_p95_ms'])} ms; {fmt(row['fps'], '.1f')} fps", flush=True)  # fmt: skip
    finally:
        server.stop()
    return rows


#: Both canvases while the overlay shows a redraw: what the user sees with reprojection (the
#: overlay) and without it (the frame canvas under it, the last frame received).
GRAB_JS = """() => {
  const o = document.getElementById('reproject');
  if (!o || o.hidden) return null;
  return { on: o.toDataURL('image/png'), off: document.getElementById('frame').toDataURL('image/png') };
}"""


def _shot(page, box: dict, delay: float, args) -> None:
    """Mid-drag pictures from the default view: the canvas with reprojection and without it (the
    frame canvas under the overlay, as the page with reprojection off shows it at that moment):
    docs/reproject-drag-<delay>ms-on.png / -off.png."""
    from PIL import Image

    if not args.screenshots:
        return
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.down()
    grabbed = None
    for i in range(240):  # keep dragging (4 px a 60 Hz event) until a redraw shows, 20 events in at least
        page.mouse.move(cx + 2 * (i % 120) - (0 if i < 120 else 4 * (i - 120)), cy)
        time.sleep(1 / 60)
        if i >= 20:
            grabbed = page.evaluate(GRAB_JS)
            if grabbed:
                break
    page.mouse.up()
    if not grabbed:
        print("  (no reprojected redraw showed for the picture)")
        return
    tag = f"{delay:g}ms"
    for key in ("on", "off"):
        Image.fromarray(_png(grabbed[key])).save(REPO_ROOT / "docs" / f"reproject-drag-{tag}-{key}.png")


def _pct(values, q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def markdown(report: dict) -> str:
    host = report["machine"]
    lines = [
        "# Reprojection: latency the user feels and the error it costs (`python -m server bench page --reproject`)",
        "",
        f"Machine: {host['cpu']}, {host['cores']} cores, GL {host['gl_renderer']}; Chromium headless (--disable-gpu: "
        f"WebGL on SwiftShader). {common.machine_state(host)} "
        f"Command: `{report['command']}`.",
        "",
        "## Latency (window 1280×720, dpr 1, drag of "
        f"{report['drag_s']:g} s at {report['hz']:g} Hz)",
        "",
        "| link delay (round trip) | reprojection | input→photon p50 / p95 ms | input→frame p50 / p95 ms | fps | KiB/frame "
        "| display interval p50 / p95 ms | load |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in report["latency"]:
        lines.append(f"| {r['link_delay_ms']:g} ms | {'on' if r['reproject'] else 'off'} | {fmt(r['photon_p50_ms'])} / "
                     f"{fmt(r['photon_p95_ms'])} | {fmt(r['frame_p50_ms'])} / {fmt(r['frame_p95_ms'])} | {fmt(r['fps'], '.1f')} | "
                     f"{fmt(r['kib_per_frame'], '.1f')} | {fmt(r.get('display_interval_p50_ms'))} / "
                     f"{fmt(r.get('display_interval_p95_ms'))} | {r['load_average']:.1f} |")  # fmt: skip
    lines += [
        "",
        f"## Error against the true frame (ΔE00 over every pixel; drag {DRAG_DEG_PER_S:g} deg/s, lag in {DISPLAY_HZ:g} Hz "
        "display frames; interactive frames 640×360, JPEG 70 4:2:0)",
        "",
        "| view | depth stride | lag (frames / deg) | reprojected mean / p95 | stale frame mean / p95 | JPEG only mean / p95 |",
        "|---|---|---|---|---|---|",
    ]
    for c in report["error"]:
        lines.append(f"| {c['view']} | {c['stride']} | {c['lag_frames']} / {c['step_deg']:.1f} | {c['reprojected']['mean']:.2f} / "
                     f"{c['reprojected']['p95']:.2f} | {c['stale']['mean']:.2f} / {c['stale']['p95']:.2f} | "
                     f"{c['jpeg_only']['mean']:.2f} / {c['jpeg_only']['p95']:.2f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(args, bench) -> int:
    """``python -m server bench page --reproject``; ``bench`` the page bench module (its drags)."""
    from playwright.sync_api import sync_playwright

    from server.bench.stream import machine

    CHROMIUM, CHROMIUM_ARGS = bench.CHROMIUM, bench.CHROMIUM_ARGS

    host = machine()
    out = args.reproject_out
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            print("error of the reprojected frame (the page's WebGL path) ...", flush=True)
            if args.skip_error:  # the error study of the last full run stays
                error = json.loads(out.read_text()).get("error", []) if out.exists() else []
            else:
                error = error_study(browser)
            print("latency in the page ...", flush=True)
            latency = latency_study(browser, args, bench)
        finally:
            browser.close()
    report = {
        "bench": "page --reproject", "machine": host, "command": "python -m server bench page " + " ".join(sys.argv[3:]),
        "drag_s": args.drag_s, "hz": args.hz, "link_delay_ms": args.link_delay_ms,
        "note": common.machine_state(host).replace("**", "") + " llvmpipe for the server, SwiftShader WebGL in Chromium.",
        "latency": latency, "error": error,
    }  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    out.with_suffix(".md").write_text(markdown(report))
    print(f"\nwrote {out} and {out.with_suffix('.md')}")
    return 0
