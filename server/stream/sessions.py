"""Review sessions: the state a client drives, and the bookkeeping of its frame stream.

A session holds one :class:`~server.scene.SceneState` and its version (bumped on every accepted
change). The stream rules of DESIGN section 6 live in :meth:`Session.next_frame`:

* latest state wins: a change only bumps the version; whatever arrives before the GL thread
  picks the session up is merged into that one pending frame;
* at most ``max_frames_in_flight`` frames are handed out and not yet acknowledged;
* nothing is rendered when nothing changed;
* the interactive tier answers changes at once; the still tier follows ``still_delay_ms`` after
  the last input once the client no longer says ``interacting`` (``quality`` 'interactive' or
  'still' in the state pins one tier);
* except when the client ends an interaction (``interacting`` true -> false: the pointer is up,
  the wheel or a slider has stopped): then the still frame is the next one, at once. The client
  said the input is over, so there is nothing for the delay to wait for, and an interactive
  frame of that state (a drag's last camera) would only hold the still back by its render time
  (measured in ``bench page``: 57-186 ms of the loaded machine's up->still).

All fields are guarded by the session's lock; the GL thread, the encoder pool and the event
loop all touch them.
"""

from __future__ import annotations

import hashlib
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from pydantic import ValidationError

from server.paint.schema import errors_from_validation
from server.scene import SceneState
from server.stream.scale import InteractiveScale

Tier = Literal["interactive", "still"]


class StateError(ValueError):
    """A state change was refused: ``errors`` lists (field, reason), field in dotted form."""

    def __init__(self, errors: list[tuple[str, str]]):
        self.errors = errors
        super().__init__("; ".join(f"{f}: {r}" for f, r in errors))


def merge_state(current: SceneState, partial: Any) -> SceneState:
    """Deep-merge a partial state (dict) into ``current`` and validate the result.

    Objects merge key by key; lists and scalars replace. Raises :class:`StateError`.
    """
    if not isinstance(partial, dict):
        raise StateError([("state", "must be a JSON object of the fields to change")])

    def merge(base: Any, patch: Any) -> Any:
        if isinstance(base, dict) and isinstance(patch, dict):
            out = dict(base)
            for key, value in patch.items():
                out[key] = merge(base[key], value) if key in base else value
            return out
        return patch

    merged = merge(current.model_dump(mode="json"), partial)
    try:
        return SceneState.model_validate(merged)
    except ValidationError as exc:
        raise StateError(errors_from_validation(exc)) from None


class StreamSink(Protocol):
    """Where finished frames of a session go (the websocket handler implements it)."""

    closed: bool

    def deliver(self, message: bytes | str) -> bool:
        """Queue a message for the client from any thread; False when the socket is gone."""


@dataclass
class FrameJob:
    """One frame the GL thread is to render for a session."""

    session_id: str
    frame_id: int
    state: SceneState
    state_version: int
    client_seq: int
    tier: Tier
    sink: StreamSink


