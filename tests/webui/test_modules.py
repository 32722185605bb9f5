"""The page's modules in the browser, against the server's own definitions: the frame header
the page parses is the one server/stream/frames.py packs; the share link round-trips; the state
the page produces stays inside SceneState's ranges."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from server.presets import CAMERA_PRESETS, LIGHT_PRESETS
from server.scene import SceneState, field_ranges
from server.stream.frames import FLAG_PENDING, FrameHeader, encode_jpeg, pack_frame
from tests.webui.harness import MAX_FRAME_PIXELS

pytestmark = pytest.mark.browser


@pytest.fixture()
def module_page(page, live_server):
    page.goto(live_server.url + "/")
    page.wait_for_function("window.clearcoat !== undefined")
    return page


def test_frame_header_matches_the_servers_packing(module_page):
    rgb = np.zeros((6, 10, 3), dtype=np.uint8)
    rgb[..., 0] = 200
    jpeg = encode_jpeg(rgb, 90)
    header = FrameHeader(quality=1, frame_id=77, state_version=12, client_seq=34, width=10, height=6,
                         render_ms=8.5, encode_ms=1.25, server_time_ms=1.7e12, jpeg_bytes=0)  # fmt: skip
    message = base64.b64encode(pack_frame(header, jpeg)).decode()
    parsed = module_page.evaluate(
        """async (b64) => {
             const { parseFrame } = await import('/js/frame.js');
             const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
             const { header, jpeg } = parseFrame(bytes.buffer);
             const bmp = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
             return { header, jpegLength: jpeg.length, size: [bmp.width, bmp.height] };
           }""",
        message,
    )
    h = parsed["header"]
    assert (h["frame_id"], h["state_version"], h["client_seq"], h["width"], h["height"]) == (77, 12, 34, 10, 6)
    assert h["tier"] == "still" and h["render_ms"] == pytest.approx(8.5) and h["encode_ms"] == pytest.approx(1.25)
    assert h["server_time_ms"] == pytest.approx(1.7e12)
    assert parsed["jpegLength"] == len(jpeg) and parsed["size"] == [10, 6]


def test_parse_frame_refuses_a_truncated_message(module_page):
    jpeg = encode_jpeg(np.zeros((4, 4, 3), dtype=np.uint8), 80)
    message = pack_frame(FrameHeader(0, 1, 1, 1, 4, 4, 1.0, 1.0, 0.0, 0), jpeg)[:-10]
    error = module_page.evaluate(
        """async (b64) => {
             const { parseFrame } = await import('/js/frame.js');
             try { parseFrame(Uint8Array.from(atob(b64), (c) => c.charCodeAt(0)).buffer); return null; }
             catch (e) { return e.message; }
           }""",
        base64.b64encode(message).decode(),
    )
    assert error and "JPEG bytes" in error


def test_share_link_round_trips_and_sanitises(module_page):
    result = module_page.evaluate(
        """async () => {
             const s = await import('/js/state.js');
             const st = s.defaultState();
             st.paints = ['a', 'b']; st.layout = { kind: 'wipe', divider: 0.25 };
             st.camera.azimuth_deg = 123.456; st.lights = [{ azimuth_deg: 10, elevation_deg: 20, irradiance: 0.5, cct_K: 3200 }];
             st.stage = { kind: 'studio', floor_roughness: 0.55 };
             const back = s.decodeHash(s.encodeHash(st));
             const wild = s.sanitize({ paints: ['v', 'w', 'x', 'y', 'z'], layout: { kind: 'grid' },
                                      camera: { elevation_deg: 500, fov_deg: -3, distance_m: NaN },
                                      exposure_ev: 99, lights: [{ cct_K: 100, irradiance: -1 }],
                                      stage: { kind: 'disco', floor_roughness: 7 } });
             return { back, wild, garbage: s.decodeHash('#s=%%%') };
           }"""
    )
    back = result["back"]
    assert back["paints"] == ["a", "b"] and back["layout"] == {"kind": "wipe", "divider": 0.25}
    assert back["camera"]["azimuth_deg"] == pytest.approx(123.456)
    assert back["lights"][0]["cct_K"] == 3200
    assert back["stage"] == {"kind": "studio", "floor_roughness": 0.55}
    assert result["garbage"] is None
    wild = result["wild"]
    # a grid shows at most four paints: the page keeps the first four
    assert wild["paints"] == ["v", "w", "x", "y"] and wild["layout"]["kind"] == "grid"
    # whatever a link holds, the page's state validates as a SceneState
    SceneState.model_validate({k: v for k, v in wild.items() if k != "interacting"} | {"interacting": False})
    assert json.dumps(wild["camera"]["elevation_deg"]) == "89.9" and wild["exposure_ev"] == 10
    # an unknown stage kind takes the default, the roughness its range's end
    assert wild["stage"] == {"kind": "environment", "floor_roughness": 1}


def test_camera_arithmetic(module_page):
    r = module_page.evaluate(
        """async () => {
             const c = await import('/js/camera.js');
             const cam = { azimuth_deg: 0, elevation_deg: 0, distance_m: 5, target_m: [0, 0.6, 0], fov_deg: 40 };
             return { o: c.orbit(cam, 190, 100), z: c.zoom(cam, 1e-6), p: c.pan(cam, 100, 0, 500) };
           }"""
    )
    # azimuth wraps into [-180, 180); elevation stops below the pole; zoom stops at the near limit
    assert r["o"]["azimuth_deg"] == pytest.approx(-170.0) and r["o"]["elevation_deg"] == 89
    assert r["z"]["distance_m"] == pytest.approx(0.05)
    # viewed from the front (+Z), dragging right moves the target toward -X by the pixel's size
    # at the target: 100 px of a 500 px view spanning 2 * 5 * tan(20 deg) m
    expected = 100 * 2 * 5 * np.tan(np.radians(20)) / 500
    assert r["p"]["target_m"][0] == pytest.approx(-expected) and r["p"]["target_m"][2] == pytest.approx(0.0)


def test_the_page_takes_defaults_limits_and_presets_from_the_server(module_page):
    """One source: the page's defaults, limits and presets are the server's (GET /api/config),
    the test server's max_frame_pixels setting included."""
    r = module_page.evaluate(
        """async () => {
             const c = await import('/js/config.js');
             const s = await import('/js/state.js');
             const cameras = [...document.querySelectorAll('[data-camera-preset]')].map((b) => b.dataset.cameraPreset);
             const lights = [...document.querySelectorAll('[data-light-preset]')].map((b) => b.dataset.lightPreset);
             return { state: s.defaultState(), limits: c.limits(), cameras, lights };
           }"""
    )
    assert r["cameras"] == list(CAMERA_PRESETS) and r["lights"] == list(LIGHT_PRESETS)
    defaults = SceneState().model_dump(mode="json")
    assert r["state"] == {k: defaults[k] for k in r["state"]} and set(r["state"]) >= {"paints", "camera", "lights"}
    assert r["limits"]["max_frame_pixels"] == MAX_FRAME_PIXELS
    assert {k: tuple(v) for k, v in r["limits"]["ranges"].items()} == field_ranges()


