"""Metallic / pearlescent flakes: the particle texture and its correction (paper sec. 2.2.2).

Design (what the shader computes, and this module's NumPy reference mirrors line for line)
========================================================================================

**Particles.** A periodic square tile of ``size`` x ``size`` texels covers ``tile_m`` metres
of surface. Flake centres are uniform random points on the torus (as many as the Boolean disk
model needs for the coverage, 1 - exp(-density pi r^2)); a texel belongs to the flake of
its nearest centre when it lies within the flake radius (a Boolean disk model seen through a
Voronoi partition), so flakes never overlap and the area fraction equals ``paint.flakes.coverage``
(to one texel). One flake diameter spans :data:`TEXELS_PER_FLAKE` texels, so
``tile_m = size * size_um * 1e-6 / TEXELS_PER_FLAKE``: the paper's "scale factor" that tunes the
flake size is this tile size. Each flake has its own unit normal ``n_f`` in the tangent frame
(T, B, N): its slopes are Gaussian, ``n_f = normalize(-s_x, -s_y, 1)``, ``s ~ N(0, tan(spread)^2)``
per axis, with ``spread = paint.flakes.orientation_spread_deg`` (so each tilt component has std dev
~spread; the tilt's magnitude is Rayleigh-distributed with RMS sqrt(2) spread).

**Coordinates.** No UVs are needed: ``uv = P_plane / tile_m`` with ``P_plane`` the object-space
position (metres) projected on the plane of the normal's dominant axis (see :func:`planar_uv`),
and the tangent frame follows the same projection (:func:`tangent_frame`). The paper makes its
texture coordinates depend on viewer and light; here the *set of lit flakes* depends on them
through the half vector H: a flake glints when ``n_f`` is near H.

**Explicit mip levels.** Texture ``level[k]`` (k = 0 .. log2(size)) has ``size >> k`` texels a
side and RGBA float32 texels: RGB = tangent-space normal of the flake that covers most of the
2^k x 2^k block of level-0 texels (its *dominant* flake; (0, 0, 1) where none), A = ``c``, the
fraction of the block covered by flakes. GL's box mipmaps would average normals, and a glint of
an averaged normal is not the average of the glints, so the levels are uploaded explicitly
(``texture.write(level=k)``) and sampled with ``texelFetch`` (nearest texel, no filtering).

**Glint.** For a texel with normal ``n`` and the tangent-space half vector ``h``::

    g(n, h) = exp((dot(n, h) - 1) / LOBE2) + G_FLOOR            (spherical Gaussian lobe)

with ``LOBE2 = lobe_rad^2`` (a flake mirror seen through a ~3 degree lobe) and ``G_FLOOR`` the
share of a flake's light scattered diffusely (it also keeps the mean above zero).

**Correction.** ``correction[k, j, i] = mean over all texels x of level k of c(x) g(n(x), h_ij)``,
computed from the stored level itself, at the grid of half vectors ``h_ij`` with tangent-space
``(h_x, h_y) = (-1 + 2 i / (M - 1), -1 + 2 j / (M - 1))`` (M = :data:`CORRECTION_SIZE`), and
``h_z = sqrt(max(1 - h_x^2 - h_y^2, 0))`` after scaling (h_x, h_y) back into the unit disk.
At run time the shader interpolates the *glint itself* over the same grid, with the bilinear
weights ``w_ij`` of the four grid nodes around h::

    g~  = sum_ij w_ij g(n, h_ij)          (4 analytic lobe evaluations)
    G~  = sum_ij w_ij correction[k, j, i] (4 texelFetch of the correction)

Because the mean over texels is linear, ``mean_x c g~ = G~`` holds *exactly* for every h, so

    F_flake = 1 - a + a * c * g~ / G~

has mean exactly 1 over every level of the texture, at every geometry (to float rounding),
and F >= 0 everywhere. Far away a flaked paint shows exactly its table colour.

**Mix and LOD fade.** ``a = w_lod * sparkle / (1 + sparkle)``: sparkle 0 gives F = 1, sparkle 1
puts half the colour into glints, sparkle 10 (the schema's maximum) 91 %.
``w_lod = smoothstep(FADE_PX_LO, FADE_PX_HI, TEXELS_PER_FLAKE * 2^-lod)``: glints fade out as the
flake's footprint drops below a pixel. The level sampled is ``k = clamp(round(lod), 0, levels-1)``
with ``lod`` the usual GL level of detail of ``uv * size`` (log2 of texels per pixel).

Indexing: ``level[k][row, col]`` with col = floor(fract(u) * size_k), row = floor(fract(v) *
size_k) (row 0 at t = 0, uploads as is). ``correction[k, j, i]``: j indexes h_y, i indexes h_x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import Flakes, PaintFile

#: Texels across one flake diameter at level 0: 4 keeps a flake round (~12.6 texels) while a
#: 256 tile still holds thousands of flakes (64 diameters a side).
TEXELS_PER_FLAKE = 4.0
#: Angular width (std dev, radians) of a flake's glint lobe around its normal: aluminium flakes
#: are slightly curved and the lights have a size; 3 deg is the glint width seen in close-ups.
LOBE_RAD = float(np.radians(3.0))
#: Fraction of a flake's reflection scattered diffusely (flake surface roughness). Also bounds
#: the glint-to-mean ratio at geometries where no flake points at H.
G_FLOOR = 0.01
#: Half-vector grid of the correction: 64 nodes over [-1, 1] is 1.8 deg near the normal, finer
#: than the 3 deg lobe, so the interpolated glint keeps its shape.
CORRECTION_SIZE = 64
#: The resolved texture's share fades from full at 2 px of flake footprint to none at 1 px; below
#: it the sub-pixel sparkle count (sparkle.py) carries the flakes. Every built-in paint's flakes
#: (10-30 um) are under 1 px at the flake close-up preset's 35 um pixel, so its glints are the
#: count's alone, which the flake-level truth checks (docs/results/sparkle.md).
FADE_PX_LO = 1.0
FADE_PX_HI = 2.0


@dataclass(frozen=True)
class FlakeTextures:
    """Everything the renderer uploads for flakes.

    Attributes
    ----------
    levels : list of ndarray, float32, (size >> k, size >> k, 4)
        Explicit mip chain: RGB = tangent-space unit flake normal, A = flake coverage in [0, 1].
    correction : ndarray, float32, (levels, M, M)
        Mean glint ``mean_x c g`` per level at the half-vector grid (module docstring).
    tile_m : float
        Metres of surface covered by one tile (the texture repeats).
    mix : float
        Largest glint mix ``sparkle / (1 + sparkle)`` in [0, 1).
    lobe_rad, g_floor, texels_per_flake : float
        The constants of the glint and the fade, so GLSL gets them as uniforms.
    coverage : float
        Achieved area fraction of flakes at level 0.
    flake_count : int
    spread_deg : float
        The paint's orientation spread (the sub-pixel sparkle count reads it, sparkle.py).
    """

    levels: list[np.ndarray]
    correction: np.ndarray
    tile_m: float
    mix: float
    coverage: float
    flake_count: int
    lobe_rad: float = LOBE_RAD
    g_floor: float = G_FLOOR
    texels_per_flake: float = TEXELS_PER_FLAKE
    spread_deg: float = 8.0

    @property
    def size(self) -> int:
        return int(self.levels[0].shape[0])

    @property
    def diameter_m(self) -> float:
        """The flake diameter: one diameter spans ``texels_per_flake`` level-0 texels."""
        return self.tile_m * self.texels_per_flake / self.size

    def arrays(self) -> dict[str, np.ndarray]:
        out = {f"flakes_level{k}": lv for k, lv in enumerate(self.levels)}
        out["flakes_correction"] = self.correction
        out["flakes_scalars"] = np.array(
            [self.tile_m, self.mix, self.coverage, self.flake_count, self.lobe_rad, self.g_floor, self.texels_per_flake,
             self.spread_deg],
            dtype=np.float64,
        )
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "FlakeTextures":
        n = sum(1 for k in arrays if k.startswith("flakes_level"))
        tile_m, mix, coverage, count, lobe, floor_, tpf, spread = (float(x) for x in arrays["flakes_scalars"])
        return cls(
            levels=[np.asarray(arrays[f"flakes_level{k}"], dtype=np.float32) for k in range(n)],
            correction=np.asarray(arrays["flakes_correction"], dtype=np.float32),
            tile_m=tile_m, mix=mix, coverage=coverage, flake_count=int(count),
            lobe_rad=lobe, g_floor=floor_, texels_per_flake=tpf, spread_deg=spread,
        )


# --- building ------------------------------------------------------------------------------


def _flake_ids(size: int, coverage: float, rng: np.random.Generator) -> np.ndarray:
    """Level-0 flake id per texel (-1: binder), flakes of diameter TEXELS_PER_FLAKE."""
    radius = TEXELS_PER_FLAKE / 2.0
    # Boolean disk model: coverage = 1 - exp(-lambda pi r^2) gives the density of centres.
    # Coverage near 1 would need infinitely many: cap at one centre per (r)^2, then the
    # radius threshold below (a quantile of the distance) makes the fraction exact.
    lam = min(-np.log1p(-min(coverage, 0.999)) / (np.pi * radius**2), 1.0 / radius**2)
    count = max(1, int(round(lam * size * size)))  # fixed count: the size does not fluctuate
    centres = rng.uniform(0.0, size, size=(count, 2))
    from scipy.spatial import cKDTree  # here: the server process imports this module (via bake) to key bakes only

    tree = cKDTree(centres, boxsize=size)
    yy, xx = np.mgrid[0:size, 0:size]
    texels = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=-1) % size
    dist, nearest = tree.query(texels)
    # the threshold that makes the covered fraction equal to `coverage` (ties broken by order)
    order = np.argsort(dist, kind="stable")
    covered = np.zeros(size * size, dtype=bool)
    covered[order[: int(round(coverage * size * size))]] = True
    ids = np.where(covered, nearest, -1)
    # renumber 0..n-1 over flakes that kept at least one texel
    used, ids_compact = np.unique(ids, return_inverse=True)
    if used[0] == -1:
        ids_compact = ids_compact - 1
    return ids_compact.reshape(size, size).astype(np.int64)


def _flake_normals(count: int, spread_deg: float, rng: np.random.Generator) -> np.ndarray:
    # Gaussian slope distribution (per axis std dev tan(spread)), as for microfacet normals
    slope = np.tan(np.radians(spread_deg)) * rng.standard_normal((count, 2))
    n = np.concatenate([-slope, np.ones((count, 1))], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _dominant_level(ids: np.ndarray, normals: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Level k: (RGBA texels, dominant flake id per texel (-1 none), coverage per texel)."""
    size = ids.shape[0]
    b = 1 << k
    n = size // b
    blocks = ids.reshape(n, b, n, b).transpose(0, 2, 1, 3).reshape(n * n, b * b)
    coverage = (blocks >= 0).mean(axis=1)
    block_idx = np.repeat(np.arange(n * n), b * b)
    flat = blocks.ravel()
    keep = flat >= 0
    dominant = np.full(n * n, -1, dtype=np.int64)
    if keep.any():
        key = block_idx[keep] * (normals.shape[0] + 1) + flat[keep]
        uniq, counts = np.unique(key, return_counts=True)
        ublock, uflake = uniq // (normals.shape[0] + 1), uniq % (normals.shape[0] + 1)
        # sort by block, then count descending, then flake id ascending: first per block wins
        order = np.lexsort((uflake, -counts, ublock))
        ublock, uflake = ublock[order], uflake[order]
        first = np.ones(ublock.size, dtype=bool)
        first[1:] = ublock[1:] != ublock[:-1]
        dominant[ublock[first]] = uflake[first]
    rgb = np.where((dominant >= 0)[:, None], normals[np.maximum(dominant, 0)], np.array([0.0, 0.0, 1.0]))
    rgba = np.concatenate([rgb, coverage[:, None]], axis=-1).reshape(n, n, 4).astype(np.float32)
    return rgba, dominant, coverage


