"""The frame websocket against a real uvicorn on a free port, with the ``websockets`` client.

Frames are 160 x 120 (the interactive tier half that) so llvmpipe renders them in milliseconds.
"""

from __future__ import annotations

import asyncio
import io
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import numpy as np
import pytest
import websockets
from PIL import Image

from server.paint import colorimetry
from server.stream.frames import FLAG_PENDING
from tests.api.conftest import (FRAME_H, FRAME_W, decode, next_frame, paint_json, painted_mean, session_headers,
                                small_state, solid_paint)


def block_means(image: np.ndarray, k: int = 4) -> np.ndarray:
    h, w = image.shape[0] // k * k, image.shape[1] // k * k
    return image[:h, :w].reshape(h // k, k, w // k, k, 3).mean(axis=(1, 3)) / 255.0


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 240))


class StreamUrl(str):
    """A session's stream URL that also carries its token (``headers``) for the connection."""

    headers: dict


def create_session(live, **extra) -> tuple[str, StreamUrl]:
    r = httpx.post(f"{live.http}/api/sessions", json=small_state(**extra))
    assert r.status_code == 201, r.text
    url = StreamUrl(live.ws + r.json()["stream_url"])
    url.headers = session_headers(r.json())
    return r.json()["id"], url


def connect(url: StreamUrl, **options):
    """``websockets.connect`` with the session's token."""
    return websockets.connect(url, additional_headers=url.headers, **options)


async def drain_frames(ws, quiet_s: float):
    """Every frame (header, image) that arrives until none came for ``quiet_s``; texts alongside."""
    frames, texts = [], []
    while True:
        try:
            message = await asyncio.wait_for(ws.recv(), quiet_s)
        except asyncio.TimeoutError:
            return frames, texts
        if isinstance(message, bytes):
            frames.append(decode(message))
        else:
            texts.append(json.loads(message))


def test_first_frame_is_a_jpeg_of_the_viewport(live):
    _, url = create_session(live)

    async def go():
        async with connect(url) as ws:  # the client offers permessage-deflate...
            hello = json.loads(await ws.recv())
            assert hello["type"] == "hello" and hello["max_frames_in_flight"] == 2
            header, image, _ = await next_frame(ws)
            assert header.quality == 1 and (header.width, header.height) == (FRAME_W, FRAME_H)
            assert image.shape == (FRAME_H, FRAME_W, 3) and header.render_ms > 0 and header.encode_ms > 0
            assert ws.request.headers.get("sec-websocket-extensions", "").startswith("permessage-deflate")
            assert ws.response.headers.get("sec-websocket-extensions") is None  # ...and the server declines it

    run(go())


def test_paint_change_changes_colour_the_right_way(live):
    _, url = create_session(live)

    async def go():
        async with connect(url, compression=None) as ws:
            header, red, _ = await next_frame(ws)
            await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
            await ws.send(json.dumps({"type": "state", "state": {"paints": ["test-blue"]}, "seq": 1}))
            while True:  # skip to the still frame of the new state (not the stand-in while it bakes)
                header, blue, _ = await next_frame(ws)
                await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
                if header.client_seq == 1 and header.quality == 1 and not header.flags & FLAG_PENDING:
                    break
            r, g, b = painted_mean(red)
            assert r > g + 30 and r > b + 30, (r, g, b)
            r, g, b = painted_mean(blue)
            assert b > r + 30 and b > g + 10, (r, g, b)

    run(go())


def test_client_that_never_acks_gets_at_most_two_frames(live):
    _, url = create_session(live, interacting=True)

    async def go():
        async with connect(url, compression=None) as ws:
            first, _, _ = await next_frame(ws, timeout_s=60)  # not acknowledged
            for i in range(30):
                await ws.send(json.dumps({"type": "state", "state": {"camera": {"azimuth_deg": 30.0 + i}}, "seq": i}))
                await asyncio.sleep(0.01)
            frames, _ = await drain_frames(ws, quiet_s=2.0)
            frames = [(first, None), *frames]
            assert len(frames) == 2  # the first, then one more for the changes, then nothing
            await ws.send(json.dumps({"type": "ack", "frame_id": frames[-1][0].frame_id}))
            await ws.send(json.dumps({"type": "state", "state": {"camera": {"azimuth_deg": 100.0}}, "seq": 30}))
            more, _ = await drain_frames(ws, quiet_s=1.5)
            assert more and more[-1][0].client_seq == 30  # released by the ack: the latest state follows

    run(go())


