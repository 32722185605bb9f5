"""Framing: how far a camera stands so a mesh fills the view, and where it must stop (issue 17, item 5).

GL-free (NumPy). World frame and camera conventions as in :mod:`server.scene`: an orbit camera
looks at ``target_m`` from ``distance_m`` along (azimuth, elevation).

* :func:`framed_distance`: the distance at which the mesh (its convex hull's vertices) spans
  ``fill`` of the width of a :data:`REFERENCE_ASPECT` (16:9) frame. Every cell keeps that frame's
  horizontal field of view (``server.plan.camera.effective_fov_deg``, up to 21:9), so the same
  distance fills the same fraction of a square grid cell, a wipe or a portrait window. The
  camera presets (server/presets.py) are framed this way for the built-in car, and for any mesh
  by the ``frame`` action (the page's F key and Frame button: ``{"type": "frame"}`` on the
  websocket, server/api/stream.py).
* :class:`MeshSurface`: a ray cast against the mesh's triangles. The zoom stops at the body:
  :meth:`MeshSurface.min_distance` is how close to the target the eye may come along its
  direction without crossing into the mesh (the farthest crossing of the ray from the target
  toward the eye, plus :data:`SURFACE_MARGIN_M`); the planner clamps every frame's camera to it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
import numpy.typing as npt

#: The aspect a framed distance is computed for (the camera's fov_deg is the vertical fov of it).
REFERENCE_ASPECT = 16.0 / 9.0
#: Fraction of the width the mesh's widest point reaches from the centre when framed: 0.84
#: leaves a margin either side and keeps the car above the issue's 0.70 in every cell
#: (measured coverage in tests/view/test_framing.py).
FRAME_FILL = 0.84
#: The mesh never spans more than this fraction of the height (a tall mesh is framed by height).
FRAME_FILL_HEIGHT = 0.85
#: Closest the eye comes to the surface, metres: 2 cm keeps the surface beyond the 1 cm near
#: plane (server.plan.camera.MIN_NEAR_M) so the zoom stops on the paint, never inside it.
SURFACE_MARGIN_M = 0.02
#: ... and at least this fraction of the target's distance to the surface: orbiting a target deep
#: inside the car (its centre, 2.3 m behind the bumper) from 2 cm off the paint would sweep the
#: view across the surface at 0.4 view-widths per 0.1 deg; 10 % keeps an orbit step smooth
#: (server/render/hardcases.py 'inside the car') and the stop reads as "just outside the body".
SURFACE_MARGIN_FRACTION = 0.1


def view_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector from the target toward the eye (``server.scene.direction``)."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])


def bounds_centre(lo: Sequence[float], hi: Sequence[float]) -> tuple[float, float, float]:
    """Centre of a bounding box, metres."""
    c = (np.asarray(lo, np.float64) + np.asarray(hi, np.float64)) / 2.0
    return (float(c[0]), float(c[1]), float(c[2]))


def framing_points(positions: npt.ArrayLike, max_points: int = 4096) -> np.ndarray:
    """The points a mesh is framed by: the vertices of its convex hull (what can touch the edge
    of any perspective view), (N, 3) metres; a flat or tiny mesh gives its vertices (subsampled
    to ``max_points``)."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    try:
        from scipy.spatial import ConvexHull, QhullError

        try:
            return p[ConvexHull(p).vertices]
        except (QhullError, ValueError):
            pass
    except ImportError:  # pragma: no cover - SciPy is a dependency of server.geometry
        pass
    step = max(1, len(p) // max_points)
    return p[::step]


def framed_distance(points: npt.ArrayLike, azimuth_deg: float, elevation_deg: float, fov_deg: float,
                    target: Sequence[float] | None = None, fill: float = FRAME_FILL,
                    fill_height: float = FRAME_FILL_HEIGHT, aspect: float = REFERENCE_ASPECT) -> float:
    """Distance (metres) from ``target`` (default: the centre of the points' bounds) at which
    every point (:func:`framing_points`) lies within ``fill`` of the half-width and
    ``fill_height`` of the half-height of the view, the widest on that line: for a point at
    (x, y) on the view's right / up axes and z toward the eye, the distance is
    max(z + |x| / (fill tan(hfov/2)), z + |y| / (fill_height tan(vfov/2))), ``fov_deg`` the
    vertical fov of an ``aspect`` frame. The view is centred on the target, so the mesh spans up
    to ``fill`` of the width when it is symmetric about it (a car seen from the side) and a
    little less when it is not (the near corner of a 3/4 view)."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target_v = np.asarray(bounds_centre(lo, hi) if target is None else target, np.float64)
    back = view_direction(azimuth_deg, elevation_deg)  # target -> eye
    forward = -back
    up0 = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.999 else np.array([0.0, 0.0, 1.0])
    right = np.cross(forward, up0)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = pts - target_v
    x, y, z = rel @ right, rel @ up, rel @ back
    tan_v = math.tan(math.radians(fov_deg) / 2.0)
    tan_h = tan_v * aspect
    d = np.maximum(z + np.abs(x) / (fill * tan_h), z + np.abs(y) / (fill_height * tan_v))
    return float(d.max())


def _view_axes(azimuth_deg: float, elevation_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, back) unit axes of the orbit view (server.plan.camera.look_at)."""
    back = view_direction(azimuth_deg, elevation_deg)
    forward = -back
    up0 = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.999 else np.array([0.0, 0.0, 1.0])
    right = np.cross(forward, up0)
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward), back


