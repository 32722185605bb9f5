"""``/api/sessions/{id}/stream``: the frame websocket (DESIGN section 6, ``docs/api.md``).

Client -> server, JSON text:

* ``{"type": "state", "state": {...partial SceneState...}, "seq": N}``: merged into the session
  state (latest wins; ``seq`` is echoed in the header of the first frame that shows it);
* ``{"type": "ack", "frame_id": N}``: frames up to N arrived (cumulative); releases in-flight slots;
* ``{"type": "get_state"}`` and ``{"type": "ping", ...}``;
* ``{"type": "frame", "preset": KEY?}``: the camera framed on the session's mesh
  (server/view/framing.py), from the preset's view (a key of server/presets.py) or the present
  one's azimuth and elevation; answered with ``{"type": "framed", "camera": {...}}``, which the
  client sends back as its state (the page's F key and Frame button), so the state stays the
  client's and its ``seq`` marks the frame that shows it.

A ``state`` message whose camera the planner moves out of the mesh (the zoom stops at the body,
server/view/framing.py ``zoom_stop``) is answered with ``{"type": "stopped", "camera": {...},
"seq": N}``: the camera at the stop, for the state message ``seq``; the page adopts its distance so
that zooming out starts at once.

Server -> client: binary frames (``server/stream/frames.py``), and JSON text ``hello``, ``state``,
``framed``, ``stopped``, ``pong`` and ``error`` (``{"type": "error", "field": ..., "reason": ...}``): a bad message is
answered, never a reason to disconnect, up to ``invalid_messages_per_s`` answers a second (then one
summary a second); after ``invalid_messages_close_after`` bad messages in all the socket closes
(1008). The socket needs the session's token: the subprotocol ``clearcoat.token.<token>`` (what
a browser can send) or the ``X-Session-Token`` header. Each socket's outbox holds at most
``ws_max_queued_messages`` unsent messages: a client that stops reading is disconnected (1008)
rather than grow the server's memory.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from server.api.access import SESSION_TOKEN_HEADER, WS_PROTOCOL, WS_TOKEN_PREFIX
from server.api.jsoninput import JsonInputError, loads
from server.api.limits import TokenBucket
from server.stream.frames import HEADER_BYTES
from server.stream.sessions import Session, SessionLimitError, StateError
from server.stream.trace import now_ms

log = logging.getLogger(__name__)

#: Threads the sessions' zoom stops run on (each session's latest camera only, ``_stop_loop``).
#: Kept, not one started per camera message: ``Thread.start`` waits for the new thread to run,
#: which held the event loop for 15 % of the serving process's samples during a drag (py-spy,
#: ``bench page`` on the loaded 2-core machine) with frames and input queued behind it.
ZOOM_STOP_THREADS = 2
_zoom_stop_pool: ThreadPoolExecutor | None = None
_zoom_stop_pool_lock = threading.Lock()


def _zoom_stop_executor() -> ThreadPoolExecutor:
    global _zoom_stop_pool
    with _zoom_stop_pool_lock:
        if _zoom_stop_pool is None:
            _zoom_stop_pool = ThreadPoolExecutor(ZOOM_STOP_THREADS, thread_name_prefix="zoom-stop")
        return _zoom_stop_pool

router = APIRouter(tags=["stream"])
#: At most one rate-limit error message per this many seconds, so a flood is not answered by a flood.
RATE_ERROR_INTERVAL_S = 1.0


class WebSocketSink:
    """Thread-safe outbox of one socket: any thread delivers, one task sends, in order.

    At most ``max_queued`` messages wait; one more closes the socket (1008) instead: a client
    that does not read cannot make the server hold its messages.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, max_queued: int = 64):
        self.loop = loop
        self.queue: asyncio.Queue[bytes | str | None] = asyncio.Queue()
        self.closed = False
        self.max_queued = max_queued
        self.pending = 0
        self.overflowed = False
        #: interactive frames carry a depth block (the stream was opened with ``?depth=1``)
        self.depth = False
        self._lock = threading.Lock()

    def deliver(self, message: bytes | str | None) -> bool:
        if self.closed:
            return False
        with self._lock:
            if message is not None and self.pending >= self.max_queued:
                if self.overflowed:
                    return False
                self.overflowed = True
                message = None  # close after what is queued
            else:
                self.pending += message is not None
        try:
            self.loop.call_soon_threadsafe(self.queue.put_nowait, message)
        except RuntimeError:  # the event loop has shut down
            self.closed = True
            return False
        return message is not None

    def sent(self) -> None:
        with self._lock:
            self.pending -= 1

    def close(self) -> None:
        """Close the socket after what is queued (called when a session ends or is taken over)."""
        self.deliver(None)


