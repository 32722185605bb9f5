"""The default view as a photograph: the ambient term lights the basecoat, nothing clips flat.

Default camera, lights and environment (SceneState defaults, the showroom), 480 x 270, one
sample. Measured (2-core CPU, llvmpipe): midnight-blue 0.83 % of painted pixels at 255 in all
channels (the fill light's mirror lobe in the colour table, on the front fascia; the same with
ambient off: it is not the environment), silver-metallic painted mean L* 41.4 (31.8 with ambient
off; the MERL silver's own L* at 45as45 is 41). The bounds: at most 2 % of painted pixels clip,
and a silver's mean L* sits in 35..65, where a mid-grey object exposed for the midtones lands in a
studio photograph (a grey card is L* 50).
"""

from __future__ import annotations

import colour
import numpy as np

from server.render.gbuffer import render_gbuffer
from server.scene import SceneState, Viewport

SIZE = (480, 270)


def _painted(renderer, paint_id: str, ambient: bool = True) -> np.ndarray:
    state = SceneState(paints=[paint_id], viewport=Viewport(width_px=SIZE[0], height_px=SIZE[1]), ambient=ambient)
    frame = renderer.render_at(state, SIZE, 1, labels=False)
    return frame[render_gbuffer(renderer, state, SIZE).mask]


def _lightness(display_srgb_8bit: np.ndarray) -> np.ndarray:
    rgb = colour.cctf_decoding(display_srgb_8bit / 255.0, function="sRGB")
    return colour.XYZ_to_Lab(colour.RGB_to_XYZ(rgb, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_decoding=False))[:, 0]


def test_dark_paint_does_not_clip(renderer):
    pixels = _painted(renderer, "midnight-blue")
    clipped = np.all(pixels == 255, axis=-1).mean()
    assert clipped <= 0.02, f"{clipped:.2%} of midnight-blue's painted pixels clip to white"


def test_silver_reads_as_a_photograph(renderer):
    on = _lightness(_painted(renderer, "silver-metallic"))
    off = _lightness(_painted(renderer, "silver-metallic", ambient=False))
    assert 35.0 <= on.mean() <= 65.0, f"silver painted mean L* {on.mean():.1f}"
    # the ambient term is what lifts it: the sides facing away from the lights are no longer black
    assert np.percentile(on, 5) > np.percentile(off, 5) + 5.0