def framed_camera(camera: dict, points: npt.ArrayLike, fill: float = FRAME_FILL, iterations: int = 4) -> dict:
    """``camera`` (a :class:`server.scene.Camera` as a dict, azimuth, elevation and fov kept)
    framed on ``points``: the target moved in the view plane until the projected points are
    centred (a 3/4 view's near corner projects bigger than its far one), then the framed distance
    from it. Starts from the centre of the points' bounds; converges in a few iterations."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    az, el, fov = camera["azimuth_deg"], camera["elevation_deg"], camera["fov_deg"]
    right, up, back = _view_axes(az, el)
    target = np.asarray(bounds_centre(pts.min(axis=0), pts.max(axis=0)))
    tan_v = math.tan(math.radians(fov) / 2.0)
    tan_h = tan_v * REFERENCE_ASPECT
    distance = framed_distance(pts, az, el, fov, target, fill)
    for _ in range(iterations):
        rel = pts - (target + distance * back)  # eye -> point
        depth = -(rel @ back)
        sx, sy = (rel @ right) / depth, (rel @ up) / depth  # tan of the angle off the axis
        # shift the aim by the middle of the projected extent, at the target's depth
        target = target + distance * ((sx.max() + sx.min()) / 2.0 * right + (sy.max() + sy.min()) / 2.0 * up)
        distance = framed_distance(pts, az, el, fov, target, fill)
        # re-solve for the distance at which the centred extent spans `fill` of the width
        rel = pts - target
        x, y, z = rel @ right, rel @ up, rel @ back
        lo_d, hi_d = 0.2 * distance, distance
        for _ in range(30):
            d = 0.5 * (lo_d + hi_d)
            ax, ay = x / (d - z), y / (d - z)
            wide = max((ax.max() - ax.min()) / (2.0 * fill * tan_h), (ay.max() - ay.min()) / (2.0 * FRAME_FILL_HEIGHT * tan_v))
            if np.any(d - z <= 0.0) or wide > 1.0:
                lo_d = d
            else:
                hi_d = d
        distance = hi_d
    # slide the aim along the line of sight (same eye, same picture) to the point nearest the
    # mesh's vertical centre line, so an orbit from the framed view turns about the car
    centre = np.asarray(bounds_centre(pts.min(axis=0), pts.max(axis=0)))
    flat = np.array([back[0], 0.0, back[2]])
    if float(flat @ flat) > 1e-6:
        slide = -float((target - centre) @ flat) / float(flat @ flat)
        slide = min(slide, distance - SURFACE_MARGIN_M)
        target, distance = target + slide * back, distance - slide
    return {**camera, "target_m": tuple(round(float(t), 4) for t in target), "distance_m": round(float(distance), 4)}


class MeshSurface:
    """The triangles of a mesh, for ray casts (a closed car body or any open sheet).

    Parameters
    ----------
    positions : (V, 3) array, metres
    indices : (T, 3) int array
    """

    def __init__(self, positions: npt.ArrayLike, indices: npt.ArrayLike):
        p = np.asarray(positions, np.float64)
        tri = p[np.asarray(indices, np.int64)]
        self.v0 = tri[:, 0]
        self.e1 = tri[:, 1] - tri[:, 0]
        self.e2 = tri[:, 2] - tri[:, 0]
        self.centroid = tri.mean(axis=1)
        self.radius = np.linalg.norm(tri - self.centroid[:, None, :], axis=2).max(axis=1)

    def crossings(self, origin: npt.ArrayLike, direction: npt.ArrayLike) -> np.ndarray:
        """Ray parameters t >= 0 (metres along the unit ``direction``) where the ray from
        ``origin`` crosses a triangle (Möller & Trumbore 1997, "Fast, Minimum Storage
        Ray/Triangle Intersection"), after a bounding-sphere cull of the triangles."""
        o = np.asarray(origin, np.float64)
        d = np.asarray(direction, np.float64)
        d = d / max(float(np.linalg.norm(d)), 1e-12)
        rel = self.centroid - o
        along = rel @ d
        near_line = np.einsum("ij,ij->i", rel, rel) - along**2 <= self.radius**2
        keep = near_line & (along + self.radius >= 0.0)
        if not keep.any():
            return np.zeros(0)
        v0, e1, e2 = self.v0[keep], self.e1[keep], self.e2[keep]
        pvec = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pvec)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tvec = o - v0
        u = np.einsum("ij,ij->i", tvec, pvec) * inv
        qvec = np.cross(tvec, e1)
        v = (qvec @ d) * inv
        t = np.einsum("ij,ij->i", e2, qvec) * inv
        hit = ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t >= 0.0)
        return np.sort(t[hit])

    def min_distance(self, target: npt.ArrayLike, azimuth_deg: float, elevation_deg: float,
                     margin_m: float = SURFACE_MARGIN_M) -> float:
        """The smallest orbit distance (metres) at which the eye is outside the mesh: past the
        farthest crossing t of the ray from ``target`` toward the eye, by ``margin_m`` or
        :data:`SURFACE_MARGIN_FRACTION` of t, whichever is more; 0 where the ray meets nothing
        (the target sees open space behind it)."""
        t = self.crossings(target, view_direction(azimuth_deg, elevation_deg))
        return float(t[-1] + max(margin_m, SURFACE_MARGIN_FRACTION * t[-1])) if t.size else 0.0


