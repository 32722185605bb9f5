"""Paint bakes off the GL thread: a newly shown paint is baked here while frames go on.

A bake of a measured paint takes 2-7.5 s on the 2-core machine (issue 16). Done by the renderer
during a frame, it held the GL thread, and with it every session's frames, for that long. The
:class:`PaintBaker` bakes into the disk cache (``server.paint.bake``) on one worker thread at the
lowest CPU priority; the render process then loads the bake from disk in milliseconds. Meanwhile
the scheduler renders the session with the paint it showed before, flagged pending
(server/stream/scheduler.py), so the page keeps drawing and says "loading".

GL-free; imports the bake lazily (the first bake), so a server whose paints are all baked never
loads the colour-table builders.
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from server.paint.schema import PaintFile

log = logging.getLogger(__name__)


def _lowest_priority() -> None:
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass


def _is_baked(paint: PaintFile) -> bool:
    from server.paint.bake import is_baked

    return is_baked(paint)


#: The bake runs in a child interpreter: the colour-table builders import colour-science and
#: scipy (~60 MiB a process, issue 16, memory), which the server process otherwise never needs;
#: done here, the first bake (the catalog's swatches, an uploaded paint) left them in the server
#: for its life (measured: server process 58 -> 117 MiB PSS over a bench run). The child costs an
#: interpreter start with those imports (~1-2 s on the loaded 2-core machine) on top of the bake's
#: 2-7.5 s; the disk cache carries the result to the render process as before.
BAKE_IN_CHILD = True
_CHILD = ("import pickle, sys\nfrom server.paint.bake import bake_paint\n"
          "bake_paint(pickle.load(sys.stdin.buffer), remember=False)")


def _bake(paint: PaintFile) -> None:
    if not BAKE_IN_CHILD:
        from server.paint.bake import bake_paint

        bake_paint(paint, remember=False)
        return
    import pickle
    import subprocess
    import sys
    from pathlib import Path

    repo = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([repo, *filter(None, [os.environ.get("PYTHONPATH")])])}
    out = subprocess.run([sys.executable, "-c", _CHILD], input=pickle.dumps(paint), capture_output=True, env=env,
                         timeout=600)  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"bake of {paint.id!r} failed: {out.stderr.decode(errors='replace')[-2000:]}")


class PaintBaker:
    """Which paints have a bake on disk, and bakes the others one at a time.

    Parameters
    ----------
    paints : callable
        id -> PaintFile (the catalog); a KeyError means no such paint (ready: the renderer reports it).
    is_baked, bake : callable, optional
        PaintFile -> bool, PaintFile -> None; default ``server.paint.bake`` (tests pass fakes).
    """

    def __init__(self, paints: Callable[[str], PaintFile], is_baked: Callable[[PaintFile], bool] = _is_baked,
                 bake: Callable[[PaintFile], None] = _bake):  # fmt: skip
        self._paints = paints
        self._is_baked = is_baked
        self._bake = bake
        self._lock = threading.Lock()
        #: paint id -> the PaintFile whose bake is on disk (or failed here: the renderer's to report)
        self._ready: dict[str, PaintFile] = {}
        self._running: dict[str, tuple[PaintFile, Future[None], list[Callable[[], None]]]] = {}
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="clearcoat-bake", initializer=_lowest_priority)

    def ready(self, paint_id: str) -> bool:
        """Whether ``paint_id``'s bake (of its present content) is on disk."""
        try:
            paint = self._paints(paint_id)
        except KeyError:
            return True  # not for the baker to refuse: the render reports the unknown paint
        with self._lock:
            if self._ready.get(paint_id) == paint:
                return True
        if self._is_baked(paint):
            with self._lock:
                self._ready[paint_id] = paint
            return True
        return False

    def baking(self) -> list[str]:
        """Ids of the paints baking now or queued."""
        with self._lock:
            return list(self._running)

    def request(self, paint_id: str, on_done: Callable[[], None] | None = None) -> Future[None]:
        """Bake ``paint_id`` (once, however often asked); ``on_done`` is called when it is on disk
        (or failed: the frame that renders it then meets the fault and reports it)."""
        paint = self._paints(paint_id)
        with self._lock:
            running = self._running.get(paint_id)
            if running is not None and running[0] == paint:
                if on_done is not None:
                    running[2].append(on_done)
                return running[1]
            callbacks = [on_done] if on_done is not None else []
            future = self._pool.submit(self._run, paint_id, paint, callbacks)
            self._running[paint_id] = (paint, future, callbacks)
            return future

    def _run(self, paint_id: str, paint: PaintFile, callbacks: list[Callable[[], None]]) -> None:
        try:
            self._bake(paint)
        except Exception:  # counted as settled: the frame that renders it meets the fault and reports it
            log.exception("bake of paint %s failed", paint_id)
        finally:
            with self._lock:
                self._ready[paint_id] = paint
            with self._lock:
                if self._running.get(paint_id, (None,))[0] is paint:
                    self._running.pop(paint_id)
                done = list(callbacks)
            for callback in done:
                try:
                    callback()
                except Exception:
                    log.exception("after the bake of %s", paint_id)

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
