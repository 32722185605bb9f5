"""The dpr 2 still frame with 4x MSAA against 2x and 1 sample: time and ΔE00 over the frame, at
device pixels and 2 x 2-averaged to CSS pixels (issue 16: what dropping the still's MSAA at
devicePixelRatio 2 would cost in the picture).

    PYTHONPATH=$PWD python tools/still_msaa_dpr2.py
"""
import json
import os
import statistics
import time

import numpy as np

from server.render.context import create_context
from server.render.renderer import Renderer
from server.scene import SceneState
from server.paint.colorimetry import image_delta_E
ctx = create_context()
r = Renderer(ctx)
W, H = 656, 679
state = SceneState(viewport={"width_px": W, "height_px": H, "device_pixel_ratio": 2.0})
size = (2 * W, 2 * H)
imgs = {}
t = {4: [], 2: [], 1: []}
for s in t:
    imgs[s] = r.render_at(state, size, s)
for _ in range(3):
    for s in t:
        t0 = time.perf_counter()
        imgs[s] = r.render_at(state, size, s)
        t[s].append((time.perf_counter() - t0) * 1e3)


def css(a):  # 2x2 box to CSS pixels, in linear light
    import colour

    from server.paint.colorimetry import display_to_linear

    lin = display_to_linear(a).reshape(H, 2, W, 2, 3).mean(axis=(1, 3))
    return np.round(colour.cctf_encoding(lin, function="sRGB") * 255).astype(np.uint8)


out = {"load": os.getloadavg()[0], "ms": {s: round(statistics.median(v), 1) for s, v in t.items()}}
for s in (2, 1):
    out[f"dE00 {s} vs 4, device px"] = image_delta_E(imgs[4], imgs[s])._asdict()
    out[f"dE00 {s} vs 4, css px"] = image_delta_E(css(imgs[4]), css(imgs[s]))._asdict()
print(json.dumps(out, indent=1))