def mesh_framing_points(name_or_path: str) -> np.ndarray:
    """:func:`framing_points` of a built-in mesh or a mesh file (cached by name and mtime; the
    first call for the built-in car loads it, ~2-3 s on a loaded 2-core machine)."""
    path = Path(name_or_path)
    mtime_ns = path.stat().st_mtime_ns if path.is_file() else 0
    return _mesh_points(str(name_or_path), mtime_ns)


@lru_cache(maxsize=8)
def _mesh_points(name_or_path: str, mtime_ns: int) -> np.ndarray:
    from server.geometry.builtin import resolve_mesh

    return framing_points(resolve_mesh(name_or_path).positions)


def zoom_stop(camera: dict, mesh: str) -> float | None:
    """The orbit distance (metres) the planner's zoom stop (``server.plan.frame.keep_outside``)
    moves ``camera`` (a SceneState camera as a dict) out to on mesh ``mesh`` (name or path); None
    where the camera is not moved. The stream sends it to the page (``{"type": "stopped"}``,
    server/api/stream.py) so that the page's next zoom starts from the distance it sees."""
    surface, lo, hi = zoom_surface(mesh)
    target = np.asarray(camera["target_m"], np.float64)
    eye = target + camera["distance_m"] * view_direction(camera["azimuth_deg"], camera["elevation_deg"])
    # the planner's test: an eye outside the bounds grown by the margin is never moved
    if np.any(eye < lo - SURFACE_MARGIN_M) or np.any(eye > hi + SURFACE_MARGIN_M):
        return None
    stop = surface.min_distance(target, camera["azimuth_deg"], camera["elevation_deg"])
    return stop if camera["distance_m"] < stop else None


def zoom_surface(name_or_path: str) -> tuple[MeshSurface, np.ndarray, np.ndarray]:
    """The ray caster of mesh ``name_or_path`` (name or path) and its bounds (lo, hi), metres:
    read from the surface cache (:func:`surface_cache_file`) when there, else built from the
    mesh and stored there. The warm-up's mesh step (server/render/warmup.py) calls it in the
    render process, which has the mesh loaded anyway, so that the server process reads the
    arrays from disk and never loads the mesh itself."""
    path = Path(name_or_path)
    return _mesh_surface(str(name_or_path), path.stat().st_mtime_ns if path.is_file() else 0)


