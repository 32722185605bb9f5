"""Where a still frame's render time goes, pass by pass (issue 16, "up->still").

Renders the page's still frame (the default state, the page's canvas size) in this process and
times each part with ``ctx.finish()`` around it (llvmpipe runs a draw when it is flushed, so the
wall time of a part is only its own after a finish): lightmap bakes, the car in the floor, the
stage pass, the car's surfaces, the MSAA resolve, the display pass, the read-back. Then the
frame's JPEG at the still's settings and at the alternatives, with size and ΔE00 to the frame.

    PYTHONPATH=$PWD python tools/still_passes.py [--size 656x679] [--repeats 5] [--out FILE.json]

The total with the finishes is a little above the product's (it serialises the parts); the
uninstrumented frame is timed beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="656x679", help="frame WxH (the page's canvas at 1280x720, dpr 1)")
    ap.add_argument("--dpr", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    import numpy as np
    import simplejpeg

    from server.paint.colorimetry import image_delta_E
    from server.render.context import create_context
    from server.render.renderer import Renderer
    from server.scene import SceneState

    width, height = (int(v) for v in args.size.lower().split("x"))
    state = SceneState(viewport={"width_px": width, "height_px": height, "device_pixel_ratio": args.dpr})
    ctx = create_context()
    renderer = Renderer(ctx)
    times: dict[str, list[float]] = defaultdict(list)
    frame_parts: dict[str, float] = defaultdict(float)
    depth = {"n": 0}

    def timed(name, fn):
        def wrapper(*a, **k):
            if depth["n"]:
                return fn(*a, **k)
            ctx.finish()
            depth["n"] += 1
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                ctx.finish()
                frame_parts[name] += (time.perf_counter() - t0) * 1e3
                depth["n"] -= 1
        return wrapper

    def instrument():
        saved = []
        for owner, attr, name in ((renderer.lightmaps, "get", "lightmap bakes"),
                                  (renderer.stage, "reflect", "car in the floor"),
                                  (renderer.stage.pass_, "render", "stage pass"),
                                  (renderer, "draw", "car surfaces"),
                                  (ctx, "copy_framebuffer", "MSAA resolve"),
                                  (renderer.compositor.display_pass, "render", "display pass"),
                                  (renderer.compositor, "read", "read-back"),
                                  (renderer.stage, "bake", "floor bake (cache)"),
                                  (renderer.stage, "terms", "stage terms (cache)")):
            original = getattr(owner, attr)
            saved.append((owner, attr, original))
            setattr(owner, attr, timed(name, original))
        return saved

    def restore(saved):
        for owner, attr, original in saved:
            setattr(owner, attr, original)

    renderer.render(state, "still")  # compile, bake, upload
    plain = []
    for _ in range(args.repeats):
        ctx.finish()
        t0 = time.perf_counter()
        frame = renderer.render(state, "still")
        plain.append((time.perf_counter() - t0) * 1e3)
        saved = instrument()
        frame_parts.clear()
        t0 = time.perf_counter()
        renderer.render(state, "still")
        total = (time.perf_counter() - t0) * 1e3
        restore(saved)
        for name, ms in frame_parts.items():
            times[name].append(ms)
        times["(rest: plan, uniforms, binding)"].append(total - sum(frame_parts.values()))
        times["total, instrumented"].append(total)
    plan = renderer.last_plan
    rows = {name: round(statistics.median(v), 1) for name, v in times.items()}
    rows["total, as the product renders it"] = round(statistics.median(plain), 1)
    print(f"still frame {frame.shape[1]}x{frame.shape[0]}, {plan.samples} samples, load {os.getloadavg()[0]:.1f}")
    for name, ms in rows.items():
        print(f"  {name:<36} {ms:8.1f} ms")

    jpeg_rows = []
    for quality, sub in ((95, "444"), (90, "444"), (95, "420"), (90, "420"), (85, "444")):
        t = []
        for _ in range(max(3, args.repeats)):
            t0 = time.perf_counter()
            data = simplejpeg.encode_jpeg(np.ascontiguousarray(frame), quality=quality, colorspace="RGB",
                                          colorsubsampling=sub)
            t.append((time.perf_counter() - t0) * 1e3)
        back = simplejpeg.decode_jpeg(data, colorspace="RGB")
        d = image_delta_E(frame, back)._asdict()  # the whole frame, display-referred
        jpeg_rows.append({"quality": quality, "subsampling": sub, "kib": round(len(data) / 1024, 1),
                          "encode_ms": round(statistics.median(t), 2), "dE00_mean": round(d["mean"], 3),
                          "dE00_p95": round(d["p95"], 3), "dE00_max": round(d["max"], 2)})
        r = jpeg_rows[-1]
        print(f"  JPEG q{quality} {sub}: {r['kib']:7.1f} KiB  {r['encode_ms']:6.2f} ms  "
              f"ΔE00 mean {r['dE00_mean']:.3f} p95 {r['dE00_p95']:.3f} max {r['dE00_max']:.2f}")
    if args.out:
        args.out.write_text(json.dumps({"size": [frame.shape[1], frame.shape[0]], "samples": plan.samples,
                                        "load_average": os.getloadavg()[0], "parts_ms": rows, "jpeg": jpeg_rows},
                                       indent=1) + "\n")
    renderer.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