def error(field: str, reason: str) -> str:
    return json.dumps({"type": "error", "field": field, "reason": reason})


def state_message(session: Session, kind: str = "state") -> str:
    with session.lock:
        body: dict[str, Any] = {"type": kind, "session_id": session.id, "version": session.version,
                                "state": session.state.model_dump(mode="json")}  # fmt: skip
    return json.dumps(body)


async def _send_loop(websocket: WebSocket, sink: WebSocketSink) -> None:
    try:
        while True:
            message = await sink.queue.get()
            if message is None:
                if sink.overflowed:
                    await websocket.close(code=1008, reason=f"more than {sink.max_queued} messages unread")
                else:
                    await websocket.close(code=1000)
                break
            sink.sent()
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)
    except Exception:  # the client went away mid-send: nothing to do but stop
        pass
    finally:
        sink.closed = True


class _Handler:
    def __init__(self, services, session: Session, sink: WebSocketSink):
        self.services, self.session, self.sink = services, session, sink
        settings = services.settings
        self.bucket = TokenBucket(settings.state_messages_per_s)
        self.invalid_bucket = TokenBucket(settings.invalid_messages_per_s)
        self.last_rate_error = 0.0
        self.invalid = 0
        self.unanswered = 0
        self.last_summary = 0.0
        #: The latest camera (camera dict, mesh, seq) waiting for its zoom-stop check, and whether a
        #: thread is checking: one at a time, latest wins (a wheel sends a camera every frame).
        self.stop_next: tuple[dict, str, int | None] | None = None
        self.stop_running = False
        self.stop_lock = threading.Lock()
        self.closing = False

    def reject(self, reason_label: str, field: str, reason: str) -> None:
        """Answer a bad message: each one while under ``invalid_messages_per_s``, then one summary a second."""
        self.services.metrics.rejected_messages.labels(reason_label).inc()
        self.invalid += 1
        if self.invalid > self.services.settings.invalid_messages_close_after:
            if not self.sink.closed and not self.closing:
                self.closing = True
                self.services.metrics.ws_closed.labels("invalid").inc()
                self.sink.deliver(error("(message)", f"more than {self.services.settings.invalid_messages_close_after} invalid messages; closing"))
                self.sink.close()
            return
        if self.invalid_bucket.take():
            self.sink.deliver(error(field, reason))
            return
        self.unanswered += 1
        now = time.monotonic()
        if now - self.last_summary >= RATE_ERROR_INTERVAL_S:
            self.last_summary = now
            rate = self.services.settings.invalid_messages_per_s
            self.sink.deliver(error("(message)", f"{self.unanswered} invalid messages not answered one by one "
                                                 f"(more than {rate:g} a second); the last: {field}: {reason}"))
            self.unanswered = 0

    def handle(self, text: str) -> None:
        """One message; whatever goes wrong is answered with an error message, never a dropped socket."""
        try:
            self._handle(text)
        except Exception:  # a bug: logged whole, answered, the stream goes on
            log.exception("websocket message handling failed for session %s", self.session.id)
            self.reject("internal", "(message)", "could not be handled (the server's log has the details)")

    def _handle(self, text: str) -> None:
        settings = self.services.settings
        limit = settings.max_ws_message_bytes
        if len(text) > limit:
            return self.reject("size", "(message)", f"{len(text)} characters, at most {limit}")
        try:
            message = loads(text, settings.max_json_depth, root="")
        except JsonInputError as exc:
            field, reason = exc.errors[0]
            field = "(message)" if field == "(body)" else field
            return self.reject("json", field, reason)
        if not isinstance(message, dict):
            return self.reject("json", "(message)", "must be a JSON object with a 'type'")
        kind = message.get("type")
        if kind == "state":
            return self.on_state(message)
        if kind == "ack":
            return self.on_ack(message)
        if kind == "get_state":
            self.sink.deliver(state_message(self.session))
            return None
        if kind == "frame":
            return self.on_frame(message)
        if kind == "ping":
            self.sink.deliver(json.dumps({"type": "pong", "t": message.get("t"), "server_time_ms": time.time() * 1e3}))
            return None
        return self.reject("type", "type", f"unknown message type {kind!r}; expected 'state', 'ack', 'frame', 'get_state' or 'ping'")

    def on_state(self, message: dict) -> None:
        if not self.bucket.take():
            now = time.monotonic()
            self.services.metrics.rejected_messages.labels("rate").inc()
            if now - self.last_rate_error >= RATE_ERROR_INTERVAL_S:
                self.last_rate_error = now
                rate = self.services.settings.state_messages_per_s
                self.sink.deliver(error("(message)", f"more than {rate:g} state messages per second; this one was dropped"))
            return
        seq = message.get("seq")
        if seq is not None and (not isinstance(seq, int) or isinstance(seq, bool) or not 0 <= seq < 2**32):
            return self.reject("state", "seq", "must be an integer 0 .. 2**32 - 1")
        extra = set(message) - {"type", "state", "seq"}
        if extra:
            return self.reject("state", sorted(extra)[0], "unknown field of a state message (expected 'state', 'seq')")
        partial = message.get("state")
        try:
            self.session.apply(partial, client_seq=seq, check=self.services.check_references)
        except StateError as exc:
            for field, reason in exc.errors[:8]:
                self.reject("state", f"state.{field}" if not field.startswith("state") else field, reason)
            return
        self.services.gl.wake()
        trace = self.services.gl.trace
        if trace.enabled:
            with self.session.lock:
                version, interacting = self.session.version, self.session.state.interacting
            trace.event("state", session=self.session.id, seq=seq, version=version, interacting=interacting, t_ms=now_ms())
        if isinstance(partial, dict) and "camera" in partial:
            self.check_stop(seq)

    def check_stop(self, seq: int | None) -> None:
        """Tell the client where the zoom stopped: a camera the planner moves out of the mesh
        (server/view/framing.py ``zoom_stop``) is answered with ``{"type": "stopped", "camera":
        {...the camera at the stop...}, "seq": N}``, which the page adopts so that its next zoom
        starts from the distance the frame shows. Off the event loop (the first call loads the mesh)."""
        with self.session.lock:
            state = self.session.state
        job = (state.camera.model_dump(), self.services.assets.resolve(state).mesh, seq)
        with self.stop_lock:
            self.stop_next = job
            if self.stop_running:
                return
            self.stop_running = True
        _zoom_stop_executor().submit(self._stop_loop)

    def _stop_loop(self) -> None:
        from server.view.framing import zoom_stop

        while True:
            with self.stop_lock:
                job, self.stop_next = self.stop_next, None
                if job is None:
                    self.stop_running = False
                    return
            camera, mesh, seq = job
            try:
                stop = zoom_stop(camera, mesh)
            except Exception:  # an unreadable mesh: the renderer reports it with the frame
                log.exception("zoom stop failed for session %s", self.session.id)
                continue
            if stop is not None:
                camera = dict(camera, distance_m=stop, target_m=[float(t) for t in camera["target_m"]])
                self.sink.deliver(json.dumps({"type": "stopped", "camera": camera, "seq": seq}))

    def on_frame(self, message: dict) -> None:
        """Frame the camera on the mesh (F key, Frame button, a preset on an uploaded mesh). The
        mesh's hull is computed off the event loop (the built-in car's first load takes seconds)."""
        from server.presets import CAMERA_PRESETS

        extra = set(message) - {"type", "preset"}
        if extra:
            return self.reject("frame", sorted(extra)[0], "unknown field of a frame message (expected 'preset')")
        key = message.get("preset")
        if key is not None and key not in CAMERA_PRESETS:
            return self.reject("frame", "preset", f"must be one of {', '.join(CAMERA_PRESETS)} or absent")
        with self.session.lock:
            state = self.session.state
        preset = CAMERA_PRESETS[key].camera.model_dump() if key is not None else None
        mesh = self.services.assets.resolve(state).mesh
        threading.Thread(target=self._frame, args=(state.camera.model_dump(), mesh, preset),
                         name="frame", daemon=True).start()
        return None

    def _frame(self, camera: dict, mesh: str, preset: dict | None) -> None:
        from server.view.framing import frame_request

        try:
            framed = frame_request(camera, mesh, preset)
        except Exception:  # an unreadable mesh: answered, the stream goes on
            log.exception("framing failed for session %s", self.session.id)
            self.sink.deliver(error("frame", "the mesh could not be framed (the server's log has the details)"))
            return
        framed["target_m"] = [float(t) for t in framed["target_m"]]
        self.sink.deliver(json.dumps({"type": "framed", "camera": framed}))

    def on_ack(self, message: dict) -> None:
        frame_id = message.get("frame_id")
        if not isinstance(frame_id, int) or isinstance(frame_id, bool) or frame_id < 0:
            return self.reject("ack", "frame_id", "must be a non-negative integer (the id in the frame header)")
        try:
            self.session.ack(frame_id)
        except StateError as exc:
            return self.reject("ack", *exc.errors[0])
        self.services.gl.wake()