#: Version of the cached surface file's layout (bump when :func:`_pack` changes).
SURFACE_FORMAT = 1
#: The surface cache's size: the built-in car's file is 11 MB (106k triangles x 13 float64).
SURFACE_CACHE_MAX_BYTES = 128 * 1024**2


def surface_cache_file(name_or_path: str, mtime_ns: int) -> Path:
    """Where the packed surface of a mesh is cached: in the LOD cache folder
    (``$CLEARCOAT_LOD_CACHE_DIR``, shared by the server and its render process), keyed by the
    name or path, the file's mtime and, for a built-in mesh, the code that builds it."""
    import hashlib

    from server.codehash import code_version
    from server.geometry.simplify import error_cache_dir

    key = f"{name_or_path}|{mtime_ns}|{SURFACE_FORMAT}|{code_version('server.geometry.builtin')}"
    return error_cache_dir() / "surfaces" / f"{hashlib.sha1(key.encode()).hexdigest()}.npy"  # noqa: S324


def _pack(surface: MeshSurface, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(T + 1, 13) float64: row 0 the bounds (lo, hi), then per triangle v0, e1, e2, centroid, radius."""
    rows = np.concatenate([surface.v0, surface.e1, surface.e2, surface.centroid, surface.radius[:, None]], axis=1)
    head = np.zeros((1, 13))
    head[0, :3], head[0, 3:6] = lo, hi
    return np.concatenate([head, rows])


def _unpack(packed: np.ndarray) -> tuple[MeshSurface, np.ndarray, np.ndarray]:
    surface = MeshSurface.__new__(MeshSurface)
    rows = packed[1:]
    surface.v0, surface.e1, surface.e2, surface.centroid = rows[:, 0:3], rows[:, 3:6], rows[:, 6:9], rows[:, 9:12]
    surface.radius = rows[:, 12]
    return surface, np.array(packed[0, :3]), np.array(packed[0, 3:6])


@lru_cache(maxsize=2)
def _mesh_surface(name_or_path: str, mtime_ns: int) -> tuple[MeshSurface, np.ndarray, np.ndarray]:
    # Memory (issue 16, N = 8 PSS): loading the car here cost the server process ~70 MiB PSS
    # (trimesh imported, the glTF decoded, the arrays); the cached arrays are mapped read-only
    # from the file (~10 MiB for the built-in car, file-backed pages shared with the render
    # process that wrote them).
    file = surface_cache_file(name_or_path, mtime_ns)
    try:
        packed = np.load(file, mmap_mode="r")
        if packed.ndim == 2 and packed.shape[1] == 13 and len(packed) > 1:
            return _unpack(packed)
    except (OSError, ValueError):
        pass
    from server.geometry.builtin import resolve_mesh

    mesh = resolve_mesh(name_or_path)
    positions = np.asarray(mesh.positions, np.float64)
    out = MeshSurface(positions, mesh.indices), positions.min(axis=0), positions.max(axis=0)
    _store(file, _pack(*out))
    try:  # mapped from the file just written, as the other process maps it: pages shared, not copied
        packed = np.load(file, mmap_mode="r")
        return _unpack(packed)
    except (OSError, ValueError):
        return out


def _store(file: Path, packed: np.ndarray) -> None:
    from server import paths

    paths.store_cached(file, lambda f: np.save(f, packed), SURFACE_CACHE_MAX_BYTES, "*.npy")


def frame_request(camera: dict, mesh: str, preset: dict | None = None) -> dict:
    """The camera of a ``frame`` action: ``preset`` (a preset's camera as a dict, or None for the
    present ``camera``'s azimuth, elevation and fov) framed on mesh ``mesh`` (name or path). A
    close-up preset (``distance_m`` under :data:`CLOSE_UP_M`) is a view of a point, kept as it is."""
    base = dict(preset if preset is not None else camera)
    if preset is not None and base["distance_m"] < CLOSE_UP_M:
        return base
    return framed_camera(base, mesh_framing_points(mesh))


#: A preset closer than this to its target is a close-up of a point of the surface, not a view of
#: the whole mesh: a frame action leaves it unframed.
CLOSE_UP_M = 0.5
