"""The colour table: a paint's reflectance factor baked into an (N, N, 3) float16 texture.

Coordinates (docs/architecture.md, 'Colour table texture coordinates'): row index = v, column
index = u; a coordinate c in [0, 1] is texture coordinate (c (N - 1) + 0.5) / N, so c = 0 and
c = 1 are texel centres and texel (row j, column i) holds the colour at u = i / (N - 1),
v = j / (N - 1).

==========  ===========================  ==============================  ======================
name        u (column)                   v (row)                         source model
==========  ===========================  ==============================  ======================
``hd``      sqrt(theta_h / 90 deg)       theta_d / 90 deg                MeasurementModel
``ta``      theta / 90 deg               sqrt(alpha / 180 deg)           ThetaAlphaModel
==========  ===========================  ==============================  ======================

:meth:`ColourTable.lookup` does what GL's ``texture()`` does with ``GL_LINEAR`` filtering and
``GL_CLAMP_TO_EDGE`` on the float16 data, so a test can check the GPU path against it (GL
hardware quantises the bilinear weights, typically to 8 bits; this uses them exactly).

Default resolution
------------------
:data:`DEFAULT_RESOLUTION` = 256, from ``python -m server paint tables --resolutions
32,64,128,256,512`` over the 15 built-in paints (154 merged geometries each in 'hd': a virtual
goniometer with 1 deg steps through the specular plus an MA-T12 set), 2-core CPU, llvmpipe
machine, shared with other jobs:

====  =====================  =====================  ==============  ========
N     'hd' ΔE00 mean / max   'ta' ΔE00 mean / max   build s (med.)  KiB
====  =====================  =====================  ==============  ========
32    0.75 / 5.9             0.79 / 7.1             0.3             6
64    0.23 / 1.7             0.27 / 4.0             0.3             24
128   0.06 / 0.91            0.08 / 0.84            0.4             96
256   0.03 / 0.50            0.03 / 0.42            0.9             384
512   0.03 / 0.32            0.03 / 0.31            3.2             1536
====  =====================  =====================  ==============  ========

(mean: the worst paint's mean; max: the worst geometry of any paint.) 128 meets the budget
(mean 0.3, max 1.0) with no margin at the specular; 256 halves the worst case; 512 (the
paper's size) buys 0.1-0.2 ΔE00 for four times the memory and 3.5 times the bake. A 1024 table
takes ~12 s for 154 samples (the residual's cost is N^2 x samples) in bounded memory. The 'ta'
figures are against the merged samples; against every raw reading 'ta' misses by up to half
its conflicts (raw max 9-20 ΔE00 on the catalog paints), 'hd' has no conflicts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np

from server.paint import colorimetry
from server.paint.interpolate import Conflict, MeasurementModel, Samples, ThetaAlphaModel, _ScatteredModel
from server.paint.schema import PaintFile

DEFAULT_RESOLUTION = 256
#: Bumped whenever the interpolation (interpolate.py) or the table layout changes what a table
#: holds for the same paint, so content-hash caches (bake.py) can include it in their key.
TABLE_VERSION = 1
MIN_RESOLUTION, MAX_RESOLUTION = 32, 1024
#: Rows of the table evaluated at once: bounds a 1024^2 build to ~64k points a chunk.
_ROWS_PER_CHUNK_POINTS = 65_536


class Parametrisation(NamedTuple):
    """One way to lay a table out: angles <-> (u, v) in [0, 1], and the model to fill it."""

    name: str
    description: str
    model: type[_ScatteredModel]
    #: (first, second model angle, degrees) -> (u, v)
    to_uv: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    #: (u, v) -> (first, second model angle, degrees)
    from_uv: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    #: names of the two model angles, in the order to_uv takes them
    angles: tuple[str, str]


def _hd_to_uv(theta_h, theta_d):
    return np.sqrt(np.clip(theta_h, 0.0, 90.0) / 90.0), np.clip(theta_d, 0.0, 90.0) / 90.0


def _hd_from_uv(u, v):
    return 90.0 * np.square(u), 90.0 * v


def _ta_to_uv(theta, alpha):
    return np.clip(theta, 0.0, 90.0) / 90.0, np.sqrt(np.clip(alpha, 0.0, 180.0) / 180.0)


def _ta_from_uv(u, v):
    return 90.0 * u, 180.0 * np.square(v)


PARAMETRISATIONS: dict[str, Parametrisation] = {
    "hd": Parametrisation("hd", "Rusinkiewicz (theta_h, theta_d), AxF CarPaint2", MeasurementModel, _hd_to_uv, _hd_from_uv, ("theta_h", "theta_d")),
    "ta": Parametrisation("ta", "the paper's (theta, alpha)", ThetaAlphaModel, _ta_to_uv, _ta_from_uv, ("theta", "alpha")),
}


def validate_parametrisation(name: str) -> Parametrisation:
    """The registered parametrisation ``name``; a ValueError lists the valid names."""
    try:
        return PARAMETRISATIONS[name]
    except (KeyError, TypeError):
        raise ValueError(f"parametrisation: {name!r} is not one of {sorted(PARAMETRISATIONS)}") from None


def validate_resolution(resolution: int) -> int:
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise ValueError(f"resolution: must be an integer, got {resolution!r}")
    if not MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
        raise ValueError(f"resolution: {resolution} is outside {MIN_RESOLUTION}..{MAX_RESOLUTION}")
    return int(resolution)


@dataclass(frozen=True)
class TexelConflict:
    """Two merged samples whose nearest texel is the same, and how different their colours are."""

    geometries: tuple[str, str]
    texel: tuple[int, int]  # (row, column)
    delta_E_2000: float


@dataclass(frozen=True)
class TableReport:
    """Reproduction of the measurement by the table, in ΔE00 (CIEDE2000).

    ``delta_E`` is per merged sample: the table as GL samples it (:meth:`ColourTable.lookup`) at
    each measured geometry, against the gamut-mapped measurement (``Samples.Lab_mapped``: what
    any display can show; equal to the measurement in gamut), both under the sample's white.
    """

    parametrisation: str
    resolution: int
    delta_E: np.ndarray
    mean: float
    max: float
    worst_geometry: str
    conflicts: tuple[Conflict, ...]
    texel_conflicts: tuple[TexelConflict, ...]
    #: the same against every raw reading before merging: where merged readings disagree (a
    #: conflict) the table, holding their mean, is off by about half their ΔE00
    raw_mean: float = 0.0
    raw_max: float = 0.0
    raw_worst_geometry: str = ""

    def as_dict(self) -> dict:
        return {
            "parametrisation": self.parametrisation,
            "resolution": self.resolution,
            "samples": int(self.delta_E.size),
            "delta_E_mean": self.mean,
            "delta_E_max": self.max,
            "worst_geometry": self.worst_geometry,
            "raw_delta_E_mean": self.raw_mean,
            "raw_delta_E_max": self.raw_max,
            "raw_worst_geometry": self.raw_worst_geometry,
            "conflicts": [{"geometries": list(c.geometries), "delta_E": c.delta_E_2000, "at_deg": list(c.at)} for c in self.conflicts],
            "texel_conflicts": [
                {"geometries": list(c.geometries), "texel": list(c.texel), "delta_E": c.delta_E_2000} for c in self.texel_conflicts
            ],
        }


@dataclass(frozen=True)
class ColourTable:
    """A baked colour table.

    Attributes
    ----------
    data : ndarray (N, N, 3) float16
        Scene-linear RGB reflectance factor (1.0 = white diffuser, HDR kept), row = v, column = u.
    parametrisation : str
        'hd' or 'ta' (see the module docstring).
    resolution : int
        N, 32..1024.
    samples : Samples or None
        The merged measurement the table was built from (for :meth:`report`).
    conflicts : tuple of Conflict
        The source model's duplicated geometries with different colours.
    """

    data: np.ndarray
    parametrisation: str
    resolution: int
    samples: Samples | None = field(default=None, repr=False, compare=False)
    conflicts: tuple[Conflict, ...] = field(default=(), repr=False, compare=False)

    def __post_init__(self):
        validate_parametrisation(self.parametrisation)
        validate_resolution(self.resolution)
        if self.data.shape != (self.resolution, self.resolution, 3) or self.data.dtype != np.float16:
            raise ValueError(f"data: must be ({self.resolution}, {self.resolution}, 3) float16, got {self.data.shape} {self.data.dtype}")

    def coords(self, a, b) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) in [0, 1] of the table's two angles (degrees): (theta_h, theta_d) for 'hd',
        (theta, alpha) for 'ta'."""
        return PARAMETRISATIONS[self.parametrisation].to_uv(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))

    def texcoords(self, a, b) -> tuple[np.ndarray, np.ndarray]:
        """GL texture coordinates (s, t) = ((u (N-1) + 0.5) / N, (v (N-1) + 0.5) / N)."""
        u, v = self.coords(a, b)
        n = self.resolution
        return (u * (n - 1) + 0.5) / n, (v * (n - 1) + 0.5) / n

    def lookup(self, a, b) -> np.ndarray:
        """RGB that GL_LINEAR + GL_CLAMP_TO_EDGE sampling of ``data`` returns at the angles.

        Returns
        -------
        ndarray (..., 3) float64
            Bilinear mix (float32 arithmetic on the float16 texels, as the GPU does). Angles
            outside the domain clamp to the edge texels; a NaN angle samples coordinate 0
            (GL leaves it undefined; this keeps the result finite).
        """
        s, t = self.texcoords(a, b)
        n = self.resolution
        # GL: texel space x = s N - 0.5, i0 = floor(x), weight = frac(x), indices clamped
        x = np.nan_to_num(s * n - 0.5, nan=0.0)
        y = np.nan_to_num(t * n - 0.5, nan=0.0)
        i0 = np.floor(x)
        j0 = np.floor(y)
        fx = (x - i0).astype(np.float32)[..., None]
        fy = (y - j0).astype(np.float32)[..., None]
        i0 = i0.astype(np.int64)
        j0 = j0.astype(np.int64)
        i1, j1 = np.clip(i0 + 1, 0, n - 1), np.clip(j0 + 1, 0, n - 1)
        i0, j0 = np.clip(i0, 0, n - 1), np.clip(j0, 0, n - 1)
        d = self.data.astype(np.float32)
        top = d[j0, i0] * (1 - fx) + d[j0, i1] * fx
        bottom = d[j1, i0] * (1 - fx) + d[j1, i1] * fx
        return (top * (1 - fy) + bottom * fy).astype(np.float64)

    def report(self) -> TableReport:
        """Residual ΔE00 at every measured geometry, and the conflicts (see :class:`TableReport`)."""
        if self.samples is None:
            raise ValueError("samples: this table was built without its measurement; nothing to report")
        s = self.samples
        par = PARAMETRISATIONS[self.parametrisation]
        a, b = getattr(s, par.angles[0]), getattr(s, par.angles[1])
        dE = self._residual(s, a, b)
        worst = int(np.argmax(dE))
        raw = s.raw if s.raw is not None else s
        dE_raw = self._residual(raw, getattr(raw, par.angles[0]), getattr(raw, par.angles[1]))
        worst_raw = int(np.argmax(dE_raw))
        # texel conflicts: two merged samples whose nearest texel centre is the same
        u, v = self.coords(a, b)
        n = self.resolution
        col, row = np.rint(u * (n - 1)).astype(int), np.rint(v * (n - 1)).astype(int)
        texel_conflicts = []
        key = row * n + col
        order = np.argsort(key, kind="stable")
        for k0, k1 in zip(order[:-1], order[1:]):
            if key[k0] == key[k1]:
                dE_pair = float(colorimetry.delta_E_2000(s.Lab_mapped[k0], s.Lab_mapped[k1]))
                texel_conflicts.append(TexelConflict((s.names[k0], s.names[k1]), (int(row[k0]), int(col[k0])), dE_pair))
        return TableReport(
            self.parametrisation, n, dE, float(dE.mean()), float(dE.max()), s.names[worst], self.conflicts, tuple(texel_conflicts),
            float(dE_raw.mean()), float(dE_raw.max()), raw.names[worst_raw],
        )

    def _residual(self, s: Samples, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """ΔE00 of lookup() at the samples' angles against their gamut-mapped L*a*b*, each
        under its own white."""
        rgb = self.lookup(a, b)
        Lab = np.empty_like(rgb)
        whites, which = np.unique(s.white, axis=0, return_inverse=True)
        for k, xy in enumerate(whites):
            rows = which.ravel() == k
            Lab[rows] = colorimetry.linear_rgb_to_lab(rgb[rows], xy)
        return np.atleast_1d(colorimetry.delta_E_2000(Lab, s.Lab_mapped))


def _model_for(paint_or_model, par: Parametrisation) -> _ScatteredModel:
    if isinstance(paint_or_model, PaintFile):
        return par.model.from_paint(paint_or_model)
    if isinstance(paint_or_model, par.model):
        return paint_or_model
    if isinstance(paint_or_model, _ScatteredModel) and paint_or_model.paint is not None:
        # a model in the other angles: rebuild from the same paint in this table's angles
        return par.model.from_paint(paint_or_model.paint)
    raise TypeError(f"paint_or_model: needs a PaintFile or a {par.model.__name__}, got {type(paint_or_model).__name__}")


def build_colour_table(paint_or_model, parametrisation: str = "hd", resolution: int = DEFAULT_RESOLUTION) -> ColourTable:
    """Bake a paint's measurement into a colour table.

    Parameters
    ----------
    paint_or_model : PaintFile, MeasurementModel or ThetaAlphaModel
        The paint, or a model already built from it (a model in the other parametrisation's
        angles is rebuilt from its paint).
    parametrisation : {'hd', 'ta'}
    resolution : int
        N, 32..1024.

    Returns
    -------
    ColourTable
        Float16 data; values above float16's 65504 cannot occur (L* <= 1000 is Y <= 1.1e3).
    """
    par = validate_parametrisation(parametrisation)
    n = validate_resolution(resolution)
    model = _model_for(paint_or_model, par)
    c = np.linspace(0.0, 1.0, n)
    data = np.empty((n, n, 3), dtype=np.float16)
    rows = max(1, _ROWS_PER_CHUNK_POINTS // n)
    for j in range(0, n, rows):
        U, V = np.meshgrid(c, c[j : j + rows])
        a, b = par.from_uv(U, V)
        data[j : j + rows] = model._evaluate(a, b).astype(np.float16)
    return ColourTable(data, par.name, n, model.samples, model.conflicts)


# --- directional-hemispherical reflectance (the basecoat's ambient term) ----------------------

#: Viewing angles of the baked albedo: theta_o = 0 .. 90 deg in ALBEDO_SAMPLES - 1 equal steps
#: (1.4 deg); the albedo varies slowly with theta_o except toward grazing, where the Fresnel term
#: does, and the texture is read with linear filtering.
ALBEDO_SAMPLES = 64
#: Half-vector grid of :func:`directional_albedo`: columns uniform in u = sqrt(theta_h / 90 deg)
#: (the table's own axis, so the coat lobe of a 1 deg-step goniometer gets ~20 rows), azimuths
#: uniform over the half circle (isotropy gives the other half). 192 x 96 matches a 4x finer grid
#: to 2e-4 on the catalog (tests/paint/test_table.py).
ALBEDO_GRID = (192, 96)


def directional_albedo(reflectance: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
                       theta_o_deg: np.ndarray, grid: tuple[int, int] = ALBEDO_GRID) -> np.ndarray:
    """a(theta_o) = (1/pi) int R(omega_i, omega_o) cos(theta_i) d omega_i, RGB (..., 3).

    The directional-hemispherical reflectance of a reflectance factor R (1 = white diffuser, so
    a = 1 for R = 1): what the paint returns under a uniform environment of radiance 1.
    Integrated over the half vector H (omega_i = 2 (V.H) H - V, d omega_i = 4 (V.H) d omega_H),
    midpoint rule on ``grid`` = (u, phi) with u = sqrt(theta_h / 90 deg), phi over [0, pi] and
    doubled (isotropic paints). ``reflectance(N, V, L)`` takes (n, 3) unit vectors.
    """
    theta_o = np.radians(np.clip(np.asarray(theta_o_deg, dtype=np.float64), 0.0, 90.0))
    n_u, n_phi = grid
    u = (np.arange(n_u) + 0.5) / n_u
    phi = (np.arange(n_phi) + 0.5) / n_phi * np.pi
    uu, pp = np.meshgrid(u, phi, indexing="ij")
    theta_h = 0.5 * np.pi * uu * uu
    # d omega_H = sin theta_h d theta_h d phi, d theta_h = pi u du
    d_omega_h = np.sin(theta_h) * np.pi * uu * (1.0 / n_u) * (np.pi / n_phi)
    H = np.stack([np.sin(theta_h) * np.cos(pp), np.sin(theta_h) * np.sin(pp), np.cos(theta_h)], axis=-1).reshape(-1, 3)
    d_omega_h = d_omega_h.reshape(-1)
    N = np.array([0.0, 0.0, 1.0])
    out = np.zeros(theta_o.shape + (3,))
    for index in np.ndindex(theta_o.shape):
        t = theta_o[index]
        V = np.array([np.sin(t), 0.0, np.cos(t)])
        VoH = H @ V
        L = 2.0 * VoH[:, None] * H - V
        ok = (VoH > 0.0) & (L[:, 2] > 0.0)
        if not ok.any():
            continue
        R = np.asarray(reflectance(np.broadcast_to(N, L[ok].shape), np.broadcast_to(V, L[ok].shape), L[ok]), dtype=np.float64)
        w = L[ok, 2] * 4.0 * VoH[ok] * d_omega_h[ok] * 2.0 / np.pi  # x 2: phi in [pi, 2 pi]
        out[index] = np.nan_to_num(R, nan=0.0).T @ w
    return out


def basecoat_albedo(table_albedo: np.ndarray, theta_o_deg: np.ndarray, ior: float, gloss_scale: float) -> np.ndarray:
    """The albedo the ambient term multiplies: the table's a(theta_o) less the coat's share.

    The table holds everything the goniometer saw, the coat's mirror lobe included; under
    environment light the coat is the separate clearcoat term k_gloss F_coat(theta) Env, whose
    value under a uniform environment of radiance 1 is k_gloss F_coat(theta). Subtracting it
    keeps the total under a uniform environment at exactly the table's a(theta_o) (nothing
    counted twice); clamped at 0 where a table's lobe holds less than the Fresnel share.
    """
    from .truth.fresnel import fresnel_dielectric

    F = fresnel_dielectric(np.cos(np.radians(np.asarray(theta_o_deg, dtype=np.float64))), ior)
    return np.maximum(np.asarray(table_albedo, dtype=np.float64) - gloss_scale * np.asarray(F)[..., None], 0.0)


def albedo_angles(samples: int = ALBEDO_SAMPLES) -> np.ndarray:
    """theta_o (degrees) of the baked albedo's texels: 0 .. 90 in ``samples - 1`` steps."""
    return np.linspace(0.0, 90.0, samples)


def table_reflectance(table: ColourTable) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """R(N, V, L) of a baked table as the GPU samples it (:meth:`ColourTable.lookup`)."""
    from .geometry import angles_from_vectors

    def reflectance(N, V, L):
        ang = angles_from_vectors(N, V, L)
        if table.parametrisation == "ta":
            return table.lookup(ang.theta, ang.alpha)
        return table.lookup(ang.theta_h, ang.theta_d)

    return reflectance


def bake_albedo(table: ColourTable, ior: float, gloss_scale: float, samples: int = ALBEDO_SAMPLES) -> np.ndarray:
    """(samples, 3) float32: the basecoat albedo at :func:`albedo_angles` (row = theta_o), from
    the table in its own parametrisation."""
    theta_o = albedo_angles(samples)
    a = directional_albedo(table_reflectance(table), theta_o)
    return basecoat_albedo(a, theta_o, ior, gloss_scale).astype(np.float32)
