"""Rendered paint swatches (a sphere under the showroom lights), cached by paint content."""

from __future__ import annotations

import asyncio
import hashlib
import io
import logging
import secrets
import threading
from collections import OrderedDict
from functools import lru_cache
from pathlib import Path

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


log = logging.getLogger(__name__)

#: PNGs kept on disk (``<cache_dir>/swatches``): a 128 px swatch is ~20 kB.
DISK_CACHE_MAX_BYTES = 32 * 1024**2


@lru_cache(maxsize=1)
def render_version() -> str:
    """A key of the code that draws a swatch: the renderer's Python modules (``code_version``,
    every ``server`` module they import) and every shader beside them (the .glsl files are no
    Python modules). The Mesa build is not in it: a swatch drawn by another llvmpipe differs by
    rounding at most."""
    from server.codehash import code_version

    h = hashlib.sha256(code_version("server.render.renderer", __name__).encode())
    shaders = Path(__file__).resolve().parents[1] / "render"
    for path in sorted(shaders.rglob("*.glsl")):
        h.update(path.relative_to(shaders).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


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
    after the trim). The stills lane would keep a second render process alive (~300 MiB PSS).

    With ``disk_dir`` the PNGs are kept there too, keyed by paint content, size and
    :func:`render_version`, so a restarted server renders none of the catalog again: each swatch
    took the GL thread for 0.2-0.8 s (loaded 2-core machine), and one that had started just before
    a reviewer's click held that click's frame as long (``bench page``: a paint switch 1.50 s, of
    which 0.82 s waiting for a swatch; issue 16).
    """

    def __init__(self, gl: GLThread, size_px: int, baker=None, disk_dir: Path | None = None):
        self.gl = gl
        self.baker = baker
        self.size_px = size_px
        self.disk_dir = disk_dir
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
        path = await asyncio.to_thread(self._disk_path, key) if self.disk_dir is not None else None
        if path is not None and path.is_file():
            try:
                png = path.read_bytes()
            except OSError:
                png = b""
            if png.startswith(b"\x89PNG"):
                from server import paths

                paths.touch(path)
                self._remember(key, png)
                return png, etag
        # baked off the GL thread first, then rendered only when no session has a frame to draw:
        # a catalog of swatches never takes frames from a reviewer who drags (issue 16)
        if self.baker is not None and not self.baker.ready(paint.id):
            await asyncio.wrap_future(self.baker.request(paint.id, background=True))
        rgb = await asyncio.wrap_future(self.gl.render_image(swatch_state(paint.id, self.size_px), "still", background=True))
        self.gl.forget_unused_paints([paint.id])
        png = await asyncio.wrap_future(self.gl.encode(lambda: encode_png(rgb)))
        self._remember(key, png)
        if path is not None:
            from server import paths

            if not paths.store_cached(path, lambda f: f.write(png), DISK_CACHE_MAX_BYTES, "*.png"):
                log.warning("swatch not written to %s", path)
        return png, etag

    def _disk_path(self, key: tuple[str, int]) -> Path:
        assert self.disk_dir is not None
        return self.disk_dir / f"{key[0][:32]}-{key[1]}-{render_version()}.png"

    def _remember(self, key: tuple[str, int], png: bytes) -> None:
        with self._lock:
            self._cache[key] = png
            while len(self._cache) > CACHE_ENTRIES:
                self._cache.popitem(last=False)
