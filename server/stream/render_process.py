"""The renderer in its own process, behind a proxy that satisfies the renderer contract.

Why a process: moderngl holds the GIL through a draw and its read-back (measured: while a still
1280x720 frame renders on llvmpipe, a 5 ms ``sleep`` in another thread of the same process takes
up to 770 ms). In-process, the event loop would freeze for every frame: websocket input,
acknowledgements and sends of other sessions would all wait. In a child process the GL work
costs the server's event loop nothing, and a crash in the driver ends the child, not the server
(the next frame starts a new one).

The scheduler thread (``server/stream/scheduler.py``) still serialises everything: it calls
:meth:`RendererProxy.render` and blocks on the pipe (no GIL held) until the frame is back.

What crosses the pipe is already valid: the :class:`~server.scene.SceneState` was validated once,
when its message was merged into the session, and travels pickled (unpickling a pydantic model
does not validate it again); paints travel as their :class:`~server.paint.schema.PaintFile`
objects with the first job that needs them (and again after :meth:`RendererProxy.release_paints`,
as when a paint was edited), so the child never reads the catalog.
"""

from __future__ import annotations

import importlib
import logging
import multiprocessing as mp
import os
import threading
import traceback
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from server.paint.schema import PaintFile
from server.plan.config import RenderConfig
from server.plan.contract import Frame, Renderer, RendererFactory
from server.scene import SceneState
from server.stream.frames import DepthBlock

log = logging.getLogger(__name__)

#: Seconds the proxy waits for the child to build its renderer (imports, EGL context,
#: shader compiles: a few seconds on llvmpipe) or to render one frame.
START_TIMEOUT_S = 120.0
FRAME_TIMEOUT_S = 120.0


class WorkerDied(RuntimeError):
    """The render process ended or stopped answering; the proxy cannot be used again."""


def load_renderer_class(spec: str) -> RendererFactory:
    """The renderer class named by ``'module:Class'`` (``Settings.renderer``). Imported by name so
    that the streaming core never imports the GL renderer itself (tests/test_import_graph.py)."""
    module, _, name = spec.partition(":")
    return cast(RendererFactory, getattr(importlib.import_module(module), name or "Renderer"))


def build_renderer(spec: str, config: RenderConfig, paints: Callable[[str], PaintFile]) -> Renderer:
    """The renderer ``spec`` names, with ``config``, ``paints`` and the environments of
    :func:`server.paint.environment.load_environment` (presets or .hdr paths)."""
    from server.paint.environment import load_environment

    return load_renderer_class(spec)(config=config, paints=paints, environments=load_environment)


#: Niceness of the background render process: at 10 the kernel gives a busy nice-0 process about
#: nine tenths of a contended core (CFS weights 1024 against 110), and the background one all of an
#: idle machine. (SCHED_IDLE or nice 19 starve it outright on a machine that is busy anyway.)
BACKGROUND_NICE = 10


def _lower_priority() -> None:
    """Give this process the CPU after every normal-priority one (nice :data:`BACKGROUND_NICE`)."""
    try:
        os.nice(BACKGROUND_NICE)
    except OSError:
        pass


