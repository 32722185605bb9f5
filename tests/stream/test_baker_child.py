"""The server's paint baker bakes in a child interpreter (server/stream/baker.py BAKE_IN_CHILD):
the bake lands in the disk cache, where the render process reads it, and the server process
never imports the colour-table builders' colour-science and scipy (~60 MiB, issue 16, memory)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

_CODE = """
import sys
from tests.api.conftest import solid_paint
from server.stream.baker import _bake, _is_baked
paint = solid_paint("child-bake-grey", (55.0, 0.5, -1.0))
before = _is_baked(paint)
_bake(paint)
print(before, _is_baked(paint), "colour" in sys.modules, "scipy" in sys.modules)
"""


def test_a_bake_in_the_child_lands_in_the_disk_cache_and_no_colour_science_here(tmp_path):
    env = {"CLEARCOAT_CACHE_DIR": str(tmp_path / "textures"), "PATH": "/usr/bin:/bin", "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", _CODE], cwd=REPO, capture_output=True, text=True, timeout=300,
                         env=env, check=True)  # fmt: skip
    before, after, colour, scipy = out.stdout.split()
    assert (before, after) == ("False", "True")
    assert (colour, scipy) == ("False", "False")