def test_a_camera_preset_button_sets_the_servers_preset(module_page):
    module_page.click('button[data-camera-preset="flake-closeup"]')
    camera = module_page.evaluate("window.clearcoat.store.get().camera")
    assert camera == CAMERA_PRESETS["flake-closeup"].camera.model_dump(mode="json")


def test_a_pending_frame_parses_as_pending(module_page):
    jpeg = encode_jpeg(np.zeros((4, 4, 3), dtype=np.uint8), 80)
    message = base64.b64encode(pack_frame(FrameHeader(1, 3, 2, 5, 4, 4, 1.0, 1.0, 0.0, 0, flags=FLAG_PENDING), jpeg)).decode()
    header = module_page.evaluate(
        """async (b64) => {
             const { parseFrame } = await import('/js/frame.js');
             return parseFrame(Uint8Array.from(atob(b64), (c) => c.charCodeAt(0)).buffer).header;
           }""",
        message,
    )
    assert header["pending"] is True and header["flags"] == FLAG_PENDING and header["tier"] == "still"


def test_the_still_badge_only_on_a_still_frame_of_the_present_state(module_page):
    cases = [
        {"tier": "still", "pending": False, "current": True},
        {"tier": "still", "pending": False, "current": False},
        {"tier": "still", "pending": True, "current": False},
        {"tier": "still", "pending": True, "current": True},
        {"tier": "interactive", "pending": False, "current": True},
        {"tier": "interactive", "pending": True, "current": False},
        {"tier": None, "pending": False, "current": False},
    ]
    kinds = module_page.evaluate(
        """async (cases) => { const { badgeFor } = await import('/js/hud.js');
                              return cases.map((c) => badgeFor(c).kind); }""",
        cases,
    )
    assert kinds == ["still", "updating", "loading", "loading", "moving", "loading", "none"]


