"""Rendered paint swatches (a sphere under the showroom lights), cached by paint content."""

from __future__ import annotations

import asyncio
import hashlib
import io
import secrets
import threading
from collections import OrderedDict

import numpy as np
from PIL import Image

from server.stream.scheduler import GLThread
from server.paint.schema import PaintFile, dump_paint
from server.scene import Camera, SceneState, Viewport

#: Swatches kept in memory; a 128 px PNG is ~20 kB, so 512 of them stay near 10 MB.
CACHE_ENTRIES = 512
#: Part of every ETag: a swatch depends on the renderer's code (shaders, environment presets,
#: bake) as well as on the paint, and code changes only across a restart, so a browser's cached
#: swatch is revalidated once per server process and never outlives the code that drew it.
RENDER_EPOCH = secrets.token_hex(4)
#: The built-in sphere has radius 0.5 m centred at (0, 0.5, 0); at 35 deg fov it fills the
#: frame at 0.5 / sin(17.5 deg) = 1.66 m, so 1.9 m leaves a margin of background round it.
SWATCH_CAMERA = Camera(azimuth_deg=20.0, elevation_deg=20.0, distance_m=1.9, target_m=(0.0, 0.5, 0.0), fov_deg=35.0)


def encode_png(rgb: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb[..., :3])).save(buffer, format="PNG", compress_level=3)
    return buffer.getvalue()


def swatch_state(paint_id: str, size_px: int) -> SceneState:
    return SceneState(
        paints=[paint_id], mesh="sphere", camera=SWATCH_CAMERA,
        viewport=Viewport(width_px=size_px, height_px=size_px), quality="still",
    )  # fmt: skip


class SwatchCache:
    """PNG swatches keyed by (paint content hash, size); a changed paint gets a new swatch.

    Rendered on the interactive lane as background calls (never while a session has a frame to
    render or had input within a second), each paint released afterwards unless a session shows
    it, the render process trimming its heap then (15 swatches had left it 106 MiB larger; 19 MiB
    after the trim). The stills lane would keep a second render process alive (~300 MiB PSS)."""

    def __init__(self, gl: GLThread, size_px: int, baker=None):
        self.gl = gl
        self.baker = baker
        self.size_px = size_px
        self._cache: OrderedDict[tuple[str, int], bytes] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def key(paint: PaintFile, size_px: int) -> tuple[str, int]:
        return hashlib.sha256(dump_paint(paint).encode()).hexdigest(), size_px

    async def get(self, paint: PaintFile) -> tuple[bytes, str]:
        """(PNG bytes, ETag) of the swatch of ``paint``."""
        key = self.key(paint, self.size_px)
        etag = f'"{key[0][:32]}-{key[1]}-{RENDER_EPOCH}"'
        with self._lock:
            if key in self._cache:
                self._cache.move_to_end(key)
                return self._cache[key], etag
        # baked off the GL thread first, then rendered only when no session has a frame to draw:
        # a catalog of swatches never takes frames from a reviewer who drags (issue 16)
        if self.baker is not None and not self.baker.ready(paint.id):
            await asyncio.wrap_future(self.baker.request(paint.id, background=True))
        rgb = await asyncio.wrap_future(self.gl.render_image(swatch_state(paint.id, self.size_px), "still", background=True))
        self.gl.forget_unused_paints([paint.id])
        png = await asyncio.wrap_future(self.gl.encode(lambda: encode_png(rgb)))
        with self._lock:
            self._cache[key] = png
            while len(self._cache) > CACHE_ENTRIES:
                self._cache.popitem(last=False)
        return png, etag
