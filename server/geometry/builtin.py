"""The built-in meshes (car, panel, sphere) and the one entry point from a name or a file path.

``resolve_mesh(name_or_path)`` is what the renderer and the API call: a built-in name gives the
cached built-in, anything else is a file read by :mod:`server.geometry.load`.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import numpy as np

from .mesh import (BUILTIN_NAMES, CAR_PATH, PANEL_CENTRE_M, PANEL_QUADS, PANEL_SIZE_M, SPHERE_RADIUS_M,
                   SPHERE_SUBDIVISIONS, Mesh, MeshError, make_mesh)

log = logging.getLogger(__name__)


def _panel() -> Mesh:
    n = PANEL_QUADS
    s = np.linspace(-0.5 * PANEL_SIZE_M, 0.5 * PANEL_SIZE_M, n + 1)
    x, y = np.meshgrid(s, s, indexing="xy")  # row j: y = s[j]; column i: x = s[i]
    cx, cy, cz = PANEL_CENTRE_M
    positions = np.stack([x.ravel() + cx, y.ravel() + cy, np.full(x.size, cz)], axis=1)
    normals = np.tile([0.0, 0.0, 1.0], (positions.shape[0], 1))
    j, i = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    v00 = (j * (n + 1) + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + (n + 1), v00 + (n + 2)
    # Seen from +Z, x to the right and y up: (v00, v10, v11) is counter-clockwise.
    indices = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    uvs = np.stack([(x.ravel() + 0.5), (y.ravel() + 0.5)], axis=1) / PANEL_SIZE_M
    return make_mesh("panel", positions, normals, indices, uvs=uvs)


def _sphere() -> Mesh:
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=1.0)
    unit = np.asarray(ico.vertices, dtype=np.float64)
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)  # exact sphere normals
    positions = unit * SPHERE_RADIUS_M + np.array([0.0, SPHERE_RADIUS_M, 0.0])
    faces = np.asarray(ico.faces)
    # Equirectangular UVs (seam not split: only for debugging views).
    uvs = np.stack([0.5 + np.arctan2(unit[:, 0], unit[:, 2]) / (2 * np.pi), 0.5 + np.arcsin(np.clip(unit[:, 1], -1, 1)) / np.pi], 1)
    return make_mesh("sphere", positions, unit, faces, uvs=uvs)


def _car() -> Mesh:
    if not CAR_PATH.exists():
        log.warning("%s is missing: generating the built-in car with tools/make_car.py", CAR_PATH)
        _generate_car(CAR_PATH)
    mesh = load_mesh(CAR_PATH)
    mesh.name = "car"
    return mesh


def _generate_car(path: Path) -> None:
    try:
        from server.geometry.meshgen.car import write_car
    except ImportError as exc:  # the generator ships with the repository; this is a broken install
        raise MeshError(path, f"missing and the car generator cannot be imported ({exc})") from None
    write_car(path)


#: Size of the built-in meshes' cache (server/geometry/prepared.py files): the car's is ~4 MB.
BUILTIN_CACHE_MAX_BYTES = 64 * 1024**2


def builtin_cache_file(name: str) -> Path:
    """Where built-in mesh ``name`` is cached as a prepared mesh: in the LOD cache folder, keyed by
    the code that builds it, trimesh's version and, for the car, the bytes of ``meshes/car.glb``."""
    import hashlib
    from importlib import metadata

    from server.codehash import code_version
    from server.geometry.simplify import error_cache_dir

    h = hashlib.sha256(f"{name}|{code_version(__name__)}|{metadata.version('trimesh')}".encode())
    if name == "car":
        h.update(CAR_PATH.read_bytes())
    return error_cache_dir() / "builtin" / f"{name}-{h.hexdigest()[:24]}.mesh.npz"


def _through_cache(name: str, build) -> Mesh:
    """``build()``, read from :func:`builtin_cache_file` when there (written on a miss).

    Memory (issue 16, item 6): loading the car's glTF and making the sphere import trimesh (and
    networkx): ~21 MiB PSS for the life of the render process, which needs only the arrays; a
    prepared mesh reads back equal (tests/geometry/test_builtin_cache.py)."""
    from server import paths
    from server.geometry.prepared import load_prepared, save_prepared

    try:
        file = builtin_cache_file(name)
    except OSError:  # car.glb unreadable: built below (it may be generated first)
        return build()
    if file.is_file():
        try:
            mesh = load_prepared(file)
            paths.touch(file)
            return mesh
        except MeshError as exc:
            log.warning("built-in mesh cache %s not read, building the mesh: %s", file, exc)
    mesh = build()
    paths.store_cached(file, lambda f: save_prepared(mesh, f), BUILTIN_CACHE_MAX_BYTES, "*.mesh.npz")
    return mesh


@functools.lru_cache(maxsize=len(BUILTIN_NAMES))
def builtin_mesh(name: str) -> Mesh:
    """One of the built-in meshes, cached (arrays are read-only).

    Parameters
    ----------
    name : {'car', 'panel', 'sphere'}
        'car': ``meshes/car.glb`` (generated if missing), ~4.6 m sedan, paint on the body only.
        'panel': 1 m x 1 m, normal +Z, centred at (0, 0.6, 0), 64 x 64 quads, all painted.
        'sphere': radius 0.5 m, centre (0, 0.5, 0), 20,480 triangles, all painted.
    """
    if name not in BUILTIN_NAMES:
        raise MeshError(None, f"mesh '{name}' is not built in; choose one of {', '.join(BUILTIN_NAMES)} or give a file")
    if name == "panel":  # numpy alone, faster than a file
        return _panel()
    if name == "car" and not CAR_PATH.exists():
        _car()  # generates it, then keys the cache by its bytes
    return _through_cache(name, {"car": _car, "sphere": _sphere}[name])


def resolve_mesh(name_or_path: str | Path) -> Mesh:
    """A built-in name ('car', 'panel', 'sphere'), a prepared upload (``.mesh.npz``,
    :mod:`server.geometry.prepared`) or a path to a mesh file."""
    if str(name_or_path) in BUILTIN_NAMES:
        return builtin_mesh(str(name_or_path))
    if str(name_or_path).endswith(".mesh.npz"):
        from server.geometry.prepared import load_prepared

        return load_prepared(name_or_path)
    return load_mesh(name_or_path)


def load_mesh(path: str | Path, paint_part: str | None = None) -> Mesh:
    """Load an OBJ, PLY, STL, glTF or GLB file into the world frame, repaired and framed.

    Rules (limits, repair, paint choice, framing) are in ``server.geometry.load`` and
    ``docs/meshes.md``; what was changed is listed in ``Mesh.repairs``.

    Parameters
    ----------
    path : str or Path
        The mesh file (a .gltf with its buffers and images beside it).
    paint_part : str, optional
        Node, geometry or material name of the painted part (exact, else case-insensitive
        substring). Default: 'paint' / 'body' / 'carpaint', then a glTF clearcoat, then the
        largest part.

    Raises
    ------
    MeshError
        The message names the file and the reason (missing, unsupported, empty, too large, too
        many triangles, unreadable, no triangles, all positions NaN, ``paint_part`` unmatched).
    """
    from server.geometry.load import load_mesh_file

    return load_mesh_file(Path(path), paint_part=paint_part)