def test_rapid_updates_coalesce_and_last_frame_shows_last_state(live):
    sid, url = create_session(live)

    async def go():
        async with connect(url, compression=None) as ws:
            header, _, _ = await next_frame(ws)
            await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
            frames = []
            for i in range(1, 101):  # as fast as the socket takes them
                state = {"camera": {"azimuth_deg": 30.0 + 1.5 * i}, "interacting": i != 100}
                await ws.send(json.dumps({"type": "state", "state": state, "seq": i}))
            while not frames or frames[-1][0].quality != 1 or frames[-1][0].client_seq != 100:
                header, image, _ = await next_frame(ws)
                frames.append((header, image))
                await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
            return frames

    frames = run(go())
    assert len(frames) < 50, f"{len(frames)} frames for 100 updates: not coalesced"
    header, still = frames[-1]
    assert header.client_seq == 100 and header.quality == 1
    auth = url.headers
    state = httpx.get(f"{live.http}/api/sessions/{sid}", headers=auth).json()
    assert state["state"]["camera"]["azimuth_deg"] == pytest.approx(180.0) and state["version"] == header.state_version
    # the snapshot of that state is the same picture as the still frame (JPEG q95 against PNG)
    png = httpx.get(f"{live.http}/api/sessions/{sid}/snapshot.png", headers=auth, timeout=60).content
    snapshot = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert snapshot.shape == still.shape
    # compared as 4 x 4 local means: JPEG 4:2:0 rings at hard colour edges, the picture does not
    stats = colorimetry.image_delta_E(block_means(snapshot), block_means(still))
    assert stats.mean < 1.0 and stats.p95 < 3.0, stats
    other = httpx.patch(f"{live.http}/api/sessions/{sid}", json={"camera": {"azimuth_deg": 90.0}}, headers=auth)
    assert other.status_code == 200
    png = httpx.get(f"{live.http}/api/sessions/{sid}/snapshot.png", headers=auth, timeout=60).content
    moved = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert colorimetry.image_delta_E(block_means(moved), block_means(still)).mean > 2 * stats.mean + 0.5


def test_bad_messages_get_errors_and_the_stream_goes_on(live):
    _, url = create_session(live)
    cases = [
        ("not json", "(message)"),
        (json.dumps([1, 2]), "(message)"),
        (json.dumps({"type": "wiggle"}), "type"),
        (json.dumps({"type": "state", "state": {"camera": {"fov_deg": 900}}}), "state.camera.fov_deg"),
        ('{"type": "state", "state": {"exposure_ev": NaN}}', "(message)"),
        (json.dumps({"type": "state", "state": {"paints": ["nope"]}}), "state.paints[0]"),
        (json.dumps({"type": "state", "state": "red"}), "state"),
        (json.dumps({"type": "state", "state": {}, "seq": -1}), "seq"),
        (json.dumps({"type": "ack", "frame_id": "x"}), "frame_id"),
        (json.dumps({"type": "ack", "frame_id": 10**6}), "frame_id"),
        ("x" * 300_000, "(message)"),
    ]

    async def go():
        async with connect(url, compression=None, max_size=None) as ws:
            header, _, _ = await next_frame(ws)
            for text, field in cases:
                await ws.send(text)
                reply = json.loads(await asyncio.wait_for(ws.recv(), 10))
                assert reply["type"] == "error" and reply["field"] == field and reply["reason"], (text[:60], reply)
            await ws.send(b"\x00binary")
            assert json.loads(await ws.recv())["field"] == "(message)"
            await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
            await ws.send(json.dumps({"type": "state", "state": {"camera": {"azimuth_deg": 90.0}}, "seq": 5}))
            header, _, _ = await next_frame(ws)
            assert header.client_seq == 5

    run(go())
    assert httpx.get(f"{live.http}/healthz").json()["status"] == "ok"


