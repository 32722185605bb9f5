"""Latency hidden by reprojection (webui/js/reproject.js, issue 16 item 4), in the browser: the
depth block the server packs is the one the page decodes; with the mode off the page draws what
it drew before, bit for bit; the page's WebGL path redraws a frame for a camera one display frame
on close to the true frame of that camera; a drag is redrawn at display rate and still frames
carry no depth."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from server.paint.colorimetry import image_delta_E
from server.stream.frames import DEPTH_BACKGROUND, DepthBlock, FrameHeader, encode_jpeg, pack_frame
from tests.webui.harness import wait_still

pytestmark = pytest.mark.browser

#: Installed before the page's frames matter: the last binary frame message and, per frame, its
#: flags (bit 1: depth) and tier.
RECORD = """() => {
  const s = window.clearcoat.stream; const on = s.onBinary.bind(s);
  window.__frames = [];
  s.onBinary = (buf) => {
    window.__last = buf;
    const dv = new DataView(buf);
    window.__frames.push({ flags: dv.getUint8(7), quality: dv.getUint8(6) });
    return on(buf);
  };
}"""

#: The last frame message's JPEG decoded and drawn as the page's 2D path would, against the
#: #frame canvas: true when every byte of both images is equal.
SAME_AS_DECODED = """async () => {
  const { parseFrame } = await import('/js/frame.js');
  const { jpeg } = parseFrame(window.__last);
  const bmp = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
  const c = document.createElement('canvas'); c.width = bmp.width; c.height = bmp.height;
  const ctx = c.getContext('2d', { alpha: false }); ctx.drawImage(bmp, 0, 0);
  const frame = document.getElementById('frame');
  const a = ctx.getImageData(0, 0, c.width, c.height).data;
  const b = frame.getContext('2d').getImageData(0, 0, frame.width, frame.height).data;
  return a.length === b.length && a.every((v, i) => v === b[i]);
}"""


@pytest.fixture()
def module_page(page, live_server):
    page.goto(live_server.url + "/?reproject=0")
    page.wait_for_function("window.clearcoat !== undefined")
    return page


def _open(page, url: str, query: str) -> None:
    page.goto(f"{url}/?{query}")
    page.wait_for_function("window.clearcoat !== undefined && window.clearcoat.stream !== undefined")
    page.evaluate(RECORD)
    wait_still(page)


def _drag(page, steps: int = 12, dx: float = 6.0) -> None:
    box = page.locator("#frame").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.down()
    for i in range(1, steps + 1):
        page.mouse.move(cx + dx * i, cy)
        page.wait_for_timeout(16)


def test_depth_in_the_frame_header_is_decoded_by_the_page(module_page):
    rng = np.random.default_rng(7)
    codes = rng.integers(0, 65535, size=(9, 16), dtype=np.uint16)
    codes[:2, :3] = DEPTH_BACKGROUND
    view = np.array([[0.8, 0.0, -0.6, 0.1], [0.0, 1.0, 0.0, -0.4], [0.6, 0.0, 0.8, -5.0], [0, 0, 0, 1.0]])
    projection = np.array([[1.78, 0, 0, 0], [0, 3.17, 0, 0], [0, 0, -1.16, -1.64], [0, 0, -1.0, 0]])
    block = DepthBlock(16, 9, 4, 64, 36, 2.5, 6.25, view, projection, codes)
    jpeg = encode_jpeg(np.zeros((36, 64, 3), np.uint8), 70)
    message = pack_frame(FrameHeader(0, 3, 2, 9, 64, 36, 1.0, 1.0, 0.0, 0), jpeg, block)
    got = module_page.evaluate(
        """async (b64) => {
             const { parseFrame } = await import('/js/frame.js');
             const { parseDepth, inflateDepth } = await import('/js/reproject.js');
             const buf = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0)).buffer;
             const { header, jpeg, depth } = parseFrame(buf);
             const b = parseDepth(buf, depth);
             const codes = await inflateDepth(b);
             return { flags: header.flags, jpeg: jpeg.length, stride: b.stride, size: [b.width, b.height],
                      frame: [b.frameWidth, b.frameHeight], z: [b.zMin, b.zMax], view: Array.from(b.view),
                      projection: Array.from(b.projection), codes: Array.from(codes) };
           }""",
        base64.b64encode(message).decode(),
    )
    assert got["flags"] == 2 and got["jpeg"] == len(jpeg)
    assert (got["stride"], got["size"], got["frame"]) == (4, [16, 9], [64, 36])
    assert got["z"] == pytest.approx([2.5, 6.25])
    np.testing.assert_allclose(np.reshape(got["view"], (4, 4)).T, view, atol=1e-6)  # column-major in the page
    np.testing.assert_allclose(np.reshape(got["projection"], (4, 4)).T, projection, atol=1e-6)
    np.testing.assert_array_equal(np.reshape(got["codes"], (9, 16)), codes)


def test_the_pages_view_matrix_is_the_servers(module_page):
    from server.plan.camera import look_at
    from server.scene import Camera

    camera = Camera(azimuth_deg=-123.0, elevation_deg=27.0, distance_m=3.3, target_m=(0.2, 0.5, -0.1))
    got = module_page.evaluate(
        "async (c) => Array.from((await import('/js/reproject.js')).viewMatrix(c))", camera.model_dump()
    )
    np.testing.assert_allclose(np.reshape(got, (4, 4)).T, look_at(camera.eye(), camera.target_m), atol=1e-6)


def test_reprojection_off_draws_what_the_page_drew_before_bit_for_bit(page, live_server):
    _open(page, live_server.url, "reproject=0")
    assert page.evaluate("document.body.dataset.reproject") == "false"
    assert page.locator("#reproject").count() == 0  # no overlay: nothing drawn but the frame canvas
    assert "depth=1" not in page.evaluate("window.clearcoat.stream.ws.url")
    _drag(page)
    page.mouse.up()
    wait_still(page)
    frames = page.evaluate("window.__frames")
    assert len(frames) >= 2 and all(f["flags"] & 2 == 0 for f in frames)  # the server sent no depth
    assert page.evaluate(SAME_AS_DECODED)  # the canvas is the last frame's JPEG, byte for byte


def photons_reprojected(page) -> bool:
    """Whether an input reached the screen through a redraw (the page's input-to-photon clock)."""
    return any(p["how"] == "reprojected" for p in page.evaluate("window.clearcoat.photons.samples"))


def test_a_drag_is_reprojected_until_its_frame_comes_and_stills_carry_no_depth(page, live_server):
    _open(page, live_server.url, "reproject=1")
    assert page.evaluate("document.body.dataset.reproject") == "true"
    assert "depth=1" in page.evaluate("window.clearcoat.stream.ws.url")
    _drag(page, steps=40)
    page.wait_for_function("Number(document.body.dataset.reprojected) > 0")
    visible_while_dragging = page.evaluate("!document.getElementById('reproject').hidden")
    page.mouse.up()
    wait_still(page)
    page.wait_for_function("document.getElementById('reproject').hidden")  # the true frame is on screen again
    frames = page.evaluate("window.__frames")
    interactive = [f for f in frames if f["quality"] == 0]
    stills = [f for f in frames if f["quality"] == 1]
    assert interactive and all(f["flags"] & 2 for f in interactive)
    assert stills and all(f["flags"] & 2 == 0 for f in stills)
    # redraws happened while dragging (waited for above) and the overlay was up then or the redraws
    # outnumber the frames; how many of each depends on the machine's speed (a quiet machine's
    # server sent 41 frames against the page's 39 redraws, a loaded one far fewer), so no ratio
    reprojected = int(page.evaluate("document.body.dataset.reprojected"))
    assert reprojected > 0 and (visible_while_dragging or reprojected > len(interactive) or photons_reprojected(page))
    assert page.evaluate(SAME_AS_DECODED)  # under the overlay the 2D path is the one of before
    assert photons_reprojected(page)


def test_the_toggle_switches_reprojection_off_and_on(page, live_server):
    page.goto(f"{live_server.url}/?reproject=1")
    page.wait_for_function("document.body.dataset.reproject === 'true' && Number(document.body.dataset.frames) > 0")
    page.click("#toggle-reproject")
    page.wait_for_function("document.body.dataset.reproject === 'false'")
    page.wait_for_function("window.clearcoat.stream.ws && !window.clearcoat.stream.ws.url.includes('depth=1')")
    assert page.get_attribute("#toggle-reproject", "aria-pressed") == "false"
    assert page.evaluate("localStorage.getItem('clearcoat.reproject')") == "0"


def test_the_pages_reprojection_of_a_small_step_matches_the_true_frame(module_page, renderer):
    from server.bench.reproject import DISPLAY_HZ, DRAG_DEG_PER_S, frame_message, orbited, reproject_in_page
    from server.scene import SceneState

    state = SceneState.model_validate({"interacting": True, "viewport": {"width_px": 1280, "height_px": 720}})
    message, rgb = frame_message(renderer, state)
    # the same camera: the frame comes back (measured: ΔE00 mean 1.37, the JPEG and the resampling)
    same, _ = reproject_in_page(module_page, message, state.camera.model_dump(), state.camera.distance_m)
    assert image_delta_E(same, rgb).mean < 3.0
    # one display frame of a typical drag (1.5 deg): measured mean 2.39, p95 6.05; the stale frame
    # a page without reprojection shows meanwhile: mean 3.87, p95 17.9
    later = orbited(state, DRAG_DEG_PER_S / DISPLAY_HZ)
    true = renderer.render(later, "interactive")
    warped, info = reproject_in_page(module_page, message, later.camera.model_dump(), state.camera.distance_m)
    assert info["stride"] == 4 and warped.shape == true.shape
    error, stale = image_delta_E(warped, true), image_delta_E(rgb, true)
    assert error.mean < 5.0 and error.p95 < 15.0
    assert error.mean < 0.8 * stale.mean and error.p95 < 0.6 * stale.p95


def test_a_browser_that_draws_webgl_in_software_starts_with_reprojection_off(page, live_server):
    # headless Chromium with --disable-gpu draws WebGL with SwiftShader: there the redraws cost the
    # page more than they hide (measured, quiet 2-core machine: 13-16 pointer events a second with
    # reprojection on against 35-39 off; reproject.js softwareWebGL)
    page.goto(live_server.url + "/")
    page.wait_for_function("window.clearcoat !== undefined && Number(document.body.dataset.frames) > 0")
    assert page.evaluate("document.body.dataset.webglSoftware") == "true"
    assert page.evaluate("document.body.dataset.reproject") == "false"
    assert "depth=1" not in page.evaluate("window.clearcoat.stream.ws.url")
    assert "software" in page.get_attribute("#toggle-reproject", "title")
    page.click("#toggle-reproject")  # the user's choice still wins, and is kept
    page.wait_for_function("document.body.dataset.reproject === 'true'")
    assert page.evaluate("localStorage.getItem('clearcoat.reproject')") == "1"
    page.reload()
    page.wait_for_function("window.clearcoat !== undefined && document.body.dataset.reproject === 'true'")
