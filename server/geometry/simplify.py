"""Geometric LOD: a chain of quadric-error simplified copies of a mesh, each with its measured error.

Garland & Heckbert 1997, "Surface Simplification Using Quadric Error Metrics": edges collapse in
order of the squared distance of the merged vertex to the planes of the triangles it stands for,
so a smooth, over-tessellated body (the built-in car's ~2 cm triangles on 0.5 m radii: 0.1 mm
sagitta) loses half its triangles at 1.7 mm and three quarters at 4.7 mm, where vertex clustering
(Rossignac & Borrel 1993) cannot merge anything below its cell size. The collapses are made by
the ``fast-simplification`` package (Fast Quadric Mesh Simplification, sp4cerat); this module
keeps the mesh's contract around it:

* **Parts stay apart.** Triangles are grouped by the mesh's part and by whether they are painted
  (all three vertices painted, as ``Mesh.painted_triangle_count`` counts them); each group gets its
  own vertices, so a collapse never merges paint into glass or trim, and a normal is never
  averaged across a part boundary.
* **Borders stay where they are** (``preserve_border``): open edges, which in the built-in car are
  the seams of split normals (sharp creases) and the edges where parts meet, keep every vertex,
  so no crack opens between parts or along a crease.
* **Attributes follow the collapses.** Each simplified vertex stands for the original vertices
  collapsed into it (``replay_simplification``'s mapping); its normal is their mean normal,
  renormalised (area-weighted face normals of the simplified mesh where that mean is shorter than
  :data:`MIN_MEAN_NORMAL`, i.e. the set spans a fold), its ``painted`` flag and ``base_colour``
  their mean.
* **Every level carries its error.** ``error_m`` is the two-sided Hausdorff distance between the
  original and the simplified surface, metres, sampled at the original vertices (original to
  simplified) and at the simplified vertices and triangle centroids (simplified to original:
  where a large triangle bulges off the original): the largest exact point-to-surface distance
  over those samples. Between samples the deviation can be slightly larger
  (tests/geometry/test_simplify.py checks random surface points against it with 10 % + 0.1 mm).
  Measuring costs more than simplifying (~1.3 s against ~0.2 s a level of the built-in car on a
  2-core CPU), so measured errors are kept on disk (:func:`error_cache_dir`), keyed by the
  mesh's content, the simplifier's settings and its code (:func:`server.codehash.code_version`):
  the collapses are deterministic, so a level rebuilt from the same mesh is the same level, and
  an error read back is the float that was measured (JSON keeps a float's shortest repr).

A level is chosen on screen: the coarsest whose error spans at most a threshold in pixels at the
draw's projected size (``server.plan.lod.lod_level`` over :meth:`LodChain.error_m`).
"""

from __future__ import annotations

import hashlib
import json
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from server import paths
from server.codehash import code_version

from .mesh import Mesh, MeshError, make_mesh

#: Triangle fractions of the full mesh, one level each (halving: each level costs about half the
#: vertex work of the one before it, and the chain of the built-in car is 6 levels).
LEVEL_FRACTIONS = (1 / 2, 1 / 4, 1 / 8, 1 / 16, 1 / 32, 1 / 64)
#: No level below this many triangles: collapses stop gaining once the preserved borders dominate.
MIN_LEVEL_TRIANGLES = 256
#: Meshes above this are refused: the collapse and the error sampling hold the whole mesh in
#: memory a few times over. The mesh loader's own limit (server/geometry/load.py, and
#: ``max_mesh_triangles``): at 3,000,000 here, a 5 M-triangle upload the loader had accepted was
#: refused at its LOD chain ("could not be read", ``python -m server bench meshes``).
MAX_TRIANGLES = 5_000_000
#: A mean of unit normals shorter than this says the collapsed vertices faced widely different
#: ways (> ~60 deg apart on average); the simplified surface's own normal is taken there.
MIN_MEAN_NORMAL = 0.5
#: Triangles (nearest centroids) that give each error sample its first distance bound.
NEAREST_TRIANGLES = 4
#: Aggressiveness of the collapse schedule (fast-simplification's ``agg``; its default 7).
AGGRESSIVENESS = 7.0


def error_cache_dir() -> Path:
    """Where measured level errors are kept: $CLEARCOAT_LOD_CACHE_DIR, else cache/lod under the
    data directory (:mod:`server.paths`; one small JSON file a mesh, bounded to
    $CLEARCOAT_LOD_CACHE_MAX_BYTES, least recently used first out)."""
    return paths.cache_dir("CLEARCOAT_LOD_CACHE_DIR", "cache", "lod")


