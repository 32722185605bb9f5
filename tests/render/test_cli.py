"""``python -m server render``: a PNG of the asked paint, and clear errors for bad input."""

from __future__ import annotations

import numpy as np
from PIL import Image

from server.cli import main


def _use_session_context(monkeypatch, ctx):
    # a second EGL context would become current and leave the session's objects drawing into
    # a context that is not current (a crash in the driver); the CLI gets the session's instead
    import server.render.renderer as renderer_module

    monkeypatch.setattr(renderer_module, "create_context", lambda: ctx)


def test_render_writes_the_paint(tmp_path, gl_context_session, monkeypatch):
    _use_session_context(monkeypatch, gl_context_session)
    out = tmp_path / "red.png"
    code = main(["render", "--paint", "candy-red", "--mesh", "sphere", "--size", "96x64", "--distance", "2.2",
                 "--light-mode", "spheremap", "--passes", "multi", "--out", str(out)])
    assert code == 0
    image = np.asarray(Image.open(out))
    assert image.shape == (64, 96, 3)
    centre = image[24:40, 40:56].reshape(-1, 3).astype(int)
    assert (centre[:, 0] > centre[:, 2] + 20).mean() > 0.8, "the sphere's centre should be red"


def test_render_refuses_bad_input(tmp_path, capsys, gl_context_session, monkeypatch):
    _use_session_context(monkeypatch, gl_context_session)
    assert main(["render", "--paint", "no-such-paint", "--size", "8x8", "--out", str(tmp_path / "x.png")]) == 2
    assert "no-such-paint" in capsys.readouterr().out
    assert main(["render", "--paint", "red-solid", "--layout", "grid", "--out", str(tmp_path / "x.png")]) == 2
    assert "grid" in capsys.readouterr().out
