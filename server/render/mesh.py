"""Meshes the renderer draws: the built-in car, panel and sphere, and any file trimesh reads.

World frame (``server/scene.py``): metres, +Y up, the ground at y = 0, length along Z, the
front toward +Z. Every :class:`Mesh` that leaves this module is in that frame, has unit
normals, ``uint32`` indices with no degenerate triangle, counter-clockwise winding seen from
outside, and per-vertex ``painted`` / ``base_colour`` attributes that say where the paint goes
and what the unpainted parts (glass, tyres, trim) look like.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

REPO_ROOT = Path(__file__).resolve().parents[2]
CAR_PATH = REPO_ROOT / "meshes" / "car.glb"

BUILTIN_NAMES = ("car", "panel", "sphere")

#: Panel: 1 m x 1 m, facing +Z, centred on the default camera target (0, 0.6, 0) so that the
#: default camera (elevation 12 deg) sees it; an in-plane goniometric geometry is then a pair of
#: azimuths at elevation 0. 64 x 64 quads keeps per-vertex (``vertex`` light mode) shading fine.
PANEL_SIZE_M = 1.0
PANEL_CENTRE_M = (0.0, 0.6, 0.0)
PANEL_QUADS = 64
#: Sphere: radius 0.5 m resting on the ground (centre y = 0.5); icosphere level 5 = 20,480 triangles.
SPHERE_RADIUS_M = 0.5
SPHERE_SUBDIVISIONS = 5

#: Unpainted panel/sphere parts do not exist; a neutral mid-grey albedo is kept for completeness.
_NEUTRAL_ALBEDO = (0.18, 0.18, 0.18)


class MeshError(ValueError):
    """A mesh was refused or could not be loaded; the message names the file and the reason."""

    def __init__(self, source: str | Path | None, reason: str):
        self.source = str(source) if source is not None else None
        self.reason = reason
        super().__init__(f"{source}: {reason}" if source is not None else reason)


@dataclass
class Mesh:
    """A triangle mesh in the world frame, ready to upload.

    Attributes
    ----------
    name : str
        Built-in name or file stem.
    positions : ndarray, (V, 3) float32
        Metres, world frame (+Y up, ground y = 0, length along Z, front +Z).
    normals : ndarray, (V, 3) float32
        Unit vertex normals, pointing out of the surface.
    indices : ndarray, (T, 3) uint32
        Triangles, counter-clockwise seen from the side the normals point to.
    painted : ndarray, (V,) float32
        1.0 where the paint goes, 0.0 elsewhere (glass, tyres, trim).
    base_colour : ndarray, (V, 3) float32
        Linear-RGB albedo in [0, 1] for unpainted vertices (tyre black, dark glass, chrome);
        ignored where ``painted`` is 1.
    bounds : (ndarray, ndarray)
        Axis-aligned (min, max) corners of ``positions``, metres.
    uvs : ndarray, (V, 2) float32 or None
        Texture coordinates where the source had them (not needed by the paint: flakes and
        orange peel are addressed by position).
    repairs : tuple of str
        What loading had to fix (e.g. "recomputed 12 zero normals"); empty when nothing.
    parts : dict of str to (int, int)
        Triangle range [first, end) of each named part (file node names; for the built-in car
        'paint', 'glass', 'tyres', 'trim'), in index order. Lets a pass draw one part alone.
    paint_rule : str
        How the paint region was chosen, in words ("the part named 'paint'", "the glTF
        clearcoat of the materials", ...); "all" for the panel and sphere.
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    painted: np.ndarray
    base_colour: np.ndarray
    bounds: tuple[np.ndarray, np.ndarray]
    uvs: np.ndarray | None = None
    repairs: tuple[str, ...] = field(default_factory=tuple)
    parts: dict[str, tuple[int, int]] = field(default_factory=dict)
    paint_rule: str = "all"

    def triangle_count(self) -> int:
        """Number of triangles."""
        return int(self.indices.shape[0])

    def painted_triangle_count(self) -> int:
        """Triangles whose three vertices are all painted."""
        return int(np.count_nonzero(self.painted[self.indices].min(axis=1) > 0.5))

    def vertex_count(self) -> int:
        return int(self.positions.shape[0])


def make_mesh(
    name: str,
    positions: np.ndarray,
    normals: np.ndarray,
    indices: np.ndarray,
    painted: np.ndarray | float = 1.0,
    base_colour: np.ndarray | tuple[float, float, float] = _NEUTRAL_ALBEDO,
    uvs: np.ndarray | None = None,
    repairs: tuple[str, ...] = (),
    parts: dict[str, tuple[int, int]] | None = None,
    paint_rule: str = "all",
) -> Mesh:
    """Build a :class:`Mesh` with the dtypes of the contract, read-only arrays and its bounds."""
    positions = np.ascontiguousarray(positions, dtype=np.float32)
    n_vertices = positions.shape[0]
    painted = np.ascontiguousarray(np.broadcast_to(np.asarray(painted, np.float32), (n_vertices,)))
    base_colour = np.ascontiguousarray(np.broadcast_to(np.asarray(base_colour, np.float32), (n_vertices, 3)))
    arrays = dict(
        positions=positions,
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        indices=np.ascontiguousarray(indices, dtype=np.uint32).reshape(-1, 3),
        painted=painted,
        base_colour=base_colour,
        uvs=None if uvs is None else np.ascontiguousarray(uvs, dtype=np.float32),
    )
    for value in arrays.values():
        if value is not None:
            value.setflags(write=False)  # built-ins are cached and shared: nobody may edit them
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    lo.setflags(write=False)
    hi.setflags(write=False)
    n_triangles = arrays["indices"].shape[0]
    return Mesh(name=name, bounds=(lo, hi), repairs=tuple(repairs), parts=dict(parts or {name: (0, n_triangles)}),
                paint_rule=paint_rule, **arrays)


# ---------------------------------------------------------------------------------- built-ins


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
        from server.render.meshgen.car import write_car
    except ImportError as exc:  # the generator ships with the repository; this is a broken install
        raise MeshError(path, f"missing and the car generator cannot be imported ({exc})") from None
    write_car(path)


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
    return {"car": _car, "panel": _panel, "sphere": _sphere}[name]()


def resolve_mesh(name_or_path: str | Path) -> Mesh:
    """A built-in name ('car', 'panel', 'sphere') or a path to a mesh file."""
    if str(name_or_path) in BUILTIN_NAMES:
        return builtin_mesh(str(name_or_path))
    return load_mesh(name_or_path)


def load_mesh(path: str | Path, paint_part: str | None = None) -> Mesh:
    """Load an OBJ, PLY, STL, glTF or GLB file into the world frame, repaired and framed.

    Rules (limits, repair, paint choice, framing) are in ``server.render.meshgen.load`` and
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
    from server.render.meshgen.load import load_mesh_file

    return load_mesh_file(Path(path), paint_part=paint_part)