def _trim_heap() -> None:
    """Give freed heap back to the system (glibc ``malloc_trim``): after a warm-up step or a
    release, the freed arenas would otherwise stay resident (measured: 87 of 106 MiB came back
    after 15 paints were baked, drawn and released)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


#: Seconds without a job after frames before the render process frees its render targets and
#: trims its heap (issue 16, memory: after an N = 8 orbit the main heap held ~520 MiB; a 1280 x
#: 720 still frame's MSAA targets are ~60 MiB of it; it waits for a pause, never between frames).
IDLE_TRIM_S = 1.0


#: Bakes the render process keeps in memory besides their GPU copies (server/paint/bake.py LRU_SIZE).
RENDER_PROCESS_BAKES_IN_MEMORY = 2


def _worker_main(
    conn: Connection, renderer_spec: str, config: RenderConfig, environment: dict[str, str] | None = None, background: bool = False
) -> None:  # runs in the child process
    os.environ.update(environment or {})  # the data folder's caches, as the server's settings place them
    from server import malloc

    malloc.tune()  # before llvmpipe's threads (server/malloc.py)
    import server.paint.bake

    # this process keeps its paints on the GPU (the renderer's paint cache); a CPU copy of a bake
    # serves only a re-upload, which the disk cache serves as well (issue 16, memory: the 15
    # catalog swatches left 46 MiB of bakes in the default 32-entry memory cache)
    server.paint.bake.LRU_SIZE = RENDER_PROCESS_BAKES_IN_MEMORY
    if background:
        _lower_priority()
    paints: dict[str, PaintFile] = {}

    def lookup(paint_id: str) -> PaintFile:
        try:
            return paints[paint_id]
        except KeyError:
            raise KeyError(f"paint {paint_id!r} was not sent to the render process") from None

    try:
        renderer = build_renderer(renderer_spec, config, lookup)
        conn.send(("ready", None))
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    frames_since_trim = 0
    while True:
        try:
            if frames_since_trim and not conn.poll(IDLE_TRIM_S):
                # the sessions paused: free the render targets, give back what the frames freed
                release_idle = getattr(renderer, "release_idle", None)
                if release_idle is not None:
                    release_idle()
                _trim_heap()
                frames_since_trim = 0
            op, payload = conn.recv()
        except EOFError:
            break
        try:
            if op == "render":
                frames_since_trim += 1
                state, quality, new_paints = payload
                if new_paints:
                    renderer.release_paints(list(new_paints))
                    paints.update(new_paints)
                rgb = np.ascontiguousarray(renderer.render(state, quality=quality))
                conn.send(("frame", (rgb.shape, str(rgb.dtype))))
                conn.send_bytes(rgb.data.cast("B"))
            elif op == "render_depth":
                state, quality, new_paints = payload
                if new_paints:
                    renderer.release_paints(list(new_paints))
                    paints.update(new_paints)
                with_depth = getattr(renderer, "render_with_depth", None)
                if with_depth is not None:
                    frame, depth = with_depth(state, quality=quality)
                else:
                    frame, depth = renderer.render(state, quality=quality), None
                rgb = np.ascontiguousarray(frame)
                conn.send(("frame", (rgb.shape, str(rgb.dtype), depth)))  # the depth block is small (pickled)
                conn.send_bytes(rgb.data.cast("B"))
            elif op == "prepare":
                renderer.prepare(payload)
                conn.send(("ok", None))
            elif op == "warm_up_steps":
                steps = getattr(renderer, "warm_up_steps", None)
                conn.send(("ok", list(steps(payload)) if steps is not None else []))
            elif op == "warm_up":
                state, step = payload
                renderer.warm_up(state, step)  # type: ignore[attr-defined]  # asked only after warm_up_steps
                _trim_heap()
                conn.send(("ok", None))
            elif op == "paints":
                renderer.release_paints(list(payload))
                paints.update(payload)
                conn.send(("ok", None))
            elif op == "release_paints":
                renderer.release_paints(payload)
                for pid in payload or list(paints):
                    paints.pop(pid, None)
                _trim_heap()
                conn.send(("ok", None))
            elif op == "stop":
                renderer.release()
                conn.send(("ok", None))
                break
        except (BrokenPipeError, EOFError):
            break  # the server went away mid-job (it stopped during a warm-up step or a frame)
        except Exception as exc:  # reported to the caller; the child goes on serving
            try:
                conn.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}"))
            except (BrokenPipeError, OSError):
                break


class RendererProxy:
    """A :class:`server.plan.contract.Renderer` whose renderer runs in a child process.

    Parameters
    ----------
    renderer_spec : str
        ``'module:Class'`` of the renderer the child builds (``Settings.renderer``).
    config : RenderConfig
        The configuration the child's renderer plans with (built once from ``Settings``).
    paints : callable
        id -> PaintFile in this process (the catalog); consulted for every job's paints.
    environment : dict, optional
        Variables the child sets before it builds the renderer (its cache folders and sizes).
    background : bool
        Run the child at a lower CPU priority (the snapshot lane: long renders that must not take
        the CPU from interactive sessions).
    frame_timeout_s : float
        The watchdog: a frame that takes longer ends the child (:class:`WorkerDied`).
    """

    def __init__(
        self,
        renderer_spec: str,
        config: RenderConfig,
        paints: Callable[[str], PaintFile],
        environment: dict[str, str] | None = None,
        background: bool = False,
        frame_timeout_s: float = FRAME_TIMEOUT_S,
    ):
        self._paints = paints
        self.frame_timeout_s = frame_timeout_s
        self._sent: dict[str, PaintFile] = {}
        self._lock = threading.Lock()
        self.dead = False
        context = mp.get_context("spawn")  # never fork a process that has threads and an event loop
        self._conn, child = context.Pipe()
        self._process = context.Process(target=_worker_main, args=(child, renderer_spec, config, environment, background),
                                        name="clearcoat-gl", daemon=True)  # fmt: skip
        self._process.start()
        child.close()
        kind, detail = self._receive(START_TIMEOUT_S)
        if kind != "ready":
            self.release()
            raise RuntimeError(f"render process failed to start: {detail}")

    @property
    def pid(self) -> int | None:
        return self._process.pid

    def _receive(self, timeout_s: float) -> tuple[str, Any]:
        if not self._conn.poll(timeout_s):
            self.dead = True
            raise WorkerDied(f"render process did not answer within {timeout_s:.0f} s")
        try:
            kind, detail = self._conn.recv()
        except (EOFError, OSError):
            self.dead = True
            raise WorkerDied(f"render process ended (exit code {self._process.exitcode})") from None
        return str(kind), detail

    def _send(self, message: tuple[str, Any]) -> None:
        if self.dead:
            raise WorkerDied("render process is gone")
        try:
            self._conn.send(message)
        except (BrokenPipeError, OSError):
            self.dead = True
            raise WorkerDied(f"render process ended (exit code {self._process.exitcode})") from None

    def _call(self, op: str, payload: Any) -> Any:
        self._send((op, payload))
        kind, detail = self._receive(FRAME_TIMEOUT_S)
        if kind == "error":
            raise RuntimeError(detail)
        return detail

    def render(self, state: SceneState, quality: str | None = None) -> Frame:
        return self._render("render", state, quality)[0]

    def render_with_depth(self, state: SceneState, quality: str | None = None) -> tuple[Frame, DepthBlock | None]:
        """The frame and its depth block (server/render/depth.py; None where the frame has none)."""
        return self._render("render_depth", state, quality)

    def _render(self, op: str, state: SceneState, quality: str | None) -> tuple[Frame, DepthBlock | None]:
        with self._lock:
            new_paints = {}
            for pid in dict.fromkeys(state.paints):
                paint = self._paints(pid)
                if self._sent.get(pid) != paint:
                    new_paints[pid] = self._sent[pid] = paint
            self._send((op, (state, quality, new_paints)))
            try:
                kind, detail = self._receive(self.frame_timeout_s)
            except WorkerDied:
                self._kill()  # the watchdog: a child that overran its frame is not asked again
                raise
            if kind == "error":
                for pid in new_paints:  # the child may not hold them
                    self._sent.pop(pid, None)
                raise RuntimeError(detail)
            shape, dtype, *rest = detail
            try:
                data = self._conn.recv_bytes()
            except (EOFError, OSError):
                self.dead = True
                raise WorkerDied("render process ended while sending a frame") from None
            return np.frombuffer(data, dtype=np.dtype(dtype)).reshape(shape), (rest[0] if rest else None)

    def prepare(self, state: SceneState) -> None:
        with self._lock:
            self._call("prepare", state)

    def warm_up_steps(self, state: SceneState) -> list[str]:
        """The child renderer's warm-up steps (server/render/warmup.py); [] if it has none."""
        with self._lock:
            return list(self._call("warm_up_steps", state))

    def warm_up(self, state: SceneState, step: str) -> None:
        """One warm-up step in the child; the state's paints travel with it, as with a frame."""
        with self._lock:
            self._send_paints(state)
            self._call("warm_up", (state, step))

    def _send_paints(self, state: SceneState) -> None:
        new_paints = {}
        for pid in dict.fromkeys(state.paints):
            paint = self._paints(pid)
            if self._sent.get(pid) != paint:
                new_paints[pid] = self._sent[pid] = paint
        if new_paints:
            self._call("paints", new_paints)

    def release_paints(self, paint_ids: Sequence[str] | None = None) -> None:
        with self._lock:
            ids = list(paint_ids) if paint_ids is not None else None
            for pid in ids if ids is not None else list(self._sent):
                self._sent.pop(pid, None)
            self._call("release_paints", ids)

    def _kill(self) -> None:
        if self._process.is_alive():
            self._process.kill()
            self._process.join(5.0)

    def release(self) -> None:
        """Stop the child (its GL context and every GPU object go with it)."""
        with self._lock:
            if not self.dead and self._process.is_alive():
                try:
                    self._conn.send(("stop", None))
                    if self._conn.poll(10.0):
                        self._conn.recv()
                except (OSError, EOFError):
                    pass
            self.dead = True
            self._process.join(10.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join(5.0)
            self._conn.close()


if TYPE_CHECKING:  # mypy (strict on this package) verifies that the proxy satisfies the contract
    _PROXY_IS_A_RENDERER: type[Renderer] = RendererProxy
