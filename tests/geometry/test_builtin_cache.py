"""The built-in meshes through their prepared-mesh cache (issue 16, item 6: the render process
reads the arrays and imports no trimesh): what the cache gives back equals the mesh built."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from server.geometry import builtin


def _fields(mesh):
    return {"name": mesh.name, "repairs": mesh.repairs, "parts": mesh.parts, "paint_rule": mesh.paint_rule,
            "framing": mesh.framing}


@pytest.mark.parametrize("name", ["car", "sphere"])
def test_the_cached_builtin_mesh_equals_the_built_one(name, tmp_path, monkeypatch):
    monkeypatch.setenv("CLEARCOAT_LOD_CACHE_DIR", str(tmp_path))
    built = {"car": builtin._car, "sphere": builtin._sphere}[name]()
    first = builtin._through_cache(name, {"car": builtin._car, "sphere": builtin._sphere}[name])  # a miss: built, stored
    assert builtin.builtin_cache_file(name).is_file()
    cached = builtin._through_cache(name, lambda: pytest.fail("should be read from the cache"))
    for mesh in (first, cached):
        for field in ("positions", "normals", "indices", "painted", "base_colour", "uvs", "transmission"):
            a, b = getattr(mesh, field), getattr(built, field)
            assert (a is None) == (b is None), field
            if a is not None:
                assert a.dtype == b.dtype, field
                np.testing.assert_array_equal(a, b, err_msg=field)
        assert _fields(mesh) == _fields(built)
        np.testing.assert_array_equal(mesh.bounds[0], built.bounds[0])


def test_a_process_with_the_cache_reads_the_car_without_trimesh(tmp_path):
    env = {"CLEARCOAT_LOD_CACHE_DIR": str(tmp_path)}
    script = ("import sys; from server.geometry.builtin import builtin_mesh; "
              "m = builtin_mesh('car'); s = builtin_mesh('sphere'); print(m.triangle_count(), 'trimesh' in sys.modules)")
    import os

    run = lambda: subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,  # noqa: E731
                                 env={**os.environ, **env}).stdout.split()
    assert run()[1] == "True"  # the first builds (trimesh) and writes the cache
    count, imported = run()
    assert int(count) > 50_000 and imported == "False"