@dataclass(frozen=True)
class LodLevel:
    """One level of a :class:`LodChain`.

    Attributes
    ----------
    mesh : Mesh
        The simplified mesh (level 0: the original itself).
    error_m : float
        Sampled two-sided Hausdorff distance to the original surface, metres (0 for level 0).
    """

    mesh: Mesh
    error_m: float

    @property
    def triangles(self) -> int:
        return self.mesh.triangle_count()


class LodChain:
    """The LOD levels of one mesh: itself, then one :func:`simplify` level per fraction of
    :data:`LEVEL_FRACTIONS`, each from the original (so each error is measured against the
    original surface), triangle counts strictly decreasing.

    Levels are built on first use, finest first (measuring a level's error is most of its cost:
    see docs/renderer.md, LOD): :meth:`error_m` builds only up to the level asked for, and the
    planner asks only up to the first level too coarse for its threshold. The chain ends early at
    a level that would not have fewer triangles than the one before, or fewer than
    :data:`MIN_LEVEL_TRIANGLES`.

    Attributes
    ----------
    mesh : Mesh
        Level 0.
    build_s : float
        Wall time spent building levels so far, seconds (measuring included).
    measure_s : float
        Of which measuring errors that were not in the error cache, seconds.
    measured : int
        Levels whose error was measured here (the others came from the cache).
    """

    def __init__(self, mesh: Mesh, fractions=LEVEL_FRACTIONS):
        _check(mesh)
        self.mesh = mesh
        self._targets = [t for t in (int(round(f * mesh.triangle_count())) for f in fractions) if t >= MIN_LEVEL_TRIANGLES]
        self._levels: list[LodLevel] = [LodLevel(mesh, 0.0)]
        self._ended = False
        self._errors: dict[str, float] | None = None
        self.build_s = 0.0
        self.measure_s = 0.0
        self.measured = 0

    @property
    def levels(self) -> tuple[LodLevel, ...]:
        """The levels built so far (:meth:`build_all` for every one)."""
        return tuple(self._levels)

    def level(self, index: int) -> LodLevel | None:
        """Level ``index``, built (with every finer one) if needed; None past the chain's end."""
        while len(self._levels) <= index and not self._ended:
            if len(self._levels) > len(self._targets):
                self._ended = True
                break
            t0 = time.perf_counter()
            target = self._targets[len(self._levels) - 1]
            simplified, measure = _simplified(self.mesh, target)
            errors = self._cached_errors()
            if str(target) not in errors:
                t1 = time.perf_counter()
                errors[str(target)] = measure()
                self.measure_s += time.perf_counter() - t1
                self.measured += 1
                self._store_errors(errors)
            level = LodLevel(simplified, float(errors[str(target)]))
            self.build_s += time.perf_counter() - t0
            if level.triangles >= self._levels[-1].triangles or level.triangles < MIN_LEVEL_TRIANGLES:
                self._ended = True
                break
            # a coarser level never records less error than a finer one, so the planner's choice
            # is monotone in distance (the recorded value stays an upper bound)
            self._levels.append(LodLevel(level.mesh, max(level.error_m, self._levels[-1].error_m)))
        return self._levels[index] if index < len(self._levels) else None

    def _cache_file(self) -> Path:
        from importlib.metadata import version  # not an import of the extension: it runs in a child

        h = hashlib.sha1()
        for array in (self.mesh.positions, self.mesh.normals, self.mesh.indices, self.mesh.painted, self.mesh.base_colour):
            h.update(np.ascontiguousarray(array).tobytes())
        # the code that simplifies and measures (this module and what it imports) is in the key,
        # so a change to it never reads an error measured by older code
        h.update(repr((sorted(self.mesh.parts.items()), AGGRESSIVENESS, MIN_MEAN_NORMAL, code_version(__name__),
                       version("fast_simplification"))).encode())
        return error_cache_dir() / f"{h.hexdigest()}.json"

    def _cached_errors(self) -> dict[str, float]:
        if self._errors is None:
            path = self._cache_file()
            try:
                self._errors = {k: float(v) for k, v in json.loads(path.read_text())["error_m"].items()}
                paths.touch(path)
            except (OSError, ValueError, KeyError, TypeError, AttributeError):
                self._errors = {}
        return self._errors

    def _store_errors(self, errors: dict[str, float]) -> None:
        data = json.dumps({"mesh": self.mesh.name, "error_m": errors}).encode()
        limit = paths.max_bytes("CLEARCOAT_LOD_CACHE_MAX_BYTES", paths.LOD_CACHE_MAX_BYTES)
        paths.store_cached(self._cache_file(), lambda f: f.write(data), limit, "*.json")

    def build_all(self, progress: Callable[[int, int], None] | None = None) -> tuple[LodLevel, ...]:
        """Every level (uploads, benchmarks, tests); ``progress(built, planned)`` after each level
        (levels cost about alike: each is simplified from the original and its error measured)."""
        planned = len(self._targets)
        for index in range(1, planned + 1):
            if self.level(index) is None:
                break
            if progress is not None:
                progress(index, planned)
        return self.levels

    def error_m(self, level: int) -> float | None:
        """The error of level ``level`` (built, with every finer one, if needed), metres; None past
        the chain's end. The planner chooses a level from these (``server.plan.lod.lod_level``),
        asking for one level past the last it takes, so only those levels are ever built."""
        found = self.level(level) if level >= 0 else None
        return None if found is None else found.error_m


