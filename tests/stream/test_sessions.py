"""The stream rules of a session (DESIGN 6), without sockets or GL: latest wins, in-flight cap, tiers."""

from __future__ import annotations

import pytest

from server.stream.sessions import Session, SessionLimitError, SessionManager, StateError, merge_state
from server.scene import SceneState


class Sink:
    closed = False

    def deliver(self, message):
        return True


DELAY_S = 0.1


def streaming_session() -> Session:
    s = Session("s", SceneState())
    s.attach(Sink())
    return s


def test_merge_is_deep_and_validated():
    base = SceneState()
    merged = merge_state(base, {"camera": {"fov_deg": 50.0}})
    assert merged.camera.fov_deg == 50.0 and merged.camera.distance_m == base.camera.distance_m
    with pytest.raises(StateError) as err:
        merge_state(base, {"camera": {"fov_deg": 500.0}})
    assert err.value.errors[0][0] == "camera.fov_deg"
    with pytest.raises(StateError) as err:
        merge_state(base, {"layout": {"kind": "wipe"}})  # a wipe needs two paints: the merged state is checked
    assert "2 paints" in err.value.errors[0][1]
    with pytest.raises(StateError):
        merge_state(base, {"camera": {"zoom": 2}})
    with pytest.raises(StateError):
        merge_state(base, [1, 2])


def test_nothing_rendered_when_nothing_changed():
    s = streaming_session()
    job, _ = s.next_frame(now=100.0, still_delay_s=DELAY_S, max_in_flight=2)
    assert job is not None and job.tier == "still"  # first frame of a quiet session: the still one
    s.ack(job.frame_id)
    assert s.next_frame(now=101.0, still_delay_s=DELAY_S, max_in_flight=2) == (None, None)
    s.apply({})  # an empty change changes nothing
    assert s.next_frame(now=102.0, still_delay_s=DELAY_S, max_in_flight=2)[0] is None


def test_latest_state_wins_and_in_flight_cap():
    s = streaming_session()
    for i in range(50):
        s.apply({"camera": {"azimuth_deg": float(i)}, "interacting": True}, client_seq=i)
    job1, _ = s.next_frame(1e9, DELAY_S, 2)
    assert job1.tier == "interactive" and job1.state.camera.azimuth_deg == 49.0 and job1.client_seq == 49
    s.apply({"camera": {"azimuth_deg": 60.0}})
    job2, _ = s.next_frame(1e9, DELAY_S, 2)
    assert job2 is not None
    s.apply({"camera": {"azimuth_deg": 70.0}})
    assert s.next_frame(1e9, DELAY_S, 2)[0] is None  # two in flight: wait for an ack
    s.ack(job1.frame_id)
    job3, _ = s.next_frame(1e9, DELAY_S, 2)
    assert job3.state.camera.azimuth_deg == 70.0


def test_still_follows_the_last_input():
    s = streaming_session()
    s.ack(s.next_frame(1.0, DELAY_S, 2)[0].frame_id)  # the session's first frame (a still)
    s.apply({"exposure_ev": 1.0})  # a change while not interacting (a click, a typed value)
    t = s.last_input
    job, _ = s.next_frame(t + 0.001, DELAY_S, 2)  # the change itself: interactive at once
    assert job.tier == "interactive"
    none, due = s.next_frame(t + 0.01, DELAY_S, 2)
    assert none is None and due == pytest.approx(t + DELAY_S)
    job, _ = s.next_frame(t + DELAY_S + 0.001, DELAY_S, 2)
    assert job.tier == "still"
    assert s.next_frame(t + 10.0, DELAY_S, 2)[0] is None


