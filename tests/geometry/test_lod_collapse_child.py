"""The LOD chain's collapses run in a child process (server/geometry/simplify.py COLLAPSE_IN_CHILD):
fast-simplification keeps its work arrays in C++ globals that are never freed, which left ~75 MiB
resident in the render process after the built-in car's chain (issue 16, memory). The levels are
the same as collapsed in-process, and the process that asked never loads the extension."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from server.geometry import simplify
from server.geometry.builtin import builtin_mesh
from server.geometry.mesh import make_mesh

REPO = Path(__file__).resolve().parents[2]


def _fresh(mesh):
    """A copy of ``mesh`` as a new object (the chains are kept per Mesh object)."""
    return make_mesh(mesh.name, mesh.positions, mesh.normals, mesh.indices, painted=mesh.painted,
                     base_colour=mesh.base_colour)  # fmt: skip


def test_levels_collapsed_in_a_child_equal_the_in_process_ones(monkeypatch):
    mesh = builtin_mesh("sphere")
    child = simplify.LodChain(_fresh(mesh)).build_all()
    monkeypatch.setattr(simplify, "COLLAPSE_IN_CHILD", False)
    here = simplify.LodChain(_fresh(mesh)).build_all()
    assert len(child) == len(here) > 1
    for a, b in zip(child[1:], here[1:]):
        assert np.array_equal(a.mesh.positions, b.mesh.positions) and np.array_equal(a.mesh.indices, b.mesh.indices)
        assert a.error_m == b.error_m


def test_building_a_chain_never_loads_fast_simplification_in_the_caller():
    code = ("import sys\nfrom server.geometry.builtin import builtin_mesh\nfrom server.geometry.simplify import lod_chain\n"
            "levels = lod_chain(builtin_mesh('sphere')).build_all()\n"
            "print(len(levels), 'fast_simplification' in sys.modules)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300, check=True)
    count, loaded = out.stdout.split()
    assert int(count) > 1 and loaded == "False"


def _chain_levels(queue) -> None:  # runs in a daemonic child, as the render process does
    from server.geometry.simplify import lod_chain

    queue.put(len(lod_chain(builtin_mesh("sphere")).build_all()))


def test_a_daemonic_render_process_builds_a_chain():
    import multiprocessing as mp

    context = mp.get_context("spawn")
    queue = context.Queue()
    process = context.Process(target=_chain_levels, args=(queue,), daemon=True)
    process.start()
    try:
        assert queue.get(timeout=300) > 1
    finally:
        process.join(30)
