"""A stand-in renderer for the GL thread's tests: a fixed time a frame, and a record of each."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


class TimedRenderer:
    """``frame_s`` a frame whatever its size; ``frames`` holds (tier, ``key(state)``) of each."""

    def __init__(self, frame_s: float, key: Callable):
        self.frame_s = frame_s
        self.key = key
        self.frames: list[tuple[str | None, object]] = []

    def render(self, state, quality=None):
        time.sleep(self.frame_s)
        self.frames.append((quality, self.key(state)))
        return np.zeros((4, 4, 3), np.uint8)

    def prepare(self, state):
        pass

    def release_paints(self, paint_ids=None):
        pass

    def release(self):
        pass