def _check(mesh: Mesh) -> None:
    n = mesh.triangle_count()
    if n == 0:
        raise MeshError(mesh.name, "cannot simplify a mesh with no triangles")
    if n > MAX_TRIANGLES:
        raise MeshError(mesh.name, f"has {n:,} triangles, at most {MAX_TRIANGLES:,} can be simplified")
    if not np.isfinite(mesh.positions).all():
        raise MeshError(mesh.name, "positions must be finite to simplify")
    if int(np.asarray(mesh.indices).max()) >= mesh.vertex_count():
        raise MeshError(mesh.name, "an index points past the last vertex")


def _groups(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """The mesh split into disjoint groups (part x painted): per group-vertex the original vertex
    it copies, the triangles re-indexed onto those copies, each triangle's group, the names."""
    tri = np.asarray(mesh.indices, np.int64)
    part_of = np.zeros(len(tri), np.int64)
    names = list(mesh.parts) or [mesh.name]
    for k, (first, end) in enumerate(mesh.parts.values()):
        part_of[first:end] = k
    painted = (np.asarray(mesh.painted)[tri].min(axis=1) > 0.5).astype(np.int64)
    group = part_of * 2 + painted
    source, faces, face_group = [], [], []
    offset = 0
    for g in np.unique(group):
        sel = tri[group == g]
        used, local = np.unique(sel, return_inverse=True)
        source.append(used)
        faces.append(local.reshape(-1, 3) + offset)
        face_group.append(np.full(len(sel), g))
        offset += used.size
    return np.concatenate(source), np.concatenate(faces), np.concatenate(face_group), names


def _exact_distance(points: np.ndarray, upper: np.ndarray, triangles: np.ndarray, small: np.ndarray, tree,
                    small_radius: float, big: np.ndarray) -> np.ndarray:
    """Exact distance from each point to the triangle soup (T, 3, 3), metres, given an upper bound
    of it: against the triangles ``small`` (circumradius <= ``small_radius``, ``tree`` over their
    centroids) whose centroid lies within ``upper + small_radius``, and against the larger ones
    (``big``) whose bounding box lies within ``upper``."""
    from trimesh.triangles import closest_point

    lists = tree.query_ball_point(points, upper + small_radius)
    counts = np.fromiter((len(x) for x in lists), np.int64, len(lists))
    point_of = np.repeat(np.arange(len(points)), counts)
    tri = small[np.fromiter((t for x in lists for t in x), np.int64, int(counts.sum()))]
    if big.size:
        lo, hi = triangles[big].min(axis=1), triangles[big].max(axis=1)
        box = np.linalg.norm(np.maximum(np.maximum(lo[None] - points[:, None], points[:, None] - hi[None]), 0.0), axis=2)
        p_big, t_big = np.nonzero(box <= upper[:, None])
        point_of, tri = np.concatenate([point_of, p_big]), np.concatenate([tri, big[t_big]])
    exact = upper.copy()
    if tri.size:
        d = np.linalg.norm(closest_point(triangles[tri], points[point_of]) - points[point_of], axis=1)
        np.minimum.at(exact, point_of, d)
    return exact


def _one_sided(samples: np.ndarray, vertices: np.ndarray, faces: np.ndarray, batch: int = 256) -> float:
    """Largest distance from ``samples`` to the surface (``vertices``, ``faces``), metres, exact:
    each sample's distance to the :data:`NEAREST_TRIANGLES` triangles of nearest centroid bounds
    it; samples are then made exact in decreasing order of that bound until no remaining bound
    exceeds the largest exact distance found."""
    from scipy.spatial import cKDTree
    from trimesh.triangles import closest_point

    triangles = vertices[faces]
    centroids = triangles.mean(axis=1)
    k = min(NEAREST_TRIANGLES, len(faces))
    near = cKDTree(centroids).query(samples, k=k)[1].reshape(len(samples), k)
    upper = np.full(len(samples), np.inf)
    for column in near.T:
        upper = np.minimum(upper, np.linalg.norm(closest_point(triangles[column], samples) - samples, axis=1))
    radii = np.linalg.norm(triangles - centroids[:, None], axis=2).max(axis=1)
    small_radius = float(np.percentile(radii, 99.0))  # the few larger triangles are tested by box
    small, big = np.flatnonzero(radii <= small_radius), np.flatnonzero(radii > small_radius)
    tree = cKDTree(centroids[small])
    order = np.argsort(-upper)
    best = 0.0
    for first in range(0, len(order), batch):
        chosen = order[first:first + batch]
        chosen = chosen[upper[chosen] > best]
        if chosen.size == 0:
            break
        exact = _exact_distance(samples[chosen], upper[chosen], triangles, small, tree, small_radius, big)
        best = max(best, float(exact.max()))
    return best


def _hausdorff(orig_v, orig_f, simp_v, simp_f) -> float:
    """Two-sided Hausdorff distance (metres) sampled at the original vertices and at the
    simplified vertices and triangle centroids (module doc)."""
    forward = _one_sided(orig_v, simp_v, simp_f)
    samples = np.concatenate([simp_v, simp_v[simp_f].mean(axis=1)])
    return max(forward, _one_sided(samples, orig_v, orig_f))


def simplify(mesh: Mesh, target_triangles: int) -> LodLevel:
    """``mesh`` simplified to about ``target_triangles`` by quadric edge collapse, with its
    measured error (module doc).

    Parameters
    ----------
    mesh : Mesh
    target_triangles : int
        Wanted triangle count, 1 .. ``mesh.triangle_count()``; preserved borders and parts can
        keep the result above it.

    Raises
    ------
    MeshError
        Empty, non-finite or over :data:`MAX_TRIANGLES` (the message names the mesh and why).
    """
    out, measure = _simplified(mesh, target_triangles)
    return LodLevel(out, measure())


def _simplified(mesh: Mesh, target_triangles: int):
    """The simplified mesh and a function that measures its error (metres; the costly part)."""
    _check(mesh)
    n = mesh.triangle_count()
    if not 1 <= target_triangles <= n:
        raise ValueError(f"target_triangles: must be 1..{n}, got {target_triangles}")
    source, faces, face_group, names = _groups(mesh)
    points = np.asarray(mesh.positions, np.float64)[source]
    new_points, new_faces, replay_faces, mapping = _collapse(points, faces, int(target_triangles))
    if replay_faces.shape != new_faces.shape or not np.array_equal(replay_faces, new_faces):
        raise RuntimeError(f"{mesh.name}: the replayed collapses do not give the simplified mesh")
    new_faces = np.asarray(new_faces, np.int64)
    mapping = np.asarray(mapping, np.int64)
    k = len(new_points)

    def mean(values: np.ndarray) -> np.ndarray:
        out = np.zeros((k, values.shape[1]))
        np.add.at(out, mapping, values)
        return out / np.maximum(np.bincount(mapping, minlength=k), 1)[:, None]

    # the mean normal of the collapsed vertices stands for their whole patch, which is what the
    # interpolation across the larger triangles needs (the full mesh's normal at the vertex's own
    # position, interpolated from the original triangles, was measured worse: traffic car-pixel
    # mean ΔE00 0.24 against 0.21 at 1280x720, 0.56 against 0.49 at 640x360)
    normals = mean(np.asarray(mesh.normals, np.float64)[source])
    length = np.linalg.norm(normals, axis=1)
    fold = length < MIN_MEAN_NORMAL
    if fold.any():
        face_n = np.cross(new_points[new_faces[:, 1]] - new_points[new_faces[:, 0]],
                          new_points[new_faces[:, 2]] - new_points[new_faces[:, 0]])  # length = 2 x area
        area_n = np.zeros((k, 3))
        for c in range(3):
            np.add.at(area_n, new_faces[:, c], face_n)
        normals[fold] = area_n[fold]
        length = np.linalg.norm(normals, axis=1)
    normals = np.where(length[:, None] > 1e-12, normals / np.maximum(length, 1e-12)[:, None], [0.0, 1.0, 0.0])
    painted = mean(np.asarray(mesh.painted, np.float64)[source][:, None])[:, 0]
    base_colour = mean(np.asarray(mesh.base_colour, np.float64)[source])
    transmission = 0.0 if mesh.transmission is None else mean(np.asarray(mesh.transmission, np.float64)[source][:, None])[:, 0]
    # the groups are disjoint, so a simplified triangle lies in its first vertex's group
    vertex_group = np.zeros(k, np.int64)
    vertex_group[mapping] = _vertex_groups(faces, face_group, len(points))
    tri_group = vertex_group[new_faces[:, 0]]
    order = np.argsort(tri_group, kind="stable")
    new_faces, tri_group = new_faces[order], tri_group[order]
    parts: dict[str, tuple[int, int]] = {}
    for g in np.unique(tri_group):
        first, end = np.searchsorted(tri_group, [g, g + 1])
        name = names[g // 2] if len(mesh.parts) > 0 else mesh.name
        if name in parts:  # a part with painted and unpainted triangles: one range over both groups
            first = parts[name][0]
        parts[name] = (int(first), int(end))
    out = make_mesh(f"{mesh.name}-qem{len(new_faces)}", new_points, normals, new_faces, painted=np.where(painted > 0.5, 1.0, 0.0),
                    base_colour=base_colour, parts=parts, paint_rule=mesh.paint_rule, transmission=transmission,
                    repairs=(*mesh.repairs, f"quadric simplification {n} -> {len(new_faces)} triangles"))
    original = np.asarray(mesh.positions, np.float64)[source]
    return out, lambda: _hausdorff(original, faces, new_points, new_faces)


def _collapse_here(points: np.ndarray, faces: np.ndarray, target_triangles: int):
    """fast-simplification's collapses and their replay: (points, faces, replayed faces, mapping)."""
    import fast_simplification

    new_points, new_faces, collapses = fast_simplification.simplify(
        points, faces.astype(np.int32), target_count=target_triangles, agg=AGGRESSIVENESS,
        return_collapses=True, preserve_border=True)
    _, replay_faces, mapping = fast_simplification.replay_simplification(points.astype(np.float32), faces.astype(np.int32), collapses)
    return new_points, new_faces, replay_faces, mapping


#: The collapses run in a child process (a fresh interpreter, one a level): fast-simplification
#: keeps its work arrays in C++ globals that are cleared but never freed, so in the render process
#: the built-in car's chain left ~75 MiB resident for the life of the process (issue 16, memory:
#: tools/memory_probe.py, glibc's mmapped bytes +42 MiB and heap in use +37 MiB over
#: ``build_all``). A plain subprocess, not multiprocessing: the render process is a daemonic
#: multiprocessing child, which may not have children of its own. Each costs an interpreter start
#: with numpy (~0.3 s). False: in this process.
COLLAPSE_IN_CHILD = True
_CHILD = ("import pickle, sys\nfrom server.geometry.simplify import _collapse_here\n"
          "args = pickle.load(sys.stdin.buffer)\nsys.stdout.buffer.write(pickle.dumps(_collapse_here(*args)))")
_REPO = Path(__file__).resolve().parents[2]


def _collapse(points: np.ndarray, faces: np.ndarray, target_triangles: int):
    if not COLLAPSE_IN_CHILD:
        return _collapse_here(points, faces, target_triangles)
    import os
    import pickle
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(_REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    out = subprocess.run([sys.executable, "-c", _CHILD], input=pickle.dumps((points, faces, target_triangles)),
                         capture_output=True, env=env, timeout=600)  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"the LOD collapse process failed: {out.stderr.decode(errors='replace')[-2000:]}")
    return pickle.loads(out.stdout)  # noqa: S301  # our own child's answer


def _vertex_groups(faces: np.ndarray, face_group: np.ndarray, n_vertices: int) -> np.ndarray:
    out = np.zeros(n_vertices, np.int64)
    out[faces.reshape(-1)] = np.repeat(face_group, 3)
    return out


_CHAINS: dict[int, tuple[weakref.ref, LodChain]] = {}


def lod_chain(mesh: Mesh) -> LodChain:
    """The :class:`LodChain` of ``mesh``, one per Mesh object (meshes are read-only), kept while
    the mesh lives: its levels are built once, whoever asks first."""
    key = id(mesh)
    hit = _CHAINS.get(key)
    if hit is not None and hit[0]() is mesh:
        return hit[1]
    for stale in [k for k, (ref, _) in _CHAINS.items() if ref() is None]:
        del _CHAINS[stale]
    chain = LodChain(mesh)
    _CHAINS[key] = (weakref.ref(mesh), chain)
    return chain
