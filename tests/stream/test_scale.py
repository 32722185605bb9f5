"""The interactive tier's adaptive scale (server/stream/scale.py): it trades resolution for rate
only when frames are slow, converges where the render time meets the target, stays inside its
bounds, and the scheduler hands the renderer the smaller frame (the still frame never)."""

from __future__ import annotations

import time

import pytest

from server.scene import SceneState, Viewport
from server.settings import Settings
from server.stream.metrics import Metrics
from server.stream.scale import InteractiveScale
from server.stream.scheduler import GLThread
from server.stream.sessions import Session
from tests.stream.fakes import TimedRenderer


def _run(scale: InteractiveScale, ms_at_full: float, frames: int = 60) -> list[float]:
    """Frames whose render time grows with the pixels: ms_at_full * factor^2."""
    out = []
    for _ in range(frames):
        used = scale.factor
        out.append(scale.observe(ms_at_full * used**2, used))
    return out


def test_fast_frames_keep_the_configured_scale():
    assert _run(InteractiveScale(20.0, 0.5), ms_at_full=8.0)[-1] == 1.0


def test_slow_frames_converge_where_the_time_meets_the_target():
    factors = _run(InteractiveScale(20.0, 0.25), ms_at_full=80.0)
    # the ideal is sqrt(20 / 80) = 0.5; the factor snaps to 1/16 steps
    assert factors[-1] == pytest.approx(0.5, abs=1 / 16)
    assert len(set(factors[-20:])) == 1, "the frame size keeps changing at a steady load"
    assert factors[0] > 0.5, "one slow frame halved the resolution at once"


def test_the_factor_stays_within_its_bounds():
    assert _run(InteractiveScale(20.0, 0.5), ms_at_full=2000.0)[-1] == 0.5
    scale = InteractiveScale(20.0, 0.5)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        assert scale.observe(bad, 1.0) == 1.0
    assert _run(InteractiveScale(0.0, 0.5), ms_at_full=2000.0)[-1] == 1.0, "target 0 is off"


class _Sink:
    closed = False

    def __init__(self):
        self.count = 0

    def deliver(self, message):
        self.count += isinstance(message, bytes)
        return True


def test_the_scheduler_renders_slow_sessions_smaller_and_stills_at_full_size():
    settings = Settings.model_construct(still_delay_ms=0.0, max_frames_in_flight=64, encoder_threads=1,
                                        renderer_idle_release_s=600.0, interactive_frame_ms=20.0,
                                        interactive_scale_min=0.25, interactive_scale=0.5)  # fmt: skip
    renderer = TimedRenderer(0.05, lambda state: state.viewport.device_pixel_ratio)  # slower than the 20 ms target
    gl = GLThread(settings, Metrics(), lambda: renderer)
    state = SceneState(viewport=Viewport(width_px=1280, height_px=720, device_pixel_ratio=2.0), interacting=True)
    session = Session("s", state)
    session.attach(_Sink())
    gl.add_session(session)
    gl.start()
    try:
        for i in range(12):
            session.apply({"camera": {"azimuth_deg": 40.0 + i}})
            gl.wake()
            deadline = time.monotonic() + 5
            while len(renderer.frames) <= i and time.monotonic() < deadline:
                time.sleep(0.005)
        session.apply({"interacting": False})
        gl.wake()
        deadline = time.monotonic() + 5
        while not any(q == "still" for q, _ in renderer.frames) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        gl.stop()
    interactive = [dpr for q, dpr in renderer.frames if q == "interactive"]
    assert interactive[0] == 2.0 and interactive[-1] < 2.0 * 0.8, interactive
    assert min(interactive) >= 2.0 * 0.5 - 1e-9  # interactive_scale_min / interactive_scale
    assert [dpr for q, dpr in renderer.frames if q == "still"] == [2.0]