def test_pointer_up_starts_the_still_at_once():
    """The end of an interaction (interacting true -> false) makes the still the next frame: no
    interactive frame of the final state and no still delay before it (issue 16, up->still)."""
    s = streaming_session()
    s.apply({"camera": {"azimuth_deg": 10.0}, "interacting": True})
    t = s.last_input
    job, _ = s.next_frame(t + 0.01, DELAY_S, 2)
    assert job.tier == "interactive"
    s.ack(job.frame_id)
    assert s.next_frame(t + 5.0, DELAY_S, 2) == (None, None)  # still interacting: no still frame
    # the pointer's last move and the release in one message (the page sends once a frame)
    s.apply({"camera": {"azimuth_deg": 11.0}, "interacting": False})
    t = s.last_input
    job, _ = s.next_frame(t + 0.001, DELAY_S, 2)  # well inside the still delay
    assert job.tier == "still" and job.state.camera.azimuth_deg == 11.0 and not job.state.interacting
    s.ack(job.frame_id)
    assert s.next_frame(t + 10.0, DELAY_S, 2)[0] is None  # and nothing after it
    # a press and release without a move: the interactive frame of the press, then the still
    s.apply({"interacting": True})
    s.ack(s.next_frame(t + 11.0, DELAY_S, 2)[0].frame_id)
    s.apply({"interacting": False})
    job, _ = s.next_frame(s.last_input + 0.001, DELAY_S, 2)
    assert job.tier == "still"


def test_a_release_waits_for_the_frames_in_flight():
    s = streaming_session()
    s.apply({"camera": {"azimuth_deg": 10.0}, "interacting": True})
    first, _ = s.next_frame(s.last_input, DELAY_S, 2)
    s.apply({"camera": {"azimuth_deg": 12.0}})
    second, _ = s.next_frame(s.last_input, DELAY_S, 2)
    s.apply({"interacting": False})
    assert s.next_frame(s.last_input + 0.001, DELAY_S, 2)[0] is None  # two in flight: the cap holds
    s.ack(first.frame_id)
    assert s.next_frame(s.last_input + 0.002, DELAY_S, 2)[0].tier == "still"


def test_a_new_interaction_cancels_the_release():
    s = streaming_session()
    s.apply({"interacting": True})
    s.ack(s.next_frame(s.last_input, DELAY_S, 2)[0].frame_id)
    s.apply({"interacting": False})
    s.apply({"camera": {"azimuth_deg": 30.0}, "interacting": True})  # grabbed again before any frame
    job, _ = s.next_frame(s.last_input + 0.001, DELAY_S, 2)
    assert job.tier == "interactive"


def test_pinned_quality():
    s = streaming_session()
    s.apply({"quality": "interactive"})
    job, _ = s.next_frame(1e9, DELAY_S, 2)
    assert job.tier == "interactive"
    assert s.next_frame(2e9, DELAY_S, 2)[0] is None


def test_ack_of_unsent_frame_is_refused():
    s = streaming_session()
    with pytest.raises(StateError) as err:
        s.ack(5)
    assert err.value.errors[0][0] == "frame_id"


def test_session_limit_and_idle_expiry():
    m = SessionManager(max_sessions=2, idle_timeout_s=10.0)
    a = m.create(SceneState())
    m.create(SceneState())
    with pytest.raises(SessionLimitError, match="max_sessions"):
        m.create(SceneState())
    a.attach(Sink())
    expired = m.expire(now=a.last_active + 60.0)
    assert [s.id for s in expired] != [a.id] and len(expired) == 1  # the streaming one stays
    assert m.get(a.id) is a


def test_still_yields_to_interactive_until_it_has_waited():
    s = streaming_session()
    s.apply({"exposure_ev": 1.0})
    t = s.last_input
    s.ack(s.next_frame(t, DELAY_S, 2)[0].frame_id)  # the interactive answer to the change
    # a still that just fell due steps aside in the first pass (other sessions' drags go first)...
    assert s.next_frame(t + DELAY_S + 0.1, DELAY_S, 2, defer_still_s=0.5)[0] is None
    # ...the second pass serves it...
    assert s.next_frame(t + DELAY_S + 0.1, DELAY_S, 2, defer_still_s=0.0)[0].tier == "still"
    s.apply({"exposure_ev": 2.0})
    t = s.last_input
    s.ack(s.next_frame(t, DELAY_S, 2)[0].frame_id)
    # ...and one that has waited long enough is served even in the first pass
    assert s.next_frame(t + DELAY_S + 0.6, DELAY_S, 2, defer_still_s=0.5)[0].tier == "still"