def test_the_two_asset_upload_forms_come_from_one_template_with_their_ids_and_names(module_page):
    """The Car panel's and the environment's upload forms are built from one <template>
    (webui/js/assets.js): each keeps the ids, labels, file types and accessible names that
    test_manage.py, tools/screenshots.py and assistive technology rely on."""
    forms = module_page.evaluate(
        """() => ['mesh', 'env'].map((p) => {
             const file = document.getElementById(`${p}-file`);
             const slot = document.getElementById(`${p}-file-error`);
             const bar = document.getElementById(`${p}-progress`);
             return { form: file.form.id, label: [...file.labels].map((l) => l.textContent.trim()).join(''),
                      accept: file.accept, slot: [slot.dataset.errorFor, slot.getAttribute('role'), slot.hidden],
                      bar: [bar.hidden, bar.querySelector('progress').getAttribute('aria-label'),
                            bar.querySelector('.progress-text').getAttribute('aria-live')],
                      order: [...file.form.children].map((e) => e.id || e.tagName.toLowerCase()) };
           })"""
    )
    mesh, env = forms
    assert mesh["form"] == "mesh-form" and mesh["label"] == "Add a car: glTF / GLB, OBJ, PLY or STL"
    assert mesh["accept"] == ".glb,.gltf,.obj,.ply,.stl"
    assert env["form"] == "env-form" and env["label"] == "Add an environment: Radiance .hdr, equirectangular 2:1"
    assert env["accept"] == ".hdr"
    for f, name in ((mesh, "Mesh upload progress"), (env, "Environment upload progress")):
        assert f["slot"] == ["file", "alert", True] and f["bar"] == [True, name, "polite"]
    # the file field, its error slot and the bar first, then what the form has of its own
    assert mesh["order"] == ["label", "mesh-file-error", "mesh-progress", "mesh-options"]
    assert env["order"] == ["label", "env-file-error", "env-progress", "env-submit"]


def test_an_upload_is_offered_the_next_free_id(module_page):
    ids = module_page.evaluate(
        """async () => { const { freeId } = await import('/js/assets.js');
                         return [freeId('ToyCar.glb', new Set()), freeId('ToyCar.glb', new Set(['toycar'])),
                                 freeId('ToyCar.glb', new Set(['toycar', 'toycar-2'])), freeId('__.hdr', new Set()),
                                 freeId('My Studio (2k).hdr', new Set()), freeId(`${'a'.repeat(70)}.glb`, new Set(['a'.repeat(64)]))]; }"""
    )
    # ids are 1-64 of a-z, 0-9, '-', '_' (server/api/assets.py ASSET_ID); a suffixed one stays within 64
    assert ids == ["toycar", "toycar-2", "toycar-3", "upload", "my-studio-2k-", "a" * 60 + "-2"]


def test_the_end_of_an_interaction_is_sent_at_once(module_page):
    """A change with interacting true waits for the next animation frame (latest wins); the
    release (interacting true -> false) leaves in the same task, so the still starts sooner."""
    sent = module_page.evaluate(
        """async () => {
             const { stream, store } = window.clearcoat;
             await new Promise((r) => { const t = () => (stream.ws && stream.ws.readyState === 1 ? r() : setTimeout(t, 20)); t(); });
             const sends = []; const wsSend = stream.wsSend.bind(stream);
             stream.wsSend = (text) => { sends.push(JSON.parse(text)); wsSend(text); };
             store.update({ interacting: true });
             const during = sends.length;  // queued for the animation frame
             await new Promise((r) => requestAnimationFrame(() => setTimeout(r, 0)));
             const afterFrame = sends.length;
             store.update({ interacting: false });
             const atOnce = sends.length;
             stream.wsSend = wsSend;
             return { during, afterFrame, atOnce, last: sends[sends.length - 1].state.interacting };
           }"""
    )
    assert sent == {"during": 0, "afterFrame": 1, "atOnce": 2, "last": False}
