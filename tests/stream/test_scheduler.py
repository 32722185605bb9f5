"""The GL thread's scheduling of a session's tiers around a pointer-up, and its frame trace (no GL)."""

from __future__ import annotations

import struct
import time


from server.scene import SceneState
from server.settings import Settings
from server.stream.metrics import Metrics
from server.stream.scheduler import GLThread
from server.stream.sessions import Session
from server.stream.trace import read_trace
from tests.stream.fakes import TimedRenderer


class _AckingSink:
    """Acknowledges each frame as it is delivered (a page that decodes at once)."""

    closed = False

    def __init__(self):
        self.session: Session | None = None

    def deliver(self, message):
        if isinstance(message, bytes) and self.session is not None:
            self.session.ack(struct.unpack_from("<I", message, 8)[0])
        return True


def _wait(predicate, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return False


def _drag_then_release(settings: Settings) -> tuple[TimedRenderer, int]:
    renderer = TimedRenderer(0.03, lambda state: state.camera.azimuth_deg)  # 30 ms a frame
    gl = GLThread(settings, Metrics(), lambda: renderer)
    session = Session("s", SceneState())
    sink = _AckingSink()
    sink.session = session
    session.attach(sink)
    gl.add_session(session)
    gl.start()
    try:
        assert _wait(lambda: len(renderer.frames) >= 1)  # the session's first frame
        for i in range(6):
            session.apply({"camera": {"azimuth_deg": 40.0 + i}, "interacting": True})
            gl.wake()
            time.sleep(0.02)  # faster than a frame: a frame is in flight at the release
        released_at = len(renderer.frames)
        session.apply({"camera": {"azimuth_deg": 50.0}, "interacting": False})
        gl.wake()
        assert _wait(lambda: any(q == "still" for q, _ in renderer.frames[released_at:]))
        time.sleep(0.2)  # anything else it would render
    finally:
        gl.stop()
    return renderer, released_at


def test_pointer_up_renders_the_still_next():
    """After the release the GL thread finishes the frame it had started (at most one, of the
    drag) and then renders the still of the final state: no interactive frame of that state first,
    and nothing after it. The product's settings (still delay 60 ms, two frames in flight)."""
    renderer, released_at = _drag_then_release(Settings())
    after = renderer.frames[released_at:]
    stills = [i for i, (q, _) in enumerate(after) if q == "still"]
    assert len(stills) == 1 and after[stills[0]] == ("still", 50.0), after
    assert stills[0] <= 1 and all(q == "interactive" and az < 50.0 for q, az in after[: stills[0]]), after
    assert after[-1] == ("still", 50.0), after


def test_frame_trace_records_every_frame_in_order(tmp_path):
    path = tmp_path / "trace.jsonl"
    renderer, _ = _drag_then_release(Settings(frame_trace_path=path))
    frames = [e for e in read_trace(path) if e["kind"] == "frame"]
    assert len(frames) == len(renderer.frames) and [e["tier"] for e in frames] == [q for q, _ in renderer.frames]
    for e in frames:
        assert e["claim_ms"] <= e["render_end_ms"] <= e["encode_start_ms"] <= e["sent_ms"]
        assert e["render_end_ms"] - e["claim_ms"] >= 25.0  # the renderer's 30 ms sleep
        assert (e["width"], e["height"]) == (4, 4) and e["bytes"] > 0
    assert [e["frame_id"] for e in frames] == sorted(e["frame_id"] for e in frames)
