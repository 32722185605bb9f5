"""The display pass: scene-linear RGBA16F -> display sRGB 8 bits, one full-screen triangle
(display.glsl, mirroring colorimetry.display_encode)."""

from __future__ import annotations

import moderngl

from server.paint import colorimetry

from .shader import ProgramCache

SHADER = "display.glsl"


class DisplayPass:
    def __init__(self, programs: ProgramCache):
        self.ctx = programs.ctx
        self.program = programs.get(SHADER, {})
        self.program["u_luminance_weights"].value = tuple(float(x) for x in colorimetry.LUMINANCE_WEIGHTS)
        self.program["u_tone_knee"].value = float(colorimetry.TONE_KNEE)
        self.vao = self.ctx.vertex_array(self.program, [])

    def render(self, linear: moderngl.Texture, exposure_ev: float) -> None:
        """Encode ``linear`` into the bound framebuffer (same size, pixel for pixel)."""
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        linear.use(location=0)
        self.program["u_linear"].value = 0
        self.program["u_exposure_ev"].value = float(exposure_ev)
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self.vao.release()
