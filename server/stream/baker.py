"""Paint bakes off the GL thread and out of the server process: a newly shown paint is baked while frames go on.

A bake of a measured paint takes 2-7.5 s on the 2-core machine (issue 16). Done by the renderer
during a frame, it held the GL thread, and with it every session's frames, for that long. The
:class:`PaintBaker` bakes into the disk cache (``server.paint.bake``), one paint at a time; the
render process then loads the bake from disk in milliseconds. Meanwhile the scheduler renders the
session with the paint it showed before, flagged pending (server/stream/scheduler.py), so the page
keeps drawing and says "loading".

Bakes run in a process of their own (:class:`BakeProcess`, spawned on the first bake, at the lowest
CPU priority, gone after :data:`IDLE_S` without one). On a thread of the server process, at nice 19
too, a bake still held the GIL in its Python steps: the event loop that relays frames and input
waited behind it whenever the scheduler descheduled the niced thread, and the first drags of a
page that had just asked for the catalog's swatches (every paint baked on a machine's first start)
got 11 frames/s against 16-17 once the bakes were done (``python -m server bench page
--cold-caches``, quiet 2-core machine). A process is left alone by the GIL and yields to the
render process by its priority alone.

Bakes a session waits for (a paint switch) go before background ones (the catalog's swatches):
a switch never queues behind a catalog of swatches.

GL-free; the server process never imports the bake (the bake process does).
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor

    from server.paint.schema import PaintFile

log = logging.getLogger(__name__)

#: Seconds without a bake before the bake process exits (its imports, ~100 MiB, are not kept by a
#: server whose paints are all baked).
IDLE_S = 10.0
#: One BLAS thread in the bake process: it is there to use idle CPU, not both cores.
SINGLE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _lowest_priority() -> None:
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass


def _exit_with_parent(parent: int, interval_s: float = 1.0) -> None:
    """Exit this process once ``parent`` is gone (its parent id changes): a server killed without
    its shutdown leaves no bake process behind."""
    import time

    while os.getppid() == parent:
        time.sleep(interval_s)
    os._exit(0)


def _bake_child_init(parent: int) -> None:  # runs in the bake process, before numpy is imported there
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        os.nice(19)
    except OSError:
        pass
    threading.Thread(target=_exit_with_parent, args=(parent,), name="clearcoat-bake-parent", daemon=True).start()


def _is_baked(paint: PaintFile) -> bool:
    from server.paint.bake import is_baked

    return is_baked(paint)


def _bake(paint: PaintFile) -> None:  # runs in the bake process (BakeProcess)
    from server.paint.bake import bake_paint

    bake_paint(paint, remember=False)


class BakeProcess:
    """``PaintFile -> None``: ``target`` (default :func:`_bake`) in a spawned process at nice 19,
    started on the first call and shut down after ``idle_s`` without one."""

    def __init__(self, idle_s: float = IDLE_S, target: Callable[[PaintFile], None] | None = None):
        self.idle_s = idle_s
        self.target = target if target is not None else _bake  # module level: the child imports it
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._timer: threading.Timer | None = None
        self.started = 0  # processes started (tests)

    def __call__(self, paint: PaintFile) -> None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool

        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            if self._pool is None:  # spawn: never fork a process that has threads and an event loop
                self._pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=_bake_child_init,
                                                 initargs=(os.getpid(),))
                self.started += 1
            pool = self._pool
        try:
            pool.submit(self.target, paint).result()
        except BrokenProcessPool:
            with self._lock:
                if self._pool is pool:
                    self._pool = None
            raise
        finally:
            with self._lock:
                if self._pool is pool and self._timer is None:
                    timer = threading.Timer(self.idle_s, self._stop_if_idle)
                    timer.daemon = True
                    self._timer = timer
                    timer.start()

    def _stop_if_idle(self) -> None:
        with self._lock:
            if self._timer is None or self._timer is not threading.current_thread():
                return  # a bake came since: it cancelled this timer
            pool, self._pool, self._timer = self._pool, None, None
        if pool is not None:
            pool.shutdown(wait=False)

    @property
    def running(self) -> bool:
        """Whether the bake process is up."""
        return self._pool is not None

    def close(self) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
            pool, self._pool, self._timer = self._pool, None, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


class PaintBaker:
    """Which paints have a bake on disk, and bakes the others one at a time, those a session
    waits for first.

    Parameters
    ----------
    paints : callable
        id -> PaintFile (the catalog); a KeyError means no such paint (ready: the renderer reports it).
    is_baked, bake : callable, optional
        PaintFile -> bool, PaintFile -> None; default ``server.paint.bake``, the bake in a
        :class:`BakeProcess` (tests pass fakes).
    """

    def __init__(self, paints: Callable[[str], PaintFile], is_baked: Callable[[PaintFile], bool] = _is_baked,
                 bake: Callable[[PaintFile], None] | None = None):  # fmt: skip
        self._paints = paints
        self._is_baked = is_baked
        self._process = BakeProcess() if bake is None else None
        self._bake: Callable[[PaintFile], None] = bake if bake is not None else self._process  # type: ignore[assignment]
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        #: paint id -> the PaintFile whose bake is on disk (or failed here: the renderer's to report)
        self._ready: dict[str, PaintFile] = {}
        #: paint id -> (PaintFile, future, callbacks, background) of the bakes queued or running
        self._running: dict[str, tuple[PaintFile, Future[None], list[Callable[[], None]], bool]] = {}
        self._queue: list[str] = []  # queued (not running) ids, in request order
        self._closed = False
        self._thread: threading.Thread | None = None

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

    def request(self, paint_id: str, on_done: Callable[[], None] | None = None, background: bool = False) -> Future[None]:
        """Bake ``paint_id`` (once, however often asked); ``on_done`` is called when it is on disk
        (or failed: the frame that renders it then meets the fault and reports it).
        ``background``: nobody waits on it (a swatch); bakes a session waits for go first."""
        paint = self._paints(paint_id)
        with self._lock:
            running = self._running.get(paint_id)
            if running is not None and running[0] == paint:
                if on_done is not None:
                    running[2].append(on_done)
                if running[3] and not background and paint_id in self._queue:
                    # a session waits for it now: ahead of the background bakes, behind those waited for before
                    self._running[paint_id] = (*running[:3], False)
                    self._queue.remove(paint_id)
                    self._queue.append(paint_id)
                return running[1]
            if running is not None and paint_id in self._queue:  # queued with old content: bake the new one
                if on_done is not None:
                    running[2].append(on_done)
                self._running[paint_id] = (paint, running[1], running[2], running[3] and background)
                return running[1]
            future: Future[None] = Future()
            self._running[paint_id] = (paint, future, [on_done] if on_done is not None else [], background)
            self._queue.append(paint_id)
            if self._thread is None and not self._closed:
                self._thread = threading.Thread(target=self._work, name="clearcoat-bake", daemon=True)
                self._thread.start()
            self._wake.notify()
            return future

    def _next(self) -> tuple[str, PaintFile, Future[None]] | None:
        """The next queued bake, a session's before a background one (called with the lock held)."""
        while not self._queue and not self._closed:
            self._wake.wait()
        if self._closed:
            return None
        waited = [pid for pid in self._queue if not self._running[pid][3]]
        paint_id = waited[0] if waited else self._queue[0]
        self._queue.remove(paint_id)
        paint, future = self._running[paint_id][:2]
        return paint_id, paint, future

    def _work(self) -> None:
        _lowest_priority()  # the thread only waits on the bake process; a fake bake runs here
        while True:
            with self._lock:
                job = self._next()
            if job is None:
                return
            paint_id, paint, future = job
            if not future.set_running_or_notify_cancel():
                continue
            self._run(paint_id, paint, future)

    def _run(self, paint_id: str, paint: PaintFile, future: Future[None]) -> None:
        try:
            self._bake(paint)
        except Exception:  # counted as settled: the frame that renders it meets the fault and reports it
            log.exception("bake of paint %s failed", paint_id)
        finally:
            with self._lock:
                self._ready[paint_id] = paint
                running = self._running.get(paint_id)
                done: list[Callable[[], None]] = []
                if running is not None and running[0] is paint:
                    self._running.pop(paint_id)
                    done = list(running[2])
            future.set_result(None)
            for callback in done:
                try:
                    callback()
                except Exception:
                    log.exception("after the bake of %s", paint_id)

    def close(self) -> None:
        with self._lock:
            self._closed = True
            for pid in self._queue:
                self._running[pid][1].cancel()
            self._queue.clear()
            self._wake.notify_all()
        if self._process is not None:
            self._process.close()
