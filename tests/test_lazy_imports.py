"""Neither the server nor its render process loads matplotlib (server/lazy.py: colour-science
imports it for its plotting module only; ~26 MiB RSS a process, measured 165 -> 139 MiB for
``import server.api.app``). Checked in fresh processes: the test runner itself may have imported it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from server.paint.catalog import load_builtin_paints
from server.plan.config import RenderConfig
from server.scene import SceneState, Viewport
from server.settings import Settings
from server.stream.render_process import RendererProxy

REPO = Path(__file__).resolve().parents[1]
SERVING = ("server.api.app", "server.api.cli", "server.stream.render_process", "server.render.renderer",
           "server.paint.bake", "server.paint.environment", "server.api.workers")  # fmt: skip


def _loaded_in_fresh_process(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint(' '.join(sorted(sys.modules)))"],
                         cwd=REPO, capture_output=True, text=True, timeout=120, check=True)  # fmt: skip
    return set(out.stdout.split())


def _maps_name(pid: int, needle: str) -> bool:
    return needle in Path(f"/proc/{pid}/maps").read_text()


def test_importing_the_serving_modules_loads_no_matplotlib():
    modules = _loaded_in_fresh_process("\n".join(f"import {m}" for m in SERVING) + "\nimport colour")
    assert "colour" in modules, "the check would pass vacuously"
    assert not {m for m in modules if m.split(".")[0] == "matplotlib"}


def test_colour_plotting_still_works_for_who_asks():
    modules = _loaded_in_fresh_process("import server\nfrom colour.plotting import plot_single_colour_swatch")
    assert "matplotlib" in modules


def test_the_render_process_serves_a_frame_without_matplotlib():
    probe = subprocess.Popen([sys.executable, "-c", "import matplotlib.colors, time; print('ok', flush=True); time.sleep(60)"],
                             cwd=REPO, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert probe.stdout is not None and probe.stdout.readline().strip() == "ok"
        assert _maps_name(probe.pid, "matplotlib"), "/proc/PID/maps does not show an imported matplotlib"
    finally:
        probe.kill()
        probe.wait()
    paints = load_builtin_paints()
    proxy = RendererProxy(Settings().renderer, RenderConfig.from_settings(Settings()), paints.__getitem__)
    try:
        state = SceneState(paints=[sorted(paints)[0]], mesh="sphere", viewport=Viewport(width_px=64, height_px=48))
        assert proxy.render(state, "still").shape == (48, 64, 3)
        assert proxy.pid is not None and not _maps_name(proxy.pid, "matplotlib")
    finally:
        proxy.release()


#: What the server process must not import to serve (issue 16, item 6): colour-science and scipy
#: (~60 MiB PSS a process, measured 85 -> 25 MiB of imports for ``import server.api.app``); the
#: render process needs both (the display transform, environment blurs), the server only names
#: environments and white balances.
NOT_IN_THE_SERVER = ("colour", "scipy", "matplotlib", "trimesh")

_SERVE_A_FRAME = """
import json, sys, tempfile
from pathlib import Path
from fastapi.testclient import TestClient
from server.api.app import create_app
from server.settings import Settings
tmp = Path(tempfile.mkdtemp())
settings = Settings(data_dir=tmp, database_path=tmp / "db.sqlite", warm_up=False,
                    allowed_hosts=["testserver"], max_sessions_per_client=8)
state = {"paints": ["silver-metallic"], "mesh": "sphere", "environment": "night",
         "viewport": {"width_px": 96, "height_px": 64, "device_pixel_ratio": 1.0}}
with TestClient(create_app(settings)) as client:
    assert client.get("/api/environments").status_code == 200
    assert client.get("/api/config").status_code == 200
    body = client.post("/api/sessions", json=state).json()
    with client.websocket_connect(body["stream_url"], headers={"X-Session-Token": body["token"]}) as ws:
        frame = b""
        while not frame:  # text messages (status) come first
            frame = ws.receive().get("bytes") or b""
    client.delete(f"/api/sessions/{body['id']}", headers={"X-Session-Token": body["token"]})
print("frame", len(frame))
"""


def test_the_server_process_serves_a_session_without_colour_science_or_scipy():
    modules = _loaded_in_fresh_process(_SERVE_A_FRAME)
    assert "server.api.app" in modules and "server.stream.scheduler" in modules, "the check would pass vacuously"
    loaded = modules & set(NOT_IN_THE_SERVER)  # a package's submodule imports the package (colour.plotting:
    # server/lazy.py's stand-in, no import)
    assert not loaded, f"the server process imported {sorted(loaded)} to serve a frame"