def correction_grid(m: int = CORRECTION_SIZE) -> np.ndarray:
    """Tangent-space half vectors of the correction grid, (m, m, 3) float64, [j, i] = (h_y_j, h_x_i)."""
    c = np.linspace(-1.0, 1.0, m)
    hx, hy = np.meshgrid(c, c)  # [j, i]
    return _grid_vector(hx, hy)


def _grid_vector(hx: np.ndarray, hy: np.ndarray) -> np.ndarray:
    r = np.sqrt(hx * hx + hy * hy)
    s = np.where(r > 1.0, 1.0 / np.maximum(r, 1e-30), 1.0)
    x, y = hx * s, hy * s
    return np.stack([x, y, np.sqrt(np.maximum(1.0 - x * x - y * y, 0.0))], axis=-1)


def glint(n: np.ndarray, h: np.ndarray, lobe_rad: float = LOBE_RAD, g_floor: float = G_FLOOR) -> np.ndarray:
    """Glint of a flake of tangent-space normal ``n`` at half vector ``h`` (both (..., 3) unit).

    Spherical Gaussian exp((n.h - 1) / lobe^2) (Wang et al. 2009, "All-frequency rendering of
    dynamic, spatially-varying reflectance"), ~exp(-angle^2 / (2 lobe^2)) near the peak, plus the
    diffuse floor. Range: [g_floor, 1 + g_floor].
    """
    return np.exp((np.sum(n * h, axis=-1) - 1.0) / (lobe_rad * lobe_rad)) + g_floor