def test_flood_is_rate_limited_and_costs_others_nothing(live):
    _, flood_url = create_session(live)
    _, calm_url = create_session(live)
    limit = live.server.config.app.state.services.settings.state_messages_per_s

    async def go():
        async with connect(flood_url, compression=None) as flood, connect(calm_url, compression=None) as calm:
            for i in range(int(3 * limit)):
                await flood.send(json.dumps({"type": "state", "state": {"camera": {"azimuth_deg": float(i)}}}))
            _, texts = await drain_frames(flood, quiet_s=0.5)
            errors = [t for t in texts if t["type"] == "error"]
            assert errors and "per second" in errors[0]["reason"] and len(errors) <= 3
            header, image, _ = await next_frame(calm, timeout_s=30)  # the other session still gets its frame
            assert image.shape == (FRAME_H, FRAME_W, 3)

    run(go())
    assert 'clearcoat_rejected_messages_total{reason="rate"}' in httpx.get(f"{live.http}/metrics").text


def test_disconnect_mid_frame_leaves_server_serving(live):
    _, url = create_session(live)
    _, url2 = create_session(live)

    async def go():
        for _ in range(3):
            ws = await connect(url, compression=None)
            await ws.send(json.dumps({"type": "state", "state": {"camera": {"azimuth_deg": 50.0}}}))
            await ws.close()  # before its frame arrives
        async with connect(url2, compression=None) as ws:
            header, _, _ = await next_frame(ws)
            assert header.frame_id == 1

    run(go())


def test_unknown_session_is_refused_on_the_socket(live):
    async def go():
        async with websockets.connect(f"{live.ws}/api/sessions/nope/stream") as ws:
            reply = json.loads(await ws.recv())
            assert reply["type"] == "error" and reply["field"] == "session_id"
            with pytest.raises(websockets.ConnectionClosed) as closed:
                await ws.recv()
            assert closed.value.rcvd.code == 4404

    run(go())


def test_ten_concurrent_posts_all_land(live):
    paints = [paint_json(solid_paint(f"conc-{i}", (30.0 + 3 * i, 5.0, -5.0))) for i in range(10)]
    with ThreadPoolExecutor(10) as pool:
        codes = list(pool.map(lambda p: httpx.post(f"{live.http}/api/paints", json=p, timeout=30).status_code, paints))
    assert codes == [201] * 10
    listing = httpx.get(f"{live.http}/api/paints", params={"q": "conc-", "limit": 50}).json()
    assert listing["count"] == 10


def test_editing_a_shown_paint_sends_a_new_frame(live):
    paint = solid_paint("edit-me", (45.0, 55.0, 35.0))  # a red
    assert httpx.post(f"{live.http}/api/paints", json=paint_json(paint)).status_code == 201
    _, url = create_session(live, paints=["edit-me"])

    async def go():
        async with connect(url, compression=None) as ws:
            header, before, _ = await next_frame(ws)
            await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
            green = paint_json(solid_paint("edit-me", (55.0, -50.0, 30.0)))
            assert httpx.put(f"{live.http}/api/paints/edit-me", json=green).status_code == 200
            while True:
                header, after, _ = await next_frame(ws)
                await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
                if header.quality == 1:
                    break
            r, g, b = painted_mean(after)
            assert g > r + 20, (r, g, b)

    run(go())


