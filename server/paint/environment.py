"""The environment the clearcoat reflects: equirectangular radiance, sphere map, cube map, DOI blur.

Conventions
===========
World frame of ``server/scene.py``: metres, +Y up, the car's front toward +Z. An environment is an
equirectangular float32 linear-RGB map (H, W, 3) with W = 2H, row 0 at the zenith (as an image
file is stored). A unit direction d maps to

    u = 0.5 + atan2(d_x, -d_z) / (2 pi)      (column; -Z at the centre, +X at u = 0.75)
    v = acos(d_y) / pi                      (row; 0 = straight up)

with pixel centres at ((i + 0.5) / W, (j + 0.5) / H); lookups are bilinear, wrapping in u and
clamped in v. Radiance is scene-linear (DESIGN sec. 2): a white diffuser under a uniform
environment of radiance 1 has value 1.

Cube maps are (6, size, size, 3) in GL face order +X, -X, +Y, -Y, +Z, -Z with the GL orientation
(OpenGL 4.5 spec, table 8.19): row index = t, column index = s, texel centres at (i + 0.5) / size;
they upload as is (``ctx.texture_cube``) and are sampled with the world-space direction.

Sphere maps follow GL_SPHERE_MAP (OpenGL 1.4 spec sec. 2.11.4): for the eye-space reflection
vector R, m = 2 sqrt(R_x^2 + R_y^2 + (R_z + 1)^2), s = R_x / m + 1/2, t = R_y / m + 1/2 (row = t).
The eye looks down -Z, so R = (0, 0, -1) (reflection straight away from the viewer) is the
singular direction: it is the whole rim of the disk. :func:`sphere_map_coords` sends it to the rim
point (1, 1/2), and texels outside the disk hold its radiance, so nothing there is NaN.

DOI blur
========
The clearcoat's DOI widens the reflection into a Gaussian lobe of std dev ``blur_rad`` (angle on
the sphere): :meth:`Environment.blurred` convolves the map with it, a separable pair on the
equirect map (along meridians, then along each parallel with the width divided by sin(polar
angle), through the poles by reflection), then restores the solid-angle-weighted mean of every
channel exactly, so a blurred map carries the same energy. The renderer uploads one cube map per
blur in use (``server.render.passes.resources.EnvironmentGPU``), from :meth:`Environment.radiance`,
the lookup the reference evaluator samples too.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import hdr

#: Widest map kept in memory; larger .hdr files are box-downsampled by powers of two.
MAX_WIDTH_PX = 2048
BUILTIN_ENVIRONMENTS = ("showroom", "overcast", "low-sun", "night")


def cct_to_linear_rgb(cct_K: float) -> np.ndarray:
    """:func:`server.paint.colorimetry.cct_to_linear_rgb`, imported when a preset is first built:
    colour-science and scipy cost a process ~60 MiB (issue 16, memory), and the server process
    imports this module for the environments' names only (tests/test_lazy_imports.py)."""
    from .colorimetry import cct_to_linear_rgb as convert

    return convert(cct_K)


# --- direction <-> map coordinates ---------------------------------------------------------------


def _normalize(v: np.ndarray) -> np.ndarray:
    # an infinite component is that axis (1e30 squares without overflow); NaN counts as 0
    v = np.nan_to_num(np.asarray(v, dtype=np.float64), nan=0.0, posinf=1e30, neginf=-1e30)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    out = np.divide(v, n, out=np.zeros_like(v), where=n > 0)
    out[..., 1] = np.where(n[..., 0] > 0, out[..., 1], 1.0)  # zero vector -> up, never NaN
    return out


def equirect_uv(directions: np.ndarray) -> np.ndarray:
    """(u, v) in [0, 1] of directions (..., 3) (module docstring)."""
    d = _normalize(directions)
    u = 0.5 + np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi)
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    return np.stack([u, v], axis=-1)


def equirect_directions(height: int, width: int | None = None) -> np.ndarray:
    """Unit directions of the pixel centres of an equirect map, (height, width, 3)."""
    width = width or 2 * height
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi = (u - 0.5) * 2.0 * np.pi
    theta = v * np.pi
    st = np.sin(theta)[:, None]
    return np.stack(
        [st * np.sin(phi)[None, :], np.broadcast_to(np.cos(theta)[:, None], (height, width)), -st * np.cos(phi)[None, :]],
        axis=-1,
    )


