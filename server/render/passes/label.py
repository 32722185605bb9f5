"""Viewport labels: the paint name rasterised with Pillow into a small texture (label.glsl)."""

from __future__ import annotations

from collections import OrderedDict

import moderngl
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .shader import ProgramCache

SHADER = "label.glsl"
#: Text height in pixels at devicePixelRatio 1: legible at 1280 x 720 without covering the car.
FONT_PX = 14
PADDING_PX = 4
#: Smallest type a label shrinks to before it is shortened instead (still legible on screen).
MIN_FONT_PX = 9
#: Label textures kept; a session rarely shows more than a few paint names.
CACHE_ENTRIES = 32


def rasterise(text: str, font_px: int = FONT_PX) -> np.ndarray:
    """(H, W, 4) uint8 RGBA: white text on a translucent dark box (premultiplied-free alpha)."""
    try:
        font = ImageFont.load_default(size=font_px)
    except TypeError:  # Pillow < 10.1 has no sized default font
        font = ImageFont.load_default()
    left, top, right, bottom = font.getbbox(text or " ")
    width, height = right - left + 2 * PADDING_PX, bottom - top + 2 * PADDING_PX
    image = Image.new("RGBA", (max(width, 1), max(height, 1)), (0, 0, 0, 150))
    ImageDraw.Draw(image).text((PADDING_PX - left, PADDING_PX - top), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(image)


class LabelPass:
    def __init__(self, programs: ProgramCache):
        self.ctx = programs.ctx
        self.program = programs.get(SHADER, {})
        self.vao = self.ctx.vertex_array(self.program, [])
        self._textures: OrderedDict[tuple, tuple[moderngl.Texture, tuple[int, int]]] = OrderedDict()

    def _texture(self, text: str, font_px: int):
        key = (text, font_px)
        hit = self._textures.get(key)
        if hit is None:
            rgba = rasterise(text, font_px)
            texture = self.ctx.texture((rgba.shape[1], rgba.shape[0]), 4, np.ascontiguousarray(rgba).tobytes())
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            hit = self._textures[key] = (texture, (rgba.shape[1], rgba.shape[0]))
            while len(self._textures) > CACHE_ENTRIES:
                self._textures.popitem(last=False)[1][0].release()
        else:
            self._textures.move_to_end(key)
        return hit

    def render(self, text: str, viewport: tuple[int, int, int, int], frame_size: tuple[int, int], scale: float = 1.0) -> None:
        """Draw ``text`` at the top-left corner of ``viewport`` (x, y, w, h; GL origin bottom-left)."""
        x, y, vw, vh = viewport
        font_px = max(MIN_FONT_PX, int(round(FONT_PX * scale)))
        texture, (w, h) = self._texture(text, font_px)
        # a long name in a small cell: smaller type first, then fewer characters
        while (w + 2 * PADDING_PX > vw) and font_px > MIN_FONT_PX:
            font_px -= 1
            texture, (w, h) = self._texture(text, font_px)
        while (w + 2 * PADDING_PX > vw) and len(text) > 2:
            text = text[:-2] + "…"
            texture, (w, h) = self._texture(text, font_px)
        if w + 2 * PADDING_PX > vw or h + 2 * PADDING_PX > vh:
            return  # a cell this small shows the car, not a label
        W, H = frame_size
        x0, y1 = x + PADDING_PX, y + vh - PADDING_PX
        x1, y0 = x0 + w, y1 - h
        self.program["u_rect"].value = (2 * x0 / W - 1, 2 * y0 / H - 1, 2 * x1 / W - 1, 2 * y1 / H - 1)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        texture.use(location=0)
        self.program["u_text"].value = 0
        self.vao.render(moderngl.TRIANGLE_STRIP, vertices=4)
        self.ctx.disable(moderngl.BLEND)

    def release(self) -> None:
        for texture, _ in self._textures.values():
            texture.release()
        self._textures.clear()
        self.vao.release()