def _flake_lobes(normals: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """exp((n_f . h_ij - 1) / lobe^2) for every flake and grid node, (flakes, M * M) float64."""
    return np.exp((normals @ grid.reshape(-1, 3).T - 1.0) / (LOBE_RAD * LOBE_RAD))


def _correction_level(dominant: np.ndarray, coverage: np.ndarray, lobes: np.ndarray, m: int) -> np.ndarray:
    """mean over the level's texels of c g(n, h_ij): the texels of one flake share its normal, so
    the mean is the coverage-weighted sum of the flakes' lobes (exact, the same numbers the
    level stores), plus the floor times the mean coverage."""
    lit = dominant >= 0
    weights = np.bincount(dominant[lit], weights=coverage[lit], minlength=lobes.shape[0])
    n_texels = dominant.size
    return ((weights @ lobes) / n_texels + G_FLOOR * coverage.sum() / n_texels).reshape(m, m)


def build_flakes(paint: PaintFile | Flakes, size: int = 256, seed: int = 0) -> FlakeTextures | None:
    """Particle texture, explicit mip chain and correction for a paint's flakes.

    Parameters
    ----------
    paint : PaintFile or Flakes
        The paint (its ``flakes`` block is used) or the block itself.
    size : int
        Texels per tile side at level 0, a power of two in [16, 2048].
    seed : int
        Random seed; the same paint, size and seed give the same texture.

    Returns
    -------
    FlakeTextures, or None when the paint has no flakes (or sparkle 0).
    """
    flakes = paint.flakes if isinstance(paint, PaintFile) else paint
    if flakes is None:
        return None
    if size < 16 or size > 2048 or size & (size - 1):
        raise ValueError(f"size: must be a power of two in [16, 2048], got {size}")
    rng = np.random.default_rng(seed)
    ids = _flake_ids(size, flakes.coverage, rng)
    count = int(ids.max()) + 1 if (ids >= 0).any() else 0
    normals = _flake_normals(max(count, 1), flakes.orientation_spread_deg, rng)
    normals = normals.astype(np.float32).astype(np.float64)  # what the GPU stores
    grid = correction_grid()
    lobes = _flake_lobes(normals, grid)
    levels, corrections = [], []
    for k in range(int(np.log2(size)) + 1):
        rgba, dominant, coverage = _dominant_level(ids, normals, k)
        levels.append(rgba)
        # the coverage the texel stores (float32) is the one the mean must use
        corrections.append(_correction_level(dominant, rgba[..., 3].ravel().astype(np.float64), lobes, grid.shape[0]))
    return FlakeTextures(
        levels=levels,
        correction=np.stack(corrections).astype(np.float32),
        tile_m=size * flakes.size_um * 1e-6 / TEXELS_PER_FLAKE,
        mix=flakes.sparkle / (1.0 + flakes.sparkle),
        coverage=float((ids >= 0).mean()),
        flake_count=count,
        spread_deg=float(flakes.orientation_spread_deg),
    )


# --- coordinates ---------------------------------------------------------------------------


def _normalize(v: np.ndarray) -> np.ndarray:
    v = np.nan_to_num(np.asarray(v, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def planar_uv(position_m: np.ndarray, N: np.ndarray, tile_m: float) -> np.ndarray:
    """Texture coordinates of a surface point without UVs (dominant-axis planar projection).

    The axis of the largest |N| component picks the plane: x -> (z, y), y -> (x, z), z -> (x, y);
    ``uv = plane coordinates / tile_m``. Ties go to the lower axis (x before y before z).
    Where the axis switches there is a seam in the flake pattern, invisible in random noise.
    """
    P, N = np.asarray(position_m, dtype=np.float64), np.asarray(N, dtype=np.float64)
    axis = np.argmax(np.abs(N), axis=-1)
    u = np.choose(axis, [P[..., 2], P[..., 0], P[..., 0]])
    v = np.choose(axis, [P[..., 1], P[..., 2], P[..., 1]])
    return np.stack([u, v], axis=-1) / tile_m


def tangent_frame(N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, B) of the planar projection: T = the u axis made orthogonal to N, B = cross(N, T).

    u axis per dominant axis of N: x -> +Z, y -> +X, z -> +X. (T, B, N) is right-handed.
    """
    N = _normalize(N)
    axis = np.argmax(np.abs(N), axis=-1)
    e = np.zeros(N.shape)
    e[..., 2] = axis == 0
    e[..., 0] = axis != 0
    T = _normalize(e - np.sum(e * N, axis=-1, keepdims=True) * N)
    return T, np.cross(N, T)


# --- the shader's math -----------------------------------------------------------------------


def lod_weight(lod: np.ndarray, texels_per_flake: float = TEXELS_PER_FLAKE) -> np.ndarray:
    """w_lod in [0, 1]: smoothstep of the flake footprint in pixels (GLSL smoothstep)."""
    px = texels_per_flake * np.exp2(-np.asarray(lod, dtype=np.float64))
    t = np.clip((px - FADE_PX_LO) / (FADE_PX_HI - FADE_PX_LO), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def flake_factor(
    textures: FlakeTextures,
    uv: np.ndarray,
    lod: np.ndarray | float,
    N: np.ndarray,
    V: np.ndarray,
    L: np.ndarray,
    T: np.ndarray | None = None,
    lod_fade: bool = True,
) -> np.ndarray:
    """F_flake = particles x correction at surface points, the shader's exact per-pixel math.

    Parameters
    ----------
    textures : FlakeTextures
    uv : ndarray (..., 2)
        Texture coordinates in tiles (e.g. :func:`planar_uv`); any real value (the tile repeats).
    lod : float or ndarray (...)
        GL level of detail of ``uv * size`` (log2 texels per pixel); negative = magnified.
    N, V, L : ndarray (..., 3)
        Normal, to-viewer and to-light directions (world space, need not be unit).
    T : ndarray (..., 3), optional
        Tangent; default :func:`tangent_frame` of N.
    lod_fade : bool
        False keeps w_lod = 1 at every level (to inspect a level's own glints; not a shader mode).

    Returns
    -------
    ndarray (...), float64: F >= 0, mean 1 over the texture at every level and geometry.
    """
    N = _normalize(N)
    if T is None:
        T, B = tangent_frame(N)
    else:
        T = _normalize(np.asarray(T) - np.sum(np.asarray(T) * N, axis=-1, keepdims=True) * N)
        B = np.cross(N, T)
    H = _normalize(_normalize(V) + _normalize(L))
    hx, hy = np.sum(H * T, axis=-1), np.sum(H * B, axis=-1)
    uv = np.nan_to_num(np.asarray(uv, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    lod = np.nan_to_num(np.asarray(lod, dtype=np.float64), nan=0.0, posinf=64.0, neginf=-64.0)
    shape = np.broadcast_shapes(uv.shape[:-1], lod.shape, hx.shape)
    uv, lod = np.broadcast_to(uv, shape + (2,)), np.broadcast_to(lod, shape)
    hx, hy = np.broadcast_to(hx, shape), np.broadcast_to(hy, shape)

    n_levels = len(textures.levels)
    k = np.clip(np.floor(lod + 0.5), 0, n_levels - 1).astype(np.int64)
    texel = np.empty(shape + (4,))
    for level in np.unique(k):
        sel = k == level
        tex = textures.levels[level]
        s = tex.shape[0]
        col = np.floor((uv[sel, 0] - np.floor(uv[sel, 0])) * s).astype(np.int64) % s
        row = np.floor((uv[sel, 1] - np.floor(uv[sel, 1])) * s).astype(np.int64) % s
        texel[sel] = tex[row, col]
    n, c = texel[..., :3], texel[..., 3]

    # bilinear weights of the four correction grid nodes around (hx, hy)
    m = textures.correction.shape[-1]
    fx = np.clip((hx + 1.0) * 0.5 * (m - 1), 0.0, m - 1)
    fy = np.clip((hy + 1.0) * 0.5 * (m - 1), 0.0, m - 1)
    i0 = np.minimum(np.floor(fx).astype(np.int64), m - 2)
    j0 = np.minimum(np.floor(fy).astype(np.int64), m - 2)
    tx, ty = fx - i0, fy - j0
    g_sum = np.zeros(shape)
    G_sum = np.zeros(shape)
    step = 2.0 / (m - 1)
    for di, dj, w in ((0, 0, (1 - tx) * (1 - ty)), (1, 0, tx * (1 - ty)), (0, 1, (1 - tx) * ty), (1, 1, tx * ty)):
        h_node = _grid_vector(-1.0 + (i0 + di) * step, -1.0 + (j0 + dj) * step)
        g_sum += w * glint(n, h_node, textures.lobe_rad, textures.g_floor)
        G_sum += w * textures.correction[k, j0 + dj, i0 + di]
    a = (lod_weight(lod, textures.texels_per_flake) if lod_fade else 1.0) * textures.mix
    # G~ is 0 only for a level without any flake texel (c = 0 there too): F = 1, as in GLSL
    ratio = np.divide(c * g_sum, G_sum, out=np.ones_like(G_sum), where=G_sum > 0.0)
    return 1.0 - a + a * ratio