def _bilinear_equirect(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    x = uv[..., 0] * w - 0.5
    y = np.clip(uv[..., 1] * h - 0.5, 0.0, h - 1.0)
    x0 = np.floor(x)
    y0 = np.minimum(np.floor(y), h - 2) if h > 1 else np.zeros_like(y)
    tx, ty = (x - x0)[..., None], (y - y0)[..., None]
    x0 = x0.astype(np.int64) % w
    x1 = (x0 + 1) % w
    y0 = y0.astype(np.int64)
    y1 = np.minimum(y0 + 1, h - 1)
    return (img[y0, x0] * (1 - tx) * (1 - ty) + img[y0, x1] * tx * (1 - ty)
            + img[y1, x0] * (1 - tx) * ty + img[y1, x1] * tx * ty)


def cube_directions(size: int) -> np.ndarray:
    """Unit directions of the texel centres of a GL cube map, (6, size, size, 3), [face, t, s]."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")  # [t, s]
    one = np.ones_like(sc)
    faces = [
        (one, -tc, -sc),    # +X: sc = -z, tc = -y
        (-one, -tc, sc),    # -X: sc = +z, tc = -y
        (sc, one, tc),      # +Y: sc = +x, tc = +z
        (sc, -one, -tc),    # -Y: sc = +x, tc = -z
        (sc, -tc, one),     # +Z: sc = +x, tc = -y
        (-sc, -tc, -one),   # -Z: sc = -x, tc = -y
    ]
    d = np.stack([np.stack(f, axis=-1) for f in faces])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def cube_texel_solid_angle(size: int) -> np.ndarray:
    """Solid angle (sr) of each texel of one cube face, (size, size); six faces sum to 4 pi."""
    edges = np.linspace(-1.0, 1.0, size + 1)

    def area(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        # solid angle of the face rectangle from the centre to (x, y) (Driscoll's closed form)
        return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))

    x0, x1 = edges[None, :-1], edges[None, 1:]
    y0, y1 = edges[:-1, None], edges[1:, None]
    return area(x1, y1) - area(x0, y1) - area(x1, y0) + area(x0, y0)


def sphere_map_coords(R_eye: np.ndarray) -> np.ndarray:
    """(s, t) of GL_SPHERE_MAP for eye-space reflection vectors (..., 3); no NaN at R = (0, 0, -1).

    Where m < 1e-6 (within ~1e-6 rad of the singular direction) the rim point (1, 1/2) is returned.
    """
    R = _normalize(R_eye)
    m = 2.0 * np.sqrt(R[..., 0] ** 2 + R[..., 1] ** 2 + (R[..., 2] + 1.0) ** 2)
    singular = m < 1e-6
    m_safe = np.where(singular, 1.0, m)
    s = np.where(singular, 1.0, R[..., 0] / m_safe + 0.5)
    t = np.where(singular, 0.5, R[..., 1] / m_safe + 0.5)
    return np.stack([s, t], axis=-1)


def sphere_map_directions(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Eye-space reflection vectors of the sphere-map texel centres (size, size, 3) [t, s], and
    the mask of texels inside the disk. Outside the disk the vector is (0, 0, -1)."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    y, x = np.meshgrid(c, c, indexing="ij")
    r2 = x * x + y * y
    inside = r2 < 1.0
    nz = np.sqrt(np.maximum(1.0 - r2, 0.0))
    # orthographic eye: the sphere normal n = (x, y, nz) reflects the view ray (0, 0, -1) into
    # R = (0, 0, -1) + 2 nz n, the inverse of the GL formula (m = 4 nz, s = n_x / 2 + 1/2)
    R = np.stack([2 * nz * x, 2 * nz * y, 2 * nz * nz - 1.0], axis=-1)
    R[~inside] = (0.0, 0.0, -1.0)
    return R, inside


# --- blur -----------------------------------------------------------------------------------


def _row_weights(h: int) -> np.ndarray:
    # solid angle of an equirect row (per pixel, up to the constant 2 pi^2 / (W H))
    theta = (np.arange(h) + 0.5) / h * np.pi
    return np.sin(theta)


def _energy(img: np.ndarray) -> np.ndarray:
    """Solid-angle-weighted mean radiance per channel of an equirect map."""
    w = _row_weights(img.shape[0])
    return np.einsum("h,hwc->c", w, img.astype(np.float64)) / (w.sum() * img.shape[1])


def _downsample(img: np.ndarray, factor: int) -> np.ndarray:
    h, w, c = img.shape
    return img.reshape(h // factor, factor, w // factor, factor, c).mean(axis=(1, 3))


def blur_equirect(img: np.ndarray, sigma_rad: float) -> np.ndarray:
    """Equirect map convolved with a Gaussian lobe of std dev ``sigma_rad`` on the sphere.

    Works at the coarsest power-of-two reduction whose pixel is at most sigma / 2 (so the result
    may be smaller than ``img``); the solid-angle-weighted mean per channel is preserved exactly.
    """
    img = np.asarray(img, dtype=np.float64)
    if sigma_rad <= 0.0:
        return img.copy()
    target = _energy(img)
    h = img.shape[0]
    factor = 1
    while h // (2 * factor) >= 16 and np.pi / (h // (2 * factor)) <= sigma_rad / 2.0 and h % (2 * factor) == 0:
        factor *= 2
    work = _downsample(img, factor) if factor > 1 else img
    hw, ww = work.shape[:2]
    sigma_px = sigma_rad / (np.pi / hw)
    # along meridians: pad through each pole with the row mirrored and turned half a revolution
    pad = int(min(hw, np.ceil(4.0 * sigma_px) + 1))
    top = np.roll(work[:pad][::-1], ww // 2, axis=1)
    bottom = np.roll(work[-pad:][::-1], ww // 2, axis=1)
    tall = np.concatenate([top, work, bottom], axis=0)
    from scipy.ndimage import gaussian_filter1d  # imported here: see cct_to_linear_rgb

    out = gaussian_filter1d(tall, sigma_px, axis=0, mode="nearest", truncate=4.0)[pad : pad + hw]
    # along parallels (periodic): the same angle is sigma / sin(theta) columns
    theta = (np.arange(hw) + 0.5) / hw * np.pi
    sigma_cols = sigma_px * (ww / (2.0 * hw)) / np.maximum(np.sin(theta), 1e-6)
    k = np.fft.rfftfreq(ww)  # cycles per column
    transfer = np.exp(-2.0 * (np.pi * k[None, :] * sigma_cols[:, None]) ** 2)
    out = np.fft.irfft(np.fft.rfft(out, axis=1) * transfer[:, :, None], n=ww, axis=1)
    out = np.maximum(out, 0.0)
    got = _energy(out)
    scale = np.divide(target, got, out=np.ones_like(target), where=got > 0)
    return out * scale


# --- the environment -----------------------------------------------------------------------------


class Environment:
    """An equirectangular linear-RGB environment with cached blurs, cube, sphere maps.

    Parameters
    ----------
    equirect : ndarray (H, 2H, 3)
        Scene-linear radiance, finite, >= 0 (negative and NaN values are refused).
    name : str
    rebuild : callable, optional
        Returns the same map again, bit for bit (a procedural preset's generator): with one,
        :meth:`release_map` may free the map, and :attr:`equirect` rebuilds it on next use.
    """

    def __init__(self, equirect: np.ndarray, name: str = "environment", rebuild: Callable[[], np.ndarray] | None = None):
        img = np.asarray(equirect, dtype=np.float32)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"{name}: equirect must be (H, W, 3), got shape {img.shape}")
        h, w = img.shape[:2]
        if w != 2 * h or h < 2:
            raise ValueError(f"{name}: equirect must be twice as wide as high (at least 4x2), got {w}x{h}")
        if not np.isfinite(img).all() or (img < 0).any():
            raise ValueError(f"{name}: radiance must be finite and non-negative")
        self._equirect: np.ndarray | None = img
        self._rebuild = rebuild
        self.name = name
        self._blurred_cache: dict[float, np.ndarray] = {}
        self._lock = threading.RLock()  # equirect's rebuild runs inside blurred()'s hold
        self._irradiance_table: np.ndarray | None = None
        self._digest: str | None = None

    @property
    def digest(self) -> str:
        """:func:`map_digest` of the map (computed once)."""
        if self._digest is None:
            self._digest = map_digest(self.equirect)
        return self._digest

    @property
    def equirect(self) -> np.ndarray:
        """The map (H, 2H, 3) float32; rebuilt here after :meth:`release_map`."""
        img = self._equirect
        if img is None:
            with self._lock:
                img = self._equirect
                if img is None:
                    assert self._rebuild is not None  # released only where there is a rebuild
                    img = self._equirect = np.asarray(self._rebuild(), dtype=np.float32)
        return img

    def release_map(self) -> bool:
        """Free the map if it can be rebuilt (``rebuild``); True if it was freed. What a
        renderer calls for the environments it is not showing (issue 16, memory: 6 MiB a
        built-in, read only to build a cube for a DOI blur not built yet)."""
        with self._lock:
            if self._rebuild is None or self._equirect is None:
                return False
            self._equirect = None
            return True

    # ---- constructors
    @classmethod
    def from_hdr(cls, path: str | Path, max_width: int = MAX_WIDTH_PX) -> "Environment":
        """Load an equirectangular Radiance .hdr (2:1), box-downsampled to at most ``max_width``."""
        img = hdr.read_hdr(path)
        h, w = img.shape[:2]
        if w != 2 * h:
            raise hdr.HDRFormatError(f"{path}: {w}x{h} is not an equirectangular map (width must be 2 x height)")
        while img.shape[1] > max_width and img.shape[0] % 2 == 0:
            img = _downsample(img, 2).astype(np.float32)
        bad = ~np.isfinite(img)
        if bad.any():
            raise hdr.HDRFormatError(f"{path}: {int(bad.sum())} pixel values are not finite")
        return cls(img, name=Path(path).stem)

    def drop_caches(self) -> None:
        """Forget the blurred maps and the irradiance table (rebuilt on next use, the same
        values): what a renderer calls when it evicts this environment (issue 16, memory)."""
        with self._lock:
            self._blurred_cache.clear()
            self._irradiance_table = None

    # ---- lookups
    def blurred(self, blur_rad: float, keep: bool = True) -> np.ndarray:
        """The equirect map blurred by a lobe of ``blur_rad`` (cached per value, up to 8;
        ``keep`` False: a blur not cached yet is computed and not cached, the same values)."""
        key = round(float(np.nan_to_num(blur_rad, nan=0.0, posinf=np.pi)), 9)
        if key <= 0.0:
            return self.equirect
        with self._lock:  # the GL thread and request threads share environments
            img = self._blurred_cache.get(key)
            if img is not None:
                return img
            img = blur_equirect(self.equirect, key).astype(np.float32)
            if keep:
                if len(self._blurred_cache) >= 8:
                    self._blurred_cache.pop(next(iter(self._blurred_cache)))
                self._blurred_cache[key] = img
            return img

    def radiance(self, directions: np.ndarray, blur_rad: float = 0.0, keep: bool = True) -> np.ndarray:
        """Radiance arriving from ``directions`` (..., 3), scene-linear float64 (..., 3).

        Bilinear lookup of the map convolved with exactly ``blur_rad`` (Gaussian lobe std dev,
        radians; 0 = the map itself): the reference evaluator's environment term. ``keep``
        False does not cache a blur computed for the call (:meth:`blurred`): what a renderer
        asks when it uploads the result once (a full-size blur is 6 MiB, issue 16, memory).
        """
        img = self.blurred(blur_rad, keep)  # float32 texels, float64 weights: a float64 result
        return _bilinear_equirect(img, equirect_uv(directions)).astype(np.float64)

    def cube_map(self, size: int = 256, blur_rad: float = 0.0, supersample: int | None = None) -> np.ndarray:
        """GL cube map (6, size, size, 3) float32 (face order and orientation: module docstring).

        Each texel averages ``supersample`` x ``supersample`` lookups spread over it (a box
        filter, so a cube coarser than the map keeps its energy). Default: enough lookups to
        step no farther than one pixel of the (blurred) map, 1 when the blur already spans a
        texel, at most 4.
        """
        if supersample is None:
            texel = (np.pi / 2.0) / size
            img = self.blurred(blur_rad)
            pixel = np.pi / img.shape[0]
            supersample = 1 if blur_rad >= texel else int(np.clip(np.ceil(texel / pixel - 1e-9), 1, 4))
        n = int(supersample)
        L = self.radiance(cube_directions(size * n), blur_rad)
        if n > 1:
            L = L.reshape(6, size, n, size, n, 3).mean(axis=(2, 4))
        return L.astype(np.float32)

    def sphere_map(self, size: int = 256, view_rotation: np.ndarray | None = None, blur_rad: float = 0.0) -> np.ndarray:
        """The paper's sphere map (size, size, 3) float32 for a camera orientation.

        ``view_rotation`` is the world-to-eye rotation (3x3, rows = the camera's right, up and
        backward axes in world coordinates; identity: the camera looks down -Z). Texel [t, s]
        holds the radiance from world direction ``view_rotation.T @ R_eye(s, t)``.
        """
        M = np.eye(3) if view_rotation is None else np.asarray(view_rotation, dtype=np.float64)
        if M.shape != (3, 3) or not np.isfinite(M).all():
            raise ValueError("view_rotation: must be a finite 3x3 rotation matrix")
        R_eye, _ = sphere_map_directions(size)
        return self.radiance(R_eye @ M, blur_rad).astype(np.float32)

    def mean_radiance(self) -> np.ndarray:
        """Solid-angle-weighted mean radiance per channel (the white-furnace value)."""
        return _energy(self.equirect)

    def irradiance(self, normals: np.ndarray) -> np.ndarray:
        """E(N) / pi (..., 3) for unit normals: the exact cosine integral of the map, tabulated once
        on a normal grid of :data:`IRRADIANCE_TABLE_HEIGHT` rows and looked up bilinearly (the
        reference evaluator's ambient irradiance; the renderer samples a cube of the same values,
        ``EnvironmentGPU.irradiance_cube``)."""
        table = self._irradiance_table
        if table is None:
            table = self._irradiance_table = irradiance_table(self.equirect)
        return _bilinear_equirect(table, equirect_uv(normals))


# --- procedural presets ---------------------------------------------------------------------------


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _box(x: np.ndarray, lo: float, hi: float, soft: float) -> np.ndarray:
    """1 inside [lo, hi], 0 outside, smooth edges ``soft`` wide (anti-aliased panel edges)."""
    return _smoothstep(lo - soft, lo + soft, x) * (1.0 - _smoothstep(hi - soft, hi + soft, x))


def _showroom(d: np.ndarray, px_rad: float) -> np.ndarray:
    """A car studio seen from the car's centre, 0.6 m above the floor of a 18 x 24 x 6 m room."""
    eye_y, half_x, half_z, ceiling = 0.6, 9.0, 12.0, 6.0
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    big = 1e9
    with np.errstate(divide="ignore", invalid="ignore"):
        t_x = np.where(np.abs(dx) > 1e-9, half_x / np.abs(dx), big)
        t_z = np.where(np.abs(dz) > 1e-9, half_z / np.abs(dz), big)
        t_y = np.where(dy > 1e-9, (ceiling - eye_y) / dy, np.where(dy < -1e-9, eye_y / -dy, big))
    t = np.minimum(np.minimum(t_x, t_z), t_y)
    p = d * t[..., None]
    py = p[..., 1] + eye_y  # height above the floor
    # panel edges soft over +-1 pixel of the map (angle x distance): anti-aliased at any width
    soft = np.maximum(px_rad, np.radians(0.3)) * t
    white = np.ones(3)
    warm = cct_to_linear_rgb(4500.0)
    out = np.zeros(d.shape)
    # walls: light grey, brighter low (bounce from the floor), a cove blends them into the floor
    floor_col = 0.09 + 0.10 * np.exp(-(p[..., 0] ** 2 + p[..., 2] ** 2) / 20.0)  # pool of light under the car
    wall_col = 0.24 - 0.10 * _smoothstep(0.0, ceiling, py)
    cove = _smoothstep(0.0, 1.5, py)
    on_floor = (t_y <= np.minimum(t_x, t_z)) & (dy < 0)
    on_ceiling = (t_y <= np.minimum(t_x, t_z)) & (dy > 0)
    base = np.where(on_floor, floor_col, np.where(on_ceiling, 0.05, (1 - cove) * 0.12 + cove * wall_col))
    out += base[..., None] * white
    # overhead: three strip softboxes along the car, 1 m wide, 9 m long, radiance 4 (calibrated
    # against the lights: a white diffuser facing up gets E_env / pi ~ 0.9 from the room, about
    # what the key light gives it; at radiance 15 it got 3.1 and every bonnet clipped)
    strips = sum(_box(p[..., 0], x - 0.5, x + 0.5, soft) for x in (-2.2, 0.0, 2.2)) * _box(p[..., 2], -4.5, 4.5, soft)
    out += (on_ceiling * strips * 4.0)[..., None] * white
    # side walls: strip softboxes 8 m long, 3.8..4.8 m high (20-26 deg up from the car), radiance
    # 2.5. A bonnet seen from 10-12 deg up (the default and wipe cameras) mirrors the side wall at
    # that elevation and 80 deg incidence, where F_coat = 0.39: the 10 x 3 m panels of radiance 8
    # (1.2..4.2 m) this preset had filled the whole reflection at 3.1 (flat white bonnets); up here
    # the bonnet mirrors the grey wall and the strip shows where the bonnet curves toward the camera
    on_side = (t_x < np.minimum(t_y, t_z))
    side = _box(p[..., 2], -4.0, 4.0, soft) * _box(py, 3.8, 4.8, soft)
    out += (on_side * side * 2.5)[..., None] * white
    # front and back walls: a warmer 6 m panel each, radiance 5
    on_end = (t_z < np.minimum(t_y, t_x))
    end = _box(p[..., 0], -3.0, 3.0, soft) * _box(py, 1.0, 4.0, soft)
    out += (on_end * end * 5.0)[..., None] * warm
    return out


def _overcast(d: np.ndarray, px_rad: float) -> np.ndarray:
    """CIE standard overcast sky, L = Lz (1 + 2 sin(elevation)) / 3 (Moon & Spencer 1942), Lz = 1.5."""
    el = np.arcsin(np.clip(d[..., 1], -1, 1))
    sky = 1.5 * (1.0 + 2.0 * np.sin(np.maximum(el, 0.0))) / 3.0
    ground = 0.12  # grey ground of albedo ~0.2 under that sky
    mix = _smoothstep(-0.03, 0.03, el)  # soft horizon, +-1.7 deg
    lum = mix * sky + (1 - mix) * ground
    return lum[..., None] * cct_to_linear_rgb(6800.0)


def _low_sun(d: np.ndarray, px_rad: float) -> np.ndarray:
    """Clear evening sky with the sun 8 deg up at azimuth 60 deg (disk enlarged to 1.5 deg radius
    so a 1024-wide map resolves it; radiance 400 keeps its irradiance ~ 0.27 E0)."""
    el = np.arcsin(np.clip(d[..., 1], -1, 1))
    sun_dir = np.array([np.cos(np.radians(8)) * np.sin(np.radians(60)), np.sin(np.radians(8)), np.cos(np.radians(8)) * np.cos(np.radians(60))])
    gamma = np.arccos(np.clip(d @ sun_dir, -1, 1))
    zen = np.clip(np.sin(np.maximum(el, 0.0)), 0, 1)
    sky = 0.9 * ((1 - zen) ** 3)[..., None] * cct_to_linear_rgb(3500.0) + 0.35 * cct_to_linear_rgb(12000.0)
    sky = sky * (1.0 + 3.0 * np.exp(-gamma / np.radians(12.0)))[..., None]  # aureole
    disk = (1.0 - _smoothstep(np.radians(1.3), np.radians(1.7), gamma)) * 400.0
    sky = sky + disk[..., None] * cct_to_linear_rgb(3200.0)
    ground = 0.08 * cct_to_linear_rgb(3500.0)
    mix = _smoothstep(-0.02, 0.02, el)[..., None]
    return mix * sky + (1 - mix) * ground


def _night(d: np.ndarray, px_rad: float) -> np.ndarray:
    """Dark sky, a distant skyline and eight sodium street lamps (2000 K, 1 deg disks, radiance 40)."""
    el = np.arcsin(np.clip(d[..., 1], -1, 1))
    az = np.arctan2(d[..., 0], d[..., 2])
    out = 0.004 * cct_to_linear_rgb(12000.0) * (1 + 0.0 * el)[..., None]
    skyline = _box(el, -0.01, 0.04 + 0.02 * np.sin(7 * az) ** 2, 0.005)
    out = out + (skyline * 0.015)[..., None] * cct_to_linear_rgb(3000.0)
    lamps = np.zeros(el.shape)
    for k in range(8):
        a = np.radians(22.5 + 45.0 * k)
        e = np.radians(14.0)
        c = np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
        g = np.arccos(np.clip(d @ c, -1, 1))
        lamps += (1.0 - _smoothstep(np.radians(0.8), np.radians(1.2), g)) * 40.0 + 0.4 * np.exp(-g / np.radians(4.0))
    out = out + lamps[..., None] * cct_to_linear_rgb(2000.0)
    ground = 0.01 * cct_to_linear_rgb(2500.0)
    mix = _smoothstep(-0.02, 0.0, el)[..., None]
    return mix * out + (1 - mix) * ground


_PRESETS = {"showroom": _showroom, "overcast": _overcast, "low-sun": _low_sun, "night": _night}


def list_builtin_environments() -> list[str]:
    """Names of the procedural presets the web page offers."""
    return list(BUILTIN_ENVIRONMENTS)


@functools.lru_cache(maxsize=8)
def builtin(name: str, width: int = 1024) -> Environment:
    """A procedural preset (cached): 'showroom', 'overcast', 'low-sun' or 'night'."""
    if name not in _PRESETS:
        raise ValueError(f"environment: unknown preset {name!r}; valid: {', '.join(BUILTIN_ENVIRONMENTS)}")
    if width < 8 or width > MAX_WIDTH_PX or width % 2:
        raise ValueError(f"width: must be even and in [8, {MAX_WIDTH_PX}], got {width}")
    return Environment(_preset_map(name, width), name=name, rebuild=functools.partial(_preset_map, name, width))


def _preset_map(name: str, width: int) -> np.ndarray:
    height = width // 2
    return np.maximum(_PRESETS[name](equirect_directions(height, width), np.pi / height), 0.0).astype(np.float32)


def showroom(width: int = 1024) -> Environment:
    """The default environment: a car studio (softbox strips overhead and at the sides, grey
    walls 0.1-0.25, a floor with a soft cove; softboxes 3-5)."""
    return builtin("showroom", width)


@functools.lru_cache(maxsize=8)
def _hdr_cached(path: str, mtime_ns: int, max_width: int) -> Environment:
    return Environment.from_hdr(path, max_width)


def load_environment(name_or_path: str | Path, width: int = 1024) -> Environment:
    """A preset by name, or any equirectangular .hdr file by path (cached by path and mtime)."""
    s = str(name_or_path)
    if s in _PRESETS:
        return builtin(s, width)
    path = Path(s)
    if path.suffix.lower() not in (".hdr", ".pic"):
        raise ValueError(f"environment: {s!r} is neither a preset ({', '.join(BUILTIN_ENVIRONMENTS)}) nor a .hdr file")
    if not path.is_file():
        raise FileNotFoundError(f"environment: no such file {s}")
    return _hdr_cached(str(path.resolve()), path.stat().st_mtime_ns, MAX_WIDTH_PX)


# --- diffuse irradiance (the basecoat's ambient term) ----------------------------------------

#: Equirect height the irradiance is computed from: irradiance is a cosine-weighted integral, so a
#: box-downsampled map (which keeps every texel's energy) changes it by well under 0.1 % at 64 rows
#: (tests/paint/test_environment.py compares against the full map).
IRRADIANCE_SOURCE_HEIGHT = 64
#: Rows of the brute-force irradiance table of the reference evaluator (normals on an equirect
#: grid, bilinear between them); irradiance varies on the scale of the cosine lobe, so 64 rows
#: (2.8 deg) interpolate it to ~1e-4 relative.
IRRADIANCE_TABLE_HEIGHT = 64
def _equirect_solid_angles(height: int, width: int) -> np.ndarray:
    """Exact solid angle (sr) of each row's pixels of an equirect map, (height,); sums to 4 pi / width per column."""
    edges = np.linspace(0.0, np.pi, height + 1)
    return (np.cos(edges[:-1]) - np.cos(edges[1:])) * (2.0 * np.pi / width)


def _irradiance_source(img: np.ndarray, height: int = IRRADIANCE_SOURCE_HEIGHT) -> np.ndarray:
    img = np.asarray(img, dtype=np.float64)
    factor = 1
    while img.shape[0] // (2 * factor) >= height and img.shape[0] % (2 * factor) == 0:
        factor *= 2
    return _downsample(img, factor) if factor > 1 else img


def map_digest(equirect: np.ndarray) -> str:
    """A key of a map's content (shape and float32 texels)."""
    import hashlib

    img = np.ascontiguousarray(equirect, dtype=np.float32)
    h = hashlib.sha1(str(img.shape).encode())
    h.update(img.tobytes())
    return h.hexdigest()


def disk_cached(what: str, digest: str, code: str, build, dtype=np.float32) -> np.ndarray:
    """``build()`` (an array of ``dtype``) cached on disk per map ``digest``, ``what`` (the
    parameters) and the code version of module ``code`` (the builder's); lossless .npy files in
    the floor bake cache (``$CLEARCOAT_STAGE_CACHE_DIR``, default ``<data dir>/cache/stage``,
    bounded with it). What is built from an environment map alone, whatever the camera: the
    irradiance table here, the renderer's cube maps (server/render/passes/resources.py). A
    folder that cannot be written costs the build each time, never correctness."""
    import hashlib

    from server import paths
    from server.codehash import code_version

    key = hashlib.sha1(f"{what}|{digest}|{code_version(code)}".encode()).hexdigest()[:24]
    path = paths.cache_dir("CLEARCOAT_STAGE_CACHE_DIR", "cache", "stage") / f"env-{key}.npy"
    if path.is_file():
        try:
            value = np.load(path)
            if value.dtype == dtype:
                paths.touch(path)
                return value
        except (OSError, ValueError):
            pass
    value = np.asarray(build(), dtype)
    paths.store_cached(path, lambda f: np.save(f, value),
                       paths.max_bytes("CLEARCOAT_STAGE_CACHE_MAX_BYTES", paths.STAGE_CACHE_MAX_BYTES), "*.npy")
    return value


def irradiance_table(equirect: np.ndarray, height: int = IRRADIANCE_TABLE_HEIGHT) -> np.ndarray:
    """The brute-force irradiance (:func:`brute_force_irradiance`) on the normals of a
    (height, 2 height) equirect grid, (height, 2 height, 3) float64, cached on disk
    (:func:`disk_cached`): 64 x 128 normals against every source texel took 2.0 s
    (loaded 2-core EPYC) of the first frame under an environment, on every environment or light
    preset switch of a server whose warm-up had not built it yet (issue 16); a hit is ~1 ms."""
    img = np.ascontiguousarray(equirect, dtype=np.float32)
    return disk_cached(f"irradiance|{height}", map_digest(img), __name__,
                       lambda: brute_force_irradiance(img, equirect_directions(height, 2 * height)), np.float64)


def brute_force_irradiance(equirect: np.ndarray, normals: np.ndarray, chunk: int = 512) -> np.ndarray:
    """E(N) / pi for unit normals (..., 3): the cosine-weighted integral of the map over each
    normal's hemisphere, summed over every texel (no approximation beyond the source texels).
    ``chunk`` normals at a time: 512 (a 32 MiB cosine block against 64 x 128 source texels) gives
    the same values as 2048 bit for bit in 0.63x the time (1253 -> 784 ms, loaded machine)."""
    img = _irradiance_source(equirect)
    h, w = img.shape[:2]
    dirs = equirect_directions(h, w).reshape(-1, 3)
    weighted = (img * _equirect_solid_angles(h, w)[:, None, None]).reshape(-1, 3) / np.pi
    n = _normalize(normals).reshape(-1, 3)
    out = np.empty((n.shape[0], 3))
    for start in range(0, n.shape[0], chunk):
        cos = np.maximum(n[start:start + chunk] @ dirs.T, 0.0)
        out[start:start + chunk] = cos @ weighted
    return out.reshape(np.shape(normals)[:-1] + (3,))
