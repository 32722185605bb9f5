"""Swatches on disk: a restarted server (a new SwatchCache on the same folder) renders none again."""

from __future__ import annotations

import asyncio
from concurrent.futures import Future

import numpy as np

from server.api import swatches
from server.api.swatches import SwatchCache
from server.paint.catalog import load_builtin_paints


class _GL:
    """The GL thread's calls a SwatchCache makes; counts renders."""

    def __init__(self, value: int):
        self.renders = 0
        self.value = value

    def render_image(self, state, quality="still", background=False):
        self.renders += 1
        future: Future = Future()
        future.set_result(np.full((8, 8, 3), self.value, np.uint8))
        return future

    def forget_unused_paints(self, ids):
        pass

    def encode(self, fn):
        future: Future = Future()
        future.set_result(fn())
        return future


def test_swatches_are_read_back_from_disk_after_a_restart(tmp_path):
    paint = next(iter(load_builtin_paints().values()))
    first_gl = _GL(200)
    png, etag = asyncio.run(SwatchCache(first_gl, 8, disk_dir=tmp_path).get(paint))
    assert first_gl.renders == 1 and png.startswith(b"\x89PNG")
    assert len(list(tmp_path.glob("*.png"))) == 1
    restarted = _GL(10)  # would draw another picture: the file must be what comes back
    again, _ = asyncio.run(SwatchCache(restarted, 8, disk_dir=tmp_path).get(paint))
    assert restarted.renders == 0 and again == png
    other_size, _ = asyncio.run(SwatchCache(restarted, 16, disk_dir=tmp_path).get(paint))
    assert restarted.renders == 1 and other_size != png  # another size, another file


def test_a_code_change_renders_the_swatch_again(tmp_path, monkeypatch):
    paint = next(iter(load_builtin_paints().values()))
    asyncio.run(SwatchCache(_GL(200), 8, disk_dir=tmp_path).get(paint))
    monkeypatch.setattr(swatches, "render_version", lambda: "another-renderer")
    gl = _GL(200)
    asyncio.run(SwatchCache(gl, 8, disk_dir=tmp_path).get(paint))
    assert gl.renders == 1