def test_the_interactive_scale_setting_reaches_the_render_process(tmp_path):
    """``Settings.interactive_scale`` is the one owner of the scale: the render process plans with
    it (no devicePixelRatio rewrite on the way)."""
    from server.api.app import create_app
    from tests.api.conftest import BUILTINS, LiveServer, make_settings

    app = create_app(make_settings(tmp_path, interactive_scale=0.25), builtin_paints=BUILTINS)
    with LiveServer(app) as server:
        r = httpx.post(f"{server.http}/api/sessions", json=small_state(quality="interactive"))
        assert r.status_code == 201, r.text

        async def go():
            async with websockets.connect(server.ws + r.json()["stream_url"], compression=None,
                                          additional_headers=session_headers(r.json())) as ws:
                header, image, _ = await next_frame(ws)
                assert header.quality == 0 and image.shape == (FRAME_H // 4, FRAME_W // 4, 3)
                assert (header.width, header.height) == (FRAME_W // 4, FRAME_H // 4)

        run(go())


def test_frame_message_frames_the_camera_on_the_mesh(live):
    """``{"type": "frame"}`` (the page's F key and Frame button): the camera, zoomed far out,
    comes back framed on the session's mesh (server/view/framing.py) in a ``framed`` message; a
    preset is framed for the mesh the session shows (the sphere: ~1.9 m, the car: ~4.2-5.4 m)."""
    from server.presets import CAMERA_PRESETS

    _, url = create_session(live, camera={"azimuth_deg": 35.0, "elevation_deg": 12.0, "distance_m": 30.0,
                                          "target_m": [2.0, 0.6, 0.0], "fov_deg": 35.0})

    async def state_reply(ws):
        while True:
            message = await asyncio.wait_for(ws.recv(), 60)
            if isinstance(message, str) and json.loads(message)["type"] in ("framed", "error"):
                return json.loads(message)

    async def go():
        async with connect(url, compression=None) as ws:
            await next_frame(ws)
            await ws.send(json.dumps({"type": "frame"}))
            reply = await state_reply(ws)
            camera = reply["camera"]  # the session shows the 1 m sphere: measured 1.93 m
            assert camera["azimuth_deg"] == 35.0 and 1.0 < camera["distance_m"] < 2.5, camera
            np.testing.assert_allclose(camera["target_m"], [0.0, 0.5, 0.0], atol=0.05)
            await ws.send(json.dumps({"type": "state", "state": {"mesh": "car"}}))
            await ws.send(json.dumps({"type": "frame", "preset": "side"}))
            reply = await state_reply(ws)
            camera = reply["camera"]  # the car's side preset is framed on the car already
            assert camera["azimuth_deg"] == 90.0, camera
            assert abs(camera["distance_m"] - CAMERA_PRESETS["side"].camera.distance_m) < 0.01, camera
            await ws.send(json.dumps({"type": "frame", "preset": "nope"}))
            assert (await state_reply(ws))["field"] == "preset"

    run(go())


def test_camera_inside_the_car_is_answered_with_the_stopped_distance(live):
    """The zoom stops at the body (server/view/framing.py): a camera asked 0.5 m from a target
    inside the car is answered with a ``stopped`` message holding the distance the planner moved
    it out to (the same view otherwise); that distance shows the same frame, and puts the eye
    outside the car (a ray on outward meets no surface). A camera outside gets no answer."""
    from server.geometry.builtin import resolve_mesh
    from server.view.framing import MeshSurface, view_direction

    inside = {"azimuth_deg": 20.0, "elevation_deg": 10.0, "distance_m": 0.5, "target_m": [0.0, 0.6, 0.0], "fov_deg": 35.0}
    _, url = create_session(live, mesh="car")

    async def reply(ws, seq, wait_s):
        """The 'stopped' answer to state ``seq`` (None if none came within ``wait_s`` of the
        state's still frame: the check runs beside the render) and that still frame."""
        stopped, image, deadline = None, None, None
        while stopped is None and (deadline is None or time.monotonic() < deadline):
            try:
                message = await asyncio.wait_for(ws.recv(), 60 if deadline is None else max(0.01, deadline - time.monotonic()))
            except asyncio.TimeoutError:
                break
            if isinstance(message, str):
                body = json.loads(message)
                assert body["type"] != "error", body
                if body["type"] == "stopped" and body["seq"] == seq:
                    stopped = body
                continue
            header, frame = decode(message)
            await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
            if header.client_seq == seq and header.quality == 1 and not header.flags & FLAG_PENDING:
                image, deadline = frame, time.monotonic() + wait_s
        while image is None:  # the answer came first: on to the still frame
            header, image, _ = await next_frame(ws, timeout_s=60)
            await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
            if header.client_seq != seq or header.quality != 1 or header.flags & FLAG_PENDING:
                image = None
        return stopped, image

    async def go():
        async with connect(url, compression=None) as ws:
            await next_frame(ws)
            await ws.send(json.dumps({"type": "state", "state": {"camera": inside}, "seq": 1}))
            stopped, asked = await reply(ws, 1, 30.0)
            assert stopped is not None
            camera = stopped["camera"]
            await ws.send(json.dumps({"type": "state", "state": {"camera": camera}, "seq": 2}))
            again, adopted = await reply(ws, 2, 2.0)
            await ws.send(json.dumps({"type": "state", "state": {"camera": dict(inside, distance_m=8.0)}, "seq": 3}))
            outside, _ = await reply(ws, 3, 2.0)
            return camera, asked, again, adopted, outside

    camera, asked, again, adopted, outside = run(go())
    assert {k: camera[k] for k in ("azimuth_deg", "elevation_deg", "target_m", "fov_deg")} == \
        {k: inside[k] for k in ("azimuth_deg", "elevation_deg", "target_m", "fov_deg")}
    # measured: the stop is 1.84 m out for this view (past the body side, plus 10 %)
    assert 1.0 < camera["distance_m"] < 4.0, camera
    assert again is None and outside is None  # at or beyond the stop: nothing to tell
    np.testing.assert_array_equal(asked, adopted)  # the page's adopted distance is the frame it saw
    car = resolve_mesh("car")
    direction = view_direction(camera["azimuth_deg"], camera["elevation_deg"])
    eye = np.asarray(camera["target_m"]) + camera["distance_m"] * direction
    assert MeshSurface(car.positions, car.indices).crossings(eye, direction).size == 0


def test_a_depth_stream_gets_depth_with_interactive_frames_only(live):
    """``?depth=1`` (the page's reprojection): interactive frames carry a depth block of their own
    size and camera; the still frame carries none; a stream without the flag never gets one."""
    from server.stream.frames import FLAG_DEPTH, frame_depth

    _, url = create_session(live, interacting=True)

    async def frames_of(stream_url: str, moves: int) -> list[bytes]:
        out = []
        async with connect(StreamUrlWith(stream_url, url.headers)) as ws:
            await ws.recv()  # hello
            for seq in range(1, moves + 1):
                camera = {"azimuth_deg": 30.0 + 5 * seq, "elevation_deg": 10.0, "distance_m": 2.2, "target_m": [0.0, 0.5, 0.0]}
                await ws.send(json.dumps({"type": "state", "seq": seq, "state": {"camera": camera, "interacting": True}}))
                message = await asyncio.wait_for(ws.recv(), 90)
                while not isinstance(message, bytes):
                    message = await asyncio.wait_for(ws.recv(), 90)
                out.append(message)
                await ws.send(json.dumps({"type": "ack", "frame_id": decode(message)[0].frame_id}))
            await ws.send(json.dumps({"type": "state", "seq": moves + 1, "state": {"interacting": False}}))
            while True:  # until the still frame
                message = await asyncio.wait_for(ws.recv(), 90)
                if isinstance(message, bytes):
                    out.append(message)
                    header = decode(message)[0]
                    await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
                    if header.quality == 1:
                        return out

    with_depth = run(frames_of(url + "?depth=1", 3))
    interactive = [m for m in with_depth if decode(m)[0].quality == 0]
    assert interactive and decode(with_depth[-1])[0].quality == 1
    for message in interactive:
        header, _ = decode(message)
        block = frame_depth(message)
        assert header.flags & FLAG_DEPTH and block is not None
        assert (block.frame_width, block.frame_height) == (header.width, header.height)
        assert 0.0 < np.isfinite(block.depth_m()).mean() < 1.0  # the sphere, and the background around it
        assert 0.5 < block.z_min_m < block.z_max_m < 2.2  # the sphere's near side, seen from 2.2 m
    assert frame_depth(with_depth[-1]) is None
    plain = run(frames_of(str(url), 2))
    assert all(frame_depth(m) is None for m in plain)


class StreamUrlWith(str):
    """A stream URL (with a query) and the session's token headers."""

    def __new__(cls, url: str, headers: dict):
        obj = super().__new__(cls, url)
        obj.headers = headers
        return obj


def test_camera_messages_start_no_thread_each(live, monkeypatch):
    """Each camera message runs its zoom-stop check on a kept thread: a thread started per message
    (as before) held the event loop in Thread.start, frames and input queued behind it."""
    from server.api import stream as stream_module

    started = []
    original = threading.Thread.start

    def counting_start(thread):
        if thread.name.startswith("zoom-stop"):
            started.append(thread.name)
        return original(thread)

    monkeypatch.setattr(threading.Thread, "start", counting_start)
    _, url = create_session(live, mesh="car")

    async def go():
        async with connect(url, compression=None) as ws:
            await next_frame(ws)
            for seq in range(1, 13):
                camera = {"azimuth_deg": float(seq), "elevation_deg": 12.0, "distance_m": 7.0, "target_m": [0.0, 0.6, 0.0],
                          "fov_deg": 35.0}  # fmt: skip
                await ws.send(json.dumps({"type": "state", "state": {"camera": camera}, "seq": seq}))
                await asyncio.sleep(0.25)  # each check done before the next message comes (a thread each, before)
            while True:
                header, _, _ = await next_frame(ws, timeout_s=60)
                await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
                if header.client_seq == 12:
                    return

    run(go())
    assert len(started) <= stream_module.ZOOM_STOP_THREADS, started