@dataclass
class Session:
    """One review session. ``last_active`` and ``last_input`` are ``time.monotonic()`` seconds."""

    id: str
    state: SceneState
    version: int = 1
    created: float = field(default_factory=time.monotonic)
    last_active: float = field(default_factory=time.monotonic)
    last_input: float = 0.0
    sink: StreamSink | None = None
    client_seq: int = 0
    frame_id: int = 0
    outstanding: set[int] = field(default_factory=set)
    sent_version: int = 0
    sent_tier: Tier | None = None
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    #: what a client shows to drive, read or end the session (only its creator is told it)
    token: str = field(default_factory=lambda: secrets.token_urlsafe(24), repr=False)
    #: who created it (``server.api.access.Principal.key``): ``GET /api/sessions`` lists one's own
    owner: str = ""
    #: the paints the last rendered frame showed, in place order (the GL thread's: a paint still
    #: baking is stood in for by the one shown before, server/stream/scheduler.py)
    shown_paints: list[str] | None = None
    #: SHA-256 (hex) of the token: what the database keeps, and all a node that restored the
    #: session from it knows (its ``token`` is then empty)
    token_hash: str = field(default="", repr=False)
    #: whether this node holds the session's lease (``server.stream.shared``); always True on its own
    claimed: bool = True
    #: the version last written to the database
    stored_version: int = 0
    #: the client ended an interaction (``interacting`` went true -> false) and no still frame
    #: has been claimed since: the still is the next frame, without ``still_delay_ms``
    released: bool = False

    def __post_init__(self) -> None:
        if not self.token_hash:
            self.token_hash = hashlib.sha256(self.token.encode()).hexdigest()
    #: the interactive tier's scale factor, from measured render times (server/stream/scale.py)
    interactive_scale: InteractiveScale | None = None

    def token_matches(self, token: str | None) -> bool:
        if token is None:
            return False
        digest = hashlib.sha256(token.encode()).hexdigest()
        return secrets.compare_digest(digest.encode(), self.token_hash.encode())

    def touch(self) -> None:
        self.last_active = time.monotonic()

    def apply(self, partial: Any, client_seq: int | None = None,
              check: Callable[[SceneState], SceneState] | None = None) -> SceneState:
        """Merge a partial state, validate it (once: :func:`merge_state`, then ``check``, which
        raises :class:`StateError` for what the schema cannot know, such as unknown paint ids)
        and bump the version, all under the session's lock; on error raise and change nothing."""
        with self.lock:
            new = merge_state(self.state, partial)
            if check is not None:
                new = check(new)
            now = time.monotonic()
            self.last_active = self.last_input = now
            if client_seq is not None:
                self.client_seq = client_seq
            if new.interacting:
                self.released = False
            elif self.state.interacting:
                self.released = True
            if new != self.state:
                self.state = new
                self.version += 1
            return self.state

    def replace(self, state: SceneState) -> None:
        with self.lock:
            self.last_active = self.last_input = time.monotonic()
            if state != self.state:
                self.state = state
                self.version += 1

    def invalidate(self) -> None:
        """Something the state names changed (a paint was edited): render the same state again."""
        with self.lock:
            self.version += 1

    def attach(self, sink: StreamSink) -> StreamSink | None:
        """Make ``sink`` the stream; returns the one it replaces. A new stream gets a fresh frame."""
        with self.lock:
            old, self.sink = self.sink, sink
            self.outstanding.clear()
            self.sent_version, self.sent_tier = 0, None
            self.last_active = time.monotonic()
            return old

    def detach(self, sink: StreamSink) -> None:
        with self.lock:
            if self.sink is sink:
                self.sink = None
                self.outstanding.clear()
            self.last_active = time.monotonic()

    def ack(self, frame_id: int) -> None:
        """Acknowledge every frame up to ``frame_id`` (cumulative)."""
        with self.lock:
            if frame_id > self.frame_id:
                raise StateError([("frame_id", f"{frame_id} was never sent; the last frame is {self.frame_id}")])
            self.outstanding = {f for f in self.outstanding if f > frame_id}
            self.last_active = time.monotonic()

    def release_frame(self, frame_id: int) -> None:
        """Forget one claimed frame that will never reach the client (render or encode failed)."""
        with self.lock:
            self.outstanding.discard(frame_id)

    def _wanted_tier(self, now: float, still_delay_s: float) -> tuple[Tier | None, float | None]:
        """(tier to render now or None, monotonic time when a still frame falls due or None)."""
        pinned = self.state.quality
        if pinned in ("interactive", "still"):
            done = self.sent_version == self.version and self.sent_tier == pinned
            return (None if done else pinned), None
        if self.released and not self.state.interacting and not (self.sent_version == self.version
                                                                  and self.sent_tier == "still"):
            return "still", None  # the interaction is over: the still at once, no interactive frame first
        still_due = self.last_input + still_delay_s
        quiet = not self.state.interacting and now >= still_due
        if self.sent_version != self.version:
            return ("still" if quiet else "interactive"), None
        if self.sent_tier == "interactive" and not self.state.interacting:
            return ("still", None) if quiet else (None, still_due)
        return None, None

    def next_frame(
        self, now: float, still_delay_s: float, max_in_flight: int, defer_still_s: float = 0.0
    ) -> tuple[FrameJob | None, float | None]:
        """Claim the next frame to render, if any; else the time a still frame falls due.

        Called by the GL thread's scheduler only. Claiming counts the frame as in flight.
        ``defer_still_s`` > 0 declines a still frame that has been due for less than that (the
        scheduler's first pass, which serves interactive frames first).
        """
        with self.lock:
            if self.sink is None or self.sink.closed or len(self.outstanding) >= max_in_flight:
                return None, None
            tier, due = self._wanted_tier(now, still_delay_s)
            if tier is None:
                return None, due
            if tier == "still" and defer_still_s > 0.0 and now < self.last_input + still_delay_s + defer_still_s:
                return None, None
            if tier == "still":
                self.released = False
            self.frame_id += 1
            self.outstanding.add(self.frame_id)
            self.sent_version, self.sent_tier = self.version, tier
            job = FrameJob(self.id, self.frame_id, self.state, self.version, self.client_seq, tier, self.sink)
            return job, None