def _offered(websocket: WebSocket) -> tuple[list[str], str | None]:
    """(subprotocols the client offered, the session token among them or in the header)."""
    offered = [p.strip() for p in websocket.headers.get("sec-websocket-protocol", "").split(",") if p.strip()]
    token = next((p[len(WS_TOKEN_PREFIX):] for p in offered if p.startswith(WS_TOKEN_PREFIX)), None)
    return offered, token or websocket.headers.get(SESSION_TOKEN_HEADER)


@router.websocket("/api/sessions/{session_id}/stream")
async def stream(websocket: WebSocket, session_id: str) -> None:
    services = websocket.app.state.services
    offered, token = _offered(websocket)
    # a browser that offered subprotocols needs one of them back; the token's is never echoed
    await websocket.accept(subprotocol=WS_PROTOCOL if WS_PROTOCOL in offered else None)
    # a session another node held (it died, or the router moved the session here) is taken over
    # once its lease runs out or it hands it over; the stored state is restored
    try:
        session, busy = await asyncio.to_thread(services.sessions.claim_wait, session_id, services.settings.session_lease_s + 2.0)
    except SessionLimitError as exc:  # restoring it here would pass this node's max_sessions
        await websocket.send_text(error("session_id", str(exc)))
        await websocket.close(code=1013)
        return
    if busy:
        await websocket.send_text(error("session_id", "another node still holds this session; reconnect in a second"))
        await websocket.close(code=1013)
        return
    if session is None:
        await websocket.send_text(error("session_id", f"no session '{session_id[:64]}'; POST /api/sessions creates one"))
        await websocket.close(code=4404)
        return
    principal = websocket.scope.get("state", {}).get("principal")
    if not session.token_matches(token) and not (principal is not None and principal.admin):
        why = "is not this session's" if token else "is missing"
        await websocket.send_text(error("token", f"the session token {why} (subprotocol {WS_TOKEN_PREFIX}<token> or {SESSION_TOKEN_HEADER})"))
        await websocket.close(code=4403)
        return
    session.touch()
    sink = WebSocketSink(asyncio.get_running_loop(), services.settings.ws_max_queued_messages)
    # ?depth=1: the page reprojects (webui/js/reproject.js); its interactive frames carry their depth
    sink.depth = websocket.query_params.get("depth") == "1"
    previous = session.attach(sink)
    if previous is not None:
        previous.deliver(error("session_id", "another client took over this session's stream"))
        previous.close()
    services.metrics.streams.inc()
    hello = json.loads(state_message(session, "hello"))
    hello.update(header_bytes=HEADER_BYTES, max_frames_in_flight=services.settings.max_frames_in_flight)
    sink.deliver(json.dumps(hello))
    sender = asyncio.create_task(_send_loop(websocket, sink))
    handler = _Handler(services, session, sink)
    services.gl.wake()
    try:
        while not sink.closed:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                break
            text = message.get("text")
            if text is None:
                handler.reject("binary", "(message)", "binary messages are not accepted; send JSON text")
                continue
            handler.handle(text)
            if sink.overflowed:  # the client is not reading: stop serving it (the sender may be stuck)
                services.metrics.ws_closed.labels("outbox").inc()
                break
    except (WebSocketDisconnect, RuntimeError):  # the client went away (RuntimeError: receive after close)
        pass
    finally:
        session.detach(sink)
        if not sink.closed:
            sink.close()
        await asyncio.wait([sender], timeout=1.0)
        sink.closed = True
        sender.cancel()
        services.metrics.streams.dec()
        services.gl.wake()
