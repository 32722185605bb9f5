"""The one GL thread and its fair scheduler (DESIGN section 6).

One thread creates the renderer (and with it the EGL context) and is the only one that ever calls
it. Work comes from two places:

* sessions with a pending frame (:meth:`Session.next_frame`), served round robin: after a
  session got a frame, every other session with work gets one before it gets the next;
* one-off calls (snapshots, swatches) queued with :meth:`GLThread.call`, alternated with
  session frames so that neither starves the other.

A finished frame goes to a small encoder pool; the GL thread starts the next render at once, so
render and JPEG encode overlap on two cores. When no session is open for
``renderer_idle_release_s`` the renderer is released (GPU memory freed) and rebuilt on demand.
After a still frame, once nothing else waits, the renderer prepares what the interactive tier of
that state will draw (:meth:`Renderer.prepare`: the coarse car), so the next drag finds it built.

Warm-up (:class:`WarmUp`): from :meth:`GLThread.start`, and again whenever a new renderer is built
(after an idle release or a dead render process), the renderer's warm-up steps
(``warm_up_steps`` / ``warm_up``, :mod:`server.render.warmup`: the default paints baked, the
default mesh's LOD chain, every shader variant the page can reach) run one at a time whenever no
session frame or snapshot waits, so nothing a first drag needs is built during it. ``/healthz``
reports their progress, and ``ready`` from the step named 'ready' on.

Priorities when several things wait: session frames (interactive before still) and one-off calls
alternate; then warm-up steps (those after the 'ready' marker only while no session is open); then
the interactive tier's preparation; then background calls
(swatches, :meth:`GLThread.call` with ``background=True``), which never take the GL thread from a
session that has a frame to render, nor within ``BACKGROUND_QUIET_S`` of a session's last input.

Interactive frames are rendered at a scale chosen from their measured render time, per session
(:class:`~server.stream.scale.InteractiveScale`; the still frame never).

Paint switches (:class:`~server.stream.baker.PaintBaker`): a frame whose paint has no bake yet is
rendered with the paint its session showed last in that place, flagged ``pending`` in its header,
while the bake runs off the GL thread; when the bake is done the session renders again. Only a
session's very first frame waits for its bake.

The renderer is anything that satisfies :class:`server.plan.contract.Renderer`: the
:class:`~server.stream.render_process.RendererProxy` of the server, or a renderer in this process.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np

from server.plan.contract import Renderer
from server.redact import public_reason
from server.scene import SceneState
from server.settings import Settings
from server.stream.frames import FLAG_PENDING, QUALITY_FLAGS, DepthBlock, FrameHeader, encode_jpeg, pack_frame
from server.stream.metrics import Metrics
from server.stream.baker import PaintBaker
from server.stream.render_process import WorkerDied
from server.stream.scale import InteractiveScale
from server.stream.sessions import FrameJob, Session
from server.stream.trace import FrameTrace, now_ms

log = logging.getLogger(__name__)

#: The adaptive interactive scale never makes a frame smaller than this (pixels): below it the
#: render time is the frame's fixed cost, not its pixels, and a smaller frame would gain nothing.
MIN_ADAPTIVE_PIXELS = 320 * 180

#: Background calls (swatches) wait until no session has had input for this long (s): between two
#: frames of a drag the GL thread is briefly free (the frame in flight awaits its ack), and a
#: swatch started then (0.5-1.3 s on the loaded machine) was a gap in the drag.
BACKGROUND_QUIET_S = 1.0

#: Longest a due still frame yields to other sessions' interactive frames (s). Half a second
#: keeps an orbiting reviewer's latency low while the idle one still gets the quality frame soon.
STILL_MAX_DEFER_S = 0.5


class WarmUp:
    """Progress of the warm-up (read by ``/healthz`` from any thread).

    ``state``: 'off' (disabled, or the renderer has no warm-up), 'pending' (not started), 'running',
    'done'. ``ready`` becomes True at the step named 'ready', or when the first round is over. A
    failed step is logged and counted in ``errors`` and does not hold readiness back (the frame
    that needs it meets the fault and reports it).
    """

    def __init__(self, enabled: bool):
        self.state = "pending" if enabled else "off"
        self.ready = not enabled
        self.steps: list[str] = []
        self.done = 0
        self.step: str | None = None
        self.errors: list[str] = []
        self.started: float | None = None
        self.seconds: float | None = None
        self.rounds = 0
        #: this round is past its 'ready' marker (its remaining steps wait for no session to be open)
        self.past_ready = False

    @property
    def waiting(self) -> bool:
        return self.state in ("pending", "running")

    def public(self) -> dict[str, Any]:
        """What ``/healthz`` shows: state, steps done of total, the step count at which it is
        ready (``ready_at``), the current step, seconds."""
        elapsed = self.seconds if self.seconds is not None else (time.monotonic() - self.started if self.started else 0.0)
        ready_at = self.steps.index("ready") if "ready" in self.steps else len(self.steps)
        return {"state": self.state, "ready": self.ready, "done": self.done, "total": len(self.steps),
                "ready_at": ready_at, "step": self.step, "seconds": round(elapsed, 2), "errors": len(self.errors)}  # fmt: skip


class GLThread:
    """Owner of the renderer; renders every session's frames and the one-off calls.

    Parameters
    ----------
    settings : Settings
    metrics : Metrics
    make_renderer : callable
        Builds the renderer (a :class:`server.plan.contract.Renderer`); called on the GL thread.
    resolve : callable
        Turns a session's state into the state handed to the renderer (uploaded mesh and
        environment ids -> file paths). Identity by default.
    warm_state : SceneState, optional
        The state sessions start from, whose paints, mesh and shader variants the warm-up builds;
        None: no warm-up (``ready`` at once).
    baker : PaintBaker, optional
        Bakes a newly shown paint off the GL thread (the frame meanwhile shows the old paint,
        flagged pending); None: the renderer bakes it during the frame.
    """

    def __init__(
        self,
        settings: Settings,
        metrics: Metrics,
        make_renderer: Callable[[], Renderer],
        resolve: Callable[[SceneState], SceneState] = lambda s: s,
        warm_state: SceneState | None = None,
        baker: PaintBaker | None = None,
    ) -> None:
        self.settings = settings
        self.metrics = metrics
        self._make_renderer = make_renderer
        self._resolve = resolve
        self._cond = threading.Condition()
        self._sessions: list[Session] = []
        self._calls: deque[tuple[Callable[[Renderer], Any], Future[Any]]] = deque()
        self._background: deque[tuple[Callable[[Renderer], Any], Future[Any]]] = deque()
        self._warm_state = warm_state
        self.warmup = WarmUp(warm_state is not None)
        self._baker = baker
        self._rr = 0
        self._prefer_calls = False
        self._stopping = False
        self._renderer: Renderer | None = None
        #: the last still frame's state, whose interactive tier is prepared once nothing waits
        self._to_prepare: SceneState | None = None
        self.renderer_error: str | None = None
        self._last_used = time.monotonic()
        #: per-frame timings (``Settings.frame_trace_path``; off by default)
        self.trace = FrameTrace(settings.frame_trace_path)
        self._encoders = ThreadPoolExecutor(settings.encoder_threads, thread_name_prefix="clearcoat-encode")
        self._thread = threading.Thread(target=self._run, name="clearcoat-gl", daemon=True)

    # --- control from other threads ------------------------------------------------------

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        self._thread.join(timeout_s)
        self._encoders.shutdown(wait=True, cancel_futures=True)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    @property
    def renderer_loaded(self) -> bool:
        return self._renderer is not None

    def add_session(self, session: Session) -> None:
        with self._cond:
            self._sessions.append(session)
            self._cond.notify_all()

    def remove_session(self, session: Session) -> None:
        """Stop serving ``session`` and free the GPU copies of paints no other session shows."""
        with self._cond:
            if session in self._sessions:
                self._sessions.remove(session)
            in_use = {p for s in self._sessions for p in s.state.paints}
            self._cond.notify_all()
        self.forget_paints([p for p in session.state.paints if p not in in_use])

    def wake(self) -> None:
        """Something changed (state, ack, new stream): look for work now."""
        with self._cond:
            self._cond.notify_all()

    def call(self, fn: Callable[[Renderer], Any], background: bool = False) -> Future[Any]:
        """Run ``fn(renderer)`` on the GL thread; the future holds its result or exception.
        ``background``: only when no session frame, snapshot or warm-up step waits (swatches)."""
        future: Future[Any] = Future()
        with self._cond:
            if self._stopping:
                future.set_exception(RuntimeError("the GL thread has stopped"))
                return future
            (self._background if background else self._calls).append((fn, future))
            self._cond.notify_all()
        return future

    def forget_paints(self, paint_ids: list[str]) -> None:
        """Free the renderer's GPU copies of these paints (edited, deleted, or no longer shown)."""
        if self._renderer is None or not paint_ids:
            return
        ids = list(paint_ids)
        self.call(lambda renderer: renderer.release_paints(ids))

    def forget_unused_paints(self, paint_ids: list[str]) -> None:
        """Free these paints' GPU copies unless a session (or the warm-up's state) shows them: a
        catalog of swatches must not push the paints sessions draw out of the renderer's cache."""
        with self._cond:
            in_use = {p for s in self._sessions for p in s.state.paints}
        if self._warm_state is not None:
            in_use.update(self._warm_state.paints)
        self.forget_paints([p for p in paint_ids if p not in in_use])

    def render_image(self, state: SceneState, quality: str = "still", background: bool = False) -> Future[Any]:
        """A frame of ``state`` outside any stream (snapshot, swatch): Future[(H, W, 3) uint8].
        ``background``: see :meth:`call`."""
        resolved = self._resolve(state)
        return self.call(lambda renderer: self._timed_render(renderer, resolved, quality)[0], background)

    def encode(self, fn: Callable[[], Any]) -> Future[Any]:
        """Run an encode job on the encoder pool (never on the GL thread)."""
        return self._encoders.submit(fn)

    # --- the GL thread -------------------------------------------------------------------

    def _renderer_now(self) -> Renderer:
        if self._renderer is None:
            try:
                self._renderer = self._make_renderer()
                self.renderer_error = None
            except Exception as exc:
                self.renderer_error = f"{type(exc).__name__}: {exc}"
                raise
            if self.warmup.state == "done":  # a new renderer (idle release, a dead process): warm it too
                self.warmup.state, self.warmup.steps, self.warmup.done = "pending", [], 0
        self._last_used = time.monotonic()
        return self._renderer

    def _release_renderer(self) -> None:
        renderer, self._renderer = self._renderer, None
        self._to_prepare = None
        if renderer is not None:
            try:
                renderer.release()
            except Exception:
                log.exception("renderer.release() failed")

    def _next_session_frame(self, now: float) -> tuple[FrameJob | None, Session | None, float | None]:
        """Round robin over sessions: the first after the last served that has a frame to render.

        Two passes: the first serves interactive frames only (a still frame costs several
        interactive ones and nobody is waiting on it with the mouse down), unless a still frame
        has waited ``STILL_MAX_DEFER_S``; the second serves anything, so stills are never starved.
        """
        due_min: float | None = None
        n = len(self._sessions)
        delay_s = self.settings.still_delay_ms / 1000.0
        for defer_s in (STILL_MAX_DEFER_S, 0.0) if n > 1 else (0.0,):
            for k in range(n):
                index = (self._rr + k) % n
                session = self._sessions[index]
                job, due = session.next_frame(now, delay_s, self.settings.max_frames_in_flight, defer_s)
                if job is not None:
                    self._rr = index + 1
                    return job, session, None
                if due is not None:
                    due_min = due if due_min is None else min(due_min, due)
        return None, None, due_min

    def _run(self) -> None:
        while True:
            with self._cond:
                if self._stopping:
                    break
                now = time.monotonic()
                task: Callable[[], None] | None = None
                what = "call"  # what the task is, for the frame trace
                job = session = None
                due = None
                if self._calls and (self._prefer_calls or not self._sessions):
                    fn, future = self._calls.popleft()
                    task = lambda fn=fn, future=future: self._run_call(fn, future)  # noqa: E731
                else:
                    job, session, due = self._next_session_frame(now)
                    if job is not None:
                        task = lambda job=job, session=session: self._render_frame(job, session)  # noqa: E731
                        what = "frame"
                    elif self._calls:
                        fn, future = self._calls.popleft()
                        task = lambda fn=fn, future=future: self._run_call(fn, future)  # noqa: E731
                self._prefer_calls = not self._prefer_calls
                # steps after 'ready' (seconds each) wait until no session is open: once the server
                # is ready a step must never hold a session's frames (measured: a first drag at
                # 0.5 fps with 5.8 s gaps while the other environments were built)
                warm_now = self.warmup.waiting and not (self.warmup.past_ready and self._sessions)
                if task is None and warm_now and not self._stopping:
                    task, what = self._warm_step, "warm-up"
                if task is None and self._to_prepare is not None and self._renderer is not None:
                    task, what = self._prepare, "prepare"
                if task is None and self._background:
                    quiet_at = max((s.last_input for s in self._sessions), default=0.0) + BACKGROUND_QUIET_S
                    if now >= quiet_at:
                        fn, future = self._background.popleft()
                        task = lambda fn=fn, future=future: self._run_call(fn, future)  # noqa: E731
                        what = "background"
                    else:  # a session had input just now: its next frame must not wait behind a swatch
                        due = quiet_at if due is None else min(due, quiet_at)
                if task is None:
                    idle_release = self.settings.renderer_idle_release_s
                    if self._renderer is not None and not self._sessions and now - self._last_used > idle_release:
                        task = self._release_renderer  # outside the lock: stopping a render process takes a while
                        what = "release"
                if task is None:
                    timeout = idle_release if self._renderer is not None else None
                    if due is not None:
                        timeout = max(0.0, due - now) if timeout is None else min(timeout, max(0.0, due - now))
                    self._cond.wait(timeout)
                    continue
            if self.trace.enabled and what != "frame":  # frames are traced with their timings when sent
                start_ms = now_ms()
                task()
                self.trace.event("task", what=what, start_ms=start_ms, end_ms=now_ms())
            else:
                task()
        self._release_renderer()
        for _, future in [*self._calls, *self._background]:
            future.cancel()

    def _with_renderer(self, fn: Callable[[Renderer], Any]) -> Any:
        """``fn(renderer)``; if the render process died under it, once more on a fresh one (and
        should that one die too, the next call starts another)."""
        try:
            return fn(self._renderer_now())
        except WorkerDied:
            self._drop_dead_renderer()
        try:
            return fn(self._renderer_now())
        except WorkerDied:
            self._drop_dead_renderer()
            raise

    def _drop_dead_renderer(self) -> None:
        log.error("the render process died; a new one starts with the next frame")
        self._release_renderer()

    def _prepare(self) -> None:
        """Let the renderer build what the interactive tier of the last still frame's state needs.
        A failure is logged: the interactive frame will meet (and report) the same fault itself."""
        state, self._to_prepare = self._to_prepare, None
        if state is None:
            return
        try:
            self._with_renderer(lambda renderer: renderer.prepare(state))
        except Exception:
            log.exception("preparing the interactive tier failed")

    def _warm_step(self) -> None:
        """One warm-up step (the first call asks the renderer for its steps)."""
        warm, state = self.warmup, self._warm_state
        if state is None:
            warm.state = "off"
            return
        if warm.state == "pending":
            warm.state, warm.started, warm.seconds, warm.done, warm.step = "running", time.monotonic(), None, 0, None
            warm.past_ready = False
            try:
                renderer = self._renderer_now()
                steps = getattr(renderer, "warm_up_steps", None)
                warm.steps = list(steps(state)) if steps is not None else []
            except Exception as exc:
                log.exception("warm-up: the renderer could not say its steps")
                warm.errors.append(f"(steps): {public_reason(exc)}")
                warm.steps = []
        if warm.done < len(warm.steps) and warm.steps[warm.done] == "ready":
            warm.ready = warm.past_ready = True  # the steps after it: a session's later needs (environments)
            warm.done += 1
            if warm.done < len(warm.steps):
                return  # the next one waits until no session is open (_run)
        if warm.done < len(warm.steps):
            step = warm.step = warm.steps[warm.done]
            t0 = time.perf_counter()
            try:
                self._with_renderer(lambda renderer: renderer.warm_up(state, step))  # type: ignore[attr-defined]
            except Exception as exc:
                log.exception("warm-up step %s failed", step)
                warm.errors.append(f"{step}: {public_reason(exc)}")
            log.info("warm-up %s: %.2f s", step, time.perf_counter() - t0)
            warm.done += 1
        if warm.done >= len(warm.steps):
            warm.state, warm.step, warm.ready = "done", None, True
            warm.seconds = time.monotonic() - (warm.started or time.monotonic())
            warm.rounds += 1
            log.info("warm-up done in %.1f s (%d steps)", warm.seconds, len(warm.steps))

    def _run_call(self, fn: Callable[[Renderer], Any], future: Future[Any]) -> None:
        if not future.set_running_or_notify_cancel():
            return
        try:
            future.set_result(self._with_renderer(fn))
        except BaseException as exc:  # handed to the caller, never kills the GL thread
            future.set_exception(exc)

    def _timed_render(self, renderer: Renderer, state: SceneState, quality: str,
                      depth: bool = False) -> tuple[np.ndarray, float, DepthBlock | None]:
        """(frame, render seconds, its depth block: only with ``depth`` and a renderer that reads it)."""
        t0 = time.perf_counter()
        with_depth = getattr(renderer, "render_with_depth", None) if depth else None
        if with_depth is not None:
            rgb, block = with_depth(state, quality=quality)
        else:
            rgb, block = renderer.render(state, quality=quality), None
        seconds = time.perf_counter() - t0
        self.metrics.render_seconds.labels(quality).observe(seconds)
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] < 3 or rgb.dtype != np.uint8:
            raise RuntimeError(f"renderer returned {rgb.dtype} {rgb.shape}, expected (H, W, 3) uint8")
        return rgb, seconds, block

    def _stand_in(self, state: SceneState, session: Session) -> SceneState | None:
        """``state`` with each paint whose bake is not done yet replaced by the one the session
        showed in its place (the bake is requested; the session renders again when it is done), or
        None when every paint is ready or there is nothing to stand in (a first frame)."""
        if self._baker is None:
            return None
        missing = {pid for pid in state.paints if not self._baker.ready(pid)}
        shown = session.shown_paints
        if not missing or shown is None or len(shown) != len(state.paints):
            return None
        paints = []
        for new, old in zip(state.paints, shown):
            if new in missing and (old == new or old in missing):
                return None  # an edited paint (its old content is gone) or nothing baked to show
            paints.append(old if new in missing else new)

        def baked() -> None:
            session.invalidate()
            self.wake()

        for pid in missing:
            self._baker.request(pid, baked)
        return state.model_copy(update={"paints": paints})

    def _interactive_factor(self, state: SceneState, session: Session) -> float:
        """The factor on this session's interactive frame side (server/stream/scale.py)."""
        settings = self.settings
        if settings.interactive_frame_ms <= 0:
            return 1.0
        if session.interactive_scale is None:
            session.interactive_scale = InteractiveScale(settings.interactive_frame_ms,
                                                         min(1.0, settings.interactive_scale_min / settings.interactive_scale))
        vp = state.viewport
        pixels = vp.width_px * vp.height_px * (vp.device_pixel_ratio * settings.interactive_scale) ** 2
        floor = min(1.0, (MIN_ADAPTIVE_PIXELS / max(pixels, 1.0)) ** 0.5)
        return float(max(session.interactive_scale.factor, floor))

    def _render_frame(self, job: FrameJob, session: Session) -> None:
        claim_ms = now_ms()
        try:
            state = self._resolve(job.state)
            stand_in = self._stand_in(state, session)
            rendered = stand_in or state
            factor = self._interactive_factor(rendered, session) if job.tier == "interactive" else 1.0
            if factor < 1.0:  # fewer pixels for a slow machine: the page scales the frame to its canvas
                vp = rendered.viewport
                rendered = rendered.model_copy(update={"viewport": vp.model_copy(update={"device_pixel_ratio": vp.device_pixel_ratio * factor})})
            # the page's reprojection asked for depth (stream ?depth=1): interactive frames carry it
            depth = job.tier == "interactive" and getattr(job.sink, "depth", False)
            rgb, render_s, depth_block = self._with_renderer(lambda renderer: self._timed_render(renderer, rendered, job.tier, depth))
            if job.tier == "interactive" and session.interactive_scale is not None:
                session.interactive_scale.observe(render_s * 1e3, factor)
        except Exception as exc:
            log.exception("render failed for session %s", job.session_id)
            session.release_frame(job.frame_id)
            job.sink.deliver(json.dumps({"type": "error", "field": "(render)", "reason": public_reason(exc)}))
            return
        session.shown_paints = list(rendered.paints)
        times = {"claim_ms": claim_ms, "render_end_ms": now_ms()} if self.trace.enabled else None
        self._encoders.submit(self._encode_and_send, job, session, rgb, render_s, stand_in is not None, depth_block, times)
        self._to_prepare = state if job.tier == "still" and stand_in is None else None

    def _encode_and_send(self, job: FrameJob, session: Session, rgb: np.ndarray, render_s: float,
                         pending: bool = False, depth: DepthBlock | None = None,
                         times: dict[str, float] | None = None) -> None:
        try:
            encode_start_ms = now_ms()
            quality = self.settings.frame_quality_still if job.tier == "still" else self.settings.frame_quality_interactive
            t0 = time.perf_counter()
            jpeg = encode_jpeg(rgb, quality, subsampling="444" if job.tier == "still" else "420")
            encode_s = time.perf_counter() - t0
            self.metrics.encode_seconds.labels("jpeg").observe(encode_s)
            header = FrameHeader(
                QUALITY_FLAGS[job.tier], job.frame_id, job.state_version, job.client_seq,
                rgb.shape[1], rgb.shape[0], render_s * 1e3, encode_s * 1e3, time.time() * 1e3, 0,
                FLAG_PENDING if pending else 0,
            )  # fmt: skip
            message = pack_frame(header, jpeg, depth)
            if job.sink.deliver(message):
                self.metrics.frames.labels(job.tier).inc()
                self.metrics.frame_bytes.observe(len(message))
                if times is not None:
                    self.trace.event("frame", session=job.session_id, frame_id=job.frame_id, tier=job.tier,
                                     version=job.state_version, seq=job.client_seq, **times,
                                     encode_start_ms=encode_start_ms, sent_ms=header.server_time_ms,
                                     render_ms=render_s * 1e3, encode_ms=encode_s * 1e3, bytes=len(message),
                                     width=rgb.shape[1], height=rgb.shape[0])  # fmt: skip
            else:
                self.metrics.dropped_frames.inc()
        except Exception:
            log.exception("encode failed for session %s", job.session_id)
            self.metrics.dropped_frames.inc()
            session.release_frame(job.frame_id)
            self.wake()