class SessionLimitError(Exception):
    pass


class SessionQuotaError(SessionLimitError):
    """One client's share of the sessions is used up (the server as a whole has room)."""


class SessionManager:
    """The open sessions, their limit and their idle timeout."""

    def __init__(self, max_sessions: int, idle_timeout_s: float, on_change: Callable[[], None] = lambda: None):
        self.max_sessions = max_sessions
        self.idle_timeout_s = idle_timeout_s
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()
        self._on_change = on_change

    def create(self, state: SceneState, owner: str = "", max_owned: int | None = None) -> Session:
        """A new session of ``owner``; :class:`SessionLimitError` beyond ``max_sessions`` or
        (:class:`SessionQuotaError`) beyond ``max_owned`` sessions of that owner."""
        with self._lock:
            if len(self._sessions) >= self.max_sessions:
                raise SessionLimitError(
                    f"{len(self._sessions)} sessions are open, the server's limit (max_sessions); "
                    "close one (DELETE /api/sessions/{id}) or try again later"
                )
            owned = sum(1 for s in self._sessions.values() if s.owner == owner)
            if max_owned is not None and owned >= max_owned:
                raise SessionQuotaError(
                    f"this client has {owned} open sessions, its limit (max_sessions_per_client); "
                    "end one (DELETE /api/sessions/{id}) first"
                )
            session_id = secrets.token_urlsafe(12)
            session = self._sessions[session_id] = Session(session_id, state, owner=owner)
        self._on_change()
        return session

    def get(self, session_id: str) -> Session | None:
        with self._lock:
            return self._sessions.get(session_id)

    def claim(self, session_id: str) -> tuple[Session | None, bool]:
        """(the session or None, whether another node holds it): never, on a node of its own."""
        return self.get(session_id), False

    def claim_wait(self, session_id: str, timeout_s: float) -> tuple[Session | None, bool]:
        return self.claim(session_id)

    def persist(self, session: Session) -> bool:
        """Store the session's state (nothing to do in memory alone); False if this node lost it."""
        return True

    def all(self) -> list[Session]:
        with self._lock:
            return list(self._sessions.values())

    def __len__(self) -> int:
        with self._lock:
            return len(self._sessions)

    def remove(self, session_id: str) -> Session | None:
        with self._lock:
            session = self._sessions.pop(session_id, None)
        if session is not None:
            self._on_change()
        return session

    def expire(self, now: float | None = None) -> list[Session]:
        """End the sessions idle longer than the timeout with no stream attached; return them."""
        now = time.monotonic() if now is None else now
        with self._lock:
            idle = [
                s
                for s in self._sessions.values()
                if (s.sink is None or s.sink.closed) and now - s.last_active > self.idle_timeout_s
            ]
            for s in idle:
                del self._sessions[s.id]
        if idle:
            self._on_change()
        return idle
