"""``python -m server bench peer``: the peer skipped with its reason without trame, its frame counter, and (where a
trame side venv is at hand) a drag that reaches the peer."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from server.bench.page import CHROMIUM, CHROMIUM_ARGS
from server.bench.peer import PEER_APP, PEER_FRAMES, PEER_HOOK, drag, drag_series, peer_unavailable


def test_the_peer_is_skipped_with_a_reason_when_trame_is_absent(tmp_path):
    assert peer_unavailable(None) == "no --trame-python given"
    assert "does not exist" in (peer_unavailable(tmp_path / "python") or "")
    # the project's own Python has no trame (it must never be a requirement)
    reason = peer_unavailable(Path(sys.executable))
    assert reason is not None and "cannot import trame" in reason


def test_the_peer_app_imports_nothing_of_the_project():
    source = PEER_APP.read_text()
    assert "from server" not in source and "import server" not in source


# -- the peer's frame counter, in Chromium (no trame needed) -------------------------------------

#: A page that shows a new JPEG in an <img> at every pointer move with a button down, the way
#: vtk.js's remote view shows each image it receives (a blob URL as the image's source).
FAKE_PEER = """<!doctype html><html><body style="margin:0"><img id="view" style="width:320px;height:200px">
<script>
const jpegs = JPEGS.map((b64) => Uint8Array.from(atob(b64), (c) => c.charCodeAt(0)));
let k = 0;
window.addEventListener('pointermove', (e) => {
  if (!e.buttons) return;
  window.made = (window.made || 0) + 1;
  document.getElementById('view').src = URL.createObjectURL(new Blob([jpegs[k++ % jpegs.length]], { type: 'image/jpeg' }));
  URL.createObjectURL(new Blob(['not an image'], { type: 'text/plain' }));  // never counted
});
</script></body></html>"""


def _jpeg_b64(width: int, height: int) -> str:
    import base64
    import io

    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (width, height), (90, 120, 200)).save(out, "JPEG", quality=60)
    return base64.b64encode(out.getvalue()).decode()


@pytest.fixture()
def chromium_page():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if not Path(CHROMIUM).exists():
        pytest.skip(f"Chromium is not installed ({CHROMIUM})")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        context = browser.new_context(viewport={"width": 320, "height": 200})
        context.add_init_script(PEER_HOOK)
        yield context.new_page()
        browser.close()


@pytest.mark.browser
def test_the_peer_counter_counts_each_new_image_of_a_drag_with_its_pixel_size(chromium_page):
    page = chromium_page
    page.set_content(FAKE_PEER.replace("JPEGS", json.dumps([_jpeg_b64(164, 170), _jpeg_b64(164, 170)])))
    args = SimpleNamespace(warm_drags=0, drags=2, drag_s=0.2, hz=30.0)
    box = {"x": 0, "y": 0, "width": 320, "height": 200}
    drags = drag_series(page, box, PEER_FRAMES, args)
    # every image the page showed is counted, in the drag it came in, and the text blobs are not
    # (Chromium may coalesce pointer moves: the page makes an image per move it gets, 1-6 a drag)
    made = page.evaluate("() => window.made")
    assert all(d["frames"] >= 1 for d in drags)
    assert sum(d["frames"] for d in drags) == made == page.evaluate("() => window.__peer.frames.length")
    # the size is read from the JPEG's frame header after the blob is read: wait for it
    page.wait_for_function("() => window.__peer.frames.every((f) => f.w !== null)")
    sizes = {(f["w"], f["h"]) for f in page.evaluate(PEER_FRAMES)}
    assert sizes == {(164, 170)}


# -- the peer itself: only where a side venv with trame is at hand (never in CI) ----------------

TRAME_PYTHON = Path(os.environ.get("CLEARCOAT_TRAME_PYTHON", "/work/trame-venv/bin/python"))


@pytest.mark.browser
@pytest.mark.slow
def test_a_drag_turns_the_peers_camera_and_its_images_come_while_dragging(chromium_page, tmp_path):
    """The bench's drag reaches trame's remote view end to end (pointer events on its container,
    vtk.js's remote mouse RPCs, the image delivery's animation) and its counter sees the images:
    half-size ones (``interactive_ratio`` 0.5) while the button is down. At this small view the
    render is cheap enough that the old per-event render did not starve the loop; the test below
    pins that cause."""
    reason = peer_unavailable(TRAME_PYTHON)
    if reason:
        pytest.skip(f"no trame side venv: {reason}")
    from server.bench.peer import start_peer

    view = (320, 240)
    with start_peer(TRAME_PYTHON, tmp_path, view, interactive_ratio=0.5, multisamples=0) as url:
        page = chromium_page
        page.set_viewport_size({"width": view[0], "height": view[1]})
        page.goto(url)
        page.wait_for_function(f"() => window.__peer.frames.some((f) => f.w === {view[0]} && f.h === {view[1]})", timeout=120_000)
        before = page.evaluate("() => window.__peer.frames.length")
        d = drag(page, {"x": 0, "y": 0, "width": view[0], "height": view[1]}, PEER_FRAMES, 3.0, 30.0)
        frames = page.evaluate(PEER_FRAMES)[before:]
        interactive = [f for f in frames if f["w"] == view[0] // 2]
        # measured on the loaded 2-core machine: 20+ interactive images in such a drag
        assert d["frames"] >= 3 and len(interactive) >= 3, d


#: A one-triangle PLY: enough for the peer app to build its scene.
TRIANGLE_PLY = """ply
format ascii 1.0
element vertex 3
property float x
property float y
property float z
element face 1
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
0 1 0
3 0 1 2
"""


def test_the_peers_interactor_leaves_rendering_to_the_image_delivery(tmp_path):
    """What made the peer deliver ~0 fps: an interactor that renders on every mouse event."""
    reason = peer_unavailable(TRAME_PYTHON)
    if reason:
        pytest.skip(f"no trame side venv: {reason}")
    ply = tmp_path / "triangle.ply"
    ply.write_text(TRIANGLE_PLY)
    code = (f"import sys; sys.path.insert(0, {str(PEER_APP.parent)!r}); import trame_peer_app as app; "
            f"w = app.build_window({str(ply)!r}, 0); print(int(w.GetInteractor().GetEnableRender()), w.GetMultiSamples())")  # fmt: skip
    out = subprocess.run([str(TRAME_PYTHON), "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["0", "0"]
