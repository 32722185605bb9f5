"""GPU copies of a paint's textures and of an environment, uploaded once and cached.

The paint side reads :class:`server.paint.bake.PaintTextures` (``.table``, ``.flakes``,
``.peel``, ``.coat``, ``.albedo``); what the planner needs of a paint (flake population, peel
wavelength) is read from the same bake by :func:`server.plan.assets.paint_info`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import moderngl
import numpy as np

from server.paint.environment import Environment
from server.paint.sparkle import SparkleParams

#: GL_TEXTURE_MAX_ANISOTROPY. 1 (off): llvmpipe's anisotropic filter costs ~40x the fill of a
#: peel-textured car (measured 3.0 s vs 0.08 s a 320x240 frame, 2-core CPU, llvmpipe), and the
#: peel normal map is smooth at the texel scale, so trilinear filtering loses nothing visible.
ANISOTROPY = 1.0
#: Cube-map face size limits for the environment: 256 resolves a sharp showroom to about
#: 0.35 deg a texel; 32 is enough once the DOI blur spans several texels.
ENV_CUBE_MAX = 256
ENV_CUBE_MIN = 32
#: Face size of the irradiance cube (the ambient term): irradiance is the map convolved with a
#: cosine lobe 180 deg wide, so 32 texels a face (2.8 deg) interpolate it bilinearly to ~1e-4.
IRRADIANCE_CUBE_SIZE = 32

#: Storage formats of the environment's cubes: name -> GL internal format (None: moderngl's
#: RGB32F for dtype 'f4'). Texels are computed in float32 and converted by GL at upload.
#: Bytes a texel as llvmpipe stores them (measured: PSS of 8 cubes of 256 texels a face):
#: RGB32F 12, RGB16F 8 (kept with a fourth channel), RGB9_E5 4 (a 9-bit mantissa a channel and
#: one 5-bit exponent shared by the three; 65408 at most, like half floats' 65504).
ENV_CUBE_FORMATS = {"rgb32f": None, "rgb16f": 0x881B, "rgb9e5": 0x8C3D}
#: Bytes a texel of each format as llvmpipe stores it (measured, above; tools/memory_probe.py's census).
ENV_CUBE_TEXEL_BYTES = {"rgb32f": 12, "rgb16f": 8, "rgb9e5": 4}
#: The format used: RGB9_E5, a third of RGB32F's storage (25 MiB less for the four built-in
#: environments' 16 cubes) for ΔE00 <= 0.043 mean, 0.088 p95 on the painted pixels of a still
#: frame against RGB32F cubes (tools/env_cube_error.py, every built-in environment; RGB16F: 0.015,
#: 0.049 for 12 MiB less). docs/page-speed.md sec. 4, tests/render/test_env_cube_format.py.
ENV_CUBE_FORMAT = "rgb9e5"
#: Largest value both half floats (65504) and RGB9_E5 (65408) hold: texels above are clamped here
#: rather than left to the upload's conversion (inf in a half float; the built-in low sun peaks at ~680).
ENV_CUBE_MAX_RADIANCE = 65408.0


def env_cube_texture(ctx: moderngl.Context, size: int, rgb: np.ndarray, fmt: str | None = None) -> moderngl.TextureCube:
    """A (6, size, size, 3) scene-linear radiance cube uploaded in :data:`ENV_CUBE_FORMAT` (or
    ``fmt``, one of :data:`ENV_CUBE_FORMATS`), bilinear, non-finite and negative texels as 0."""
    name = ENV_CUBE_FORMAT if fmt is None else fmt
    if name not in ENV_CUBE_FORMATS:
        raise ValueError(f"environment cube format {name!r}: must be one of {', '.join(ENV_CUBE_FORMATS)}")
    data = np.nan_to_num(np.asarray(rgb, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    data = np.clip(data, 0.0, ENV_CUBE_MAX_RADIANCE)
    texture = ctx.texture_cube((size, size), 3, data.tobytes(), dtype="f4", internal_format=ENV_CUBE_FORMATS[name])
    texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
    return texture


def _texture_2d(ctx: moderngl.Context, data: np.ndarray, repeat: bool, mipmaps: bool) -> moderngl.Texture:
    data = np.ascontiguousarray(np.nan_to_num(np.asarray(data, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0))
    components = 1 if data.ndim == 2 else data.shape[2]
    height, width = data.shape[:2]
    texture = ctx.texture((width, height), components, data.astype(np.float32).tobytes(), dtype="f4")
    texture.repeat_x = texture.repeat_y = repeat
    if mipmaps:
        texture.build_mipmaps()
        texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        if ANISOTROPY > 1.0:
            texture.anisotropy = ANISOTROPY
    else:
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
    return texture


def table_texture(ctx: moderngl.Context, data: np.ndarray) -> moderngl.Texture:
    """The colour table as the renderer samples it: (N, N, 3) uploaded as RGB32F (the float16
    texels widened exactly), GL_LINEAR, clamped to the edge (docs/architecture.md, texture
    coordinates)."""
    return _texture_2d(ctx, data, repeat=False, mipmaps=False)


@dataclass
class PaintGPU:
    """One paint on the GPU: its colour table, optional flake and peel textures, coat constants."""

    paint_id: str
    parametrisation: str            # 'hd' | 'ta'
    table: moderngl.Texture
    table_size: int
    ior: float
    gloss_scale: float
    doi_blur_rad: float
    flake_levels: moderngl.Texture | None = None
    flake_correction: moderngl.Texture | None = None
    flake_uniforms: dict = field(default_factory=dict)
    peel_normal: moderngl.Texture | None = None
    peel_emboss: tuple = ()         # (E0, E1) textures
    peel_tile_m: float = 0.0
    peel_h_max: float = 0.0
    albedo: moderngl.Texture | None = None  # (M, 1) RGB32F basecoat albedo a(theta_o), bake.PaintTextures.albedo
    #: the factored model's lobe uniforms (lobes.Lobes.uniforms); empty: a pure table
    lobe_uniforms: dict = field(default_factory=dict)
    #: the lobes' shadowing is the V-groove (the LOBE_VGROOVE define), else Smith
    lobe_vgroove: bool = False
    #: the lobes' distribution is GGX (the LOBE_GGX define), else Beckmann
    lobe_ggx: bool = False

    @property
    def factored(self) -> bool:
        return bool(self.lobe_uniforms)

    @property
    def has_flakes(self) -> bool:
        return self.flake_levels is not None

    @property
    def has_peel(self) -> bool:
        return self.peel_normal is not None

    def release(self) -> None:
        for texture in (self.table, self.albedo, self.flake_levels, self.flake_correction, self.peel_normal, *self.peel_emboss):
            if texture is not None:
                texture.release()


def upload_flake_levels(ctx: moderngl.Context, levels: list[np.ndarray]) -> moderngl.Texture:
    """The explicit mip chain of flakes.py, level k written as is (GL box mipmaps would average
    the flake normals; a glint of an averaged normal is not the average of the glints)."""
    base = np.ascontiguousarray(levels[0], dtype=np.float32)
    size = base.shape[0]
    texture = ctx.texture((size, size), 4, base.tobytes(), dtype="f4")
    texture.build_mipmaps(0, len(levels) - 1)  # allocates the levels; each is overwritten below
    for k, level in enumerate(levels[1:], start=1):
        texture.write(np.ascontiguousarray(level, dtype=np.float32).tobytes(), level=k)
    texture.filter = (moderngl.NEAREST_MIPMAP_NEAREST, moderngl.NEAREST)
    texture.repeat_x = texture.repeat_y = True
    return texture


def peel_slopes_from_normals(normal: np.ndarray) -> np.ndarray:
    """(H, W, 2) height slopes (dh/du, dh/dv) from peel.normal_map's unit normals
    normalize(-dh/du, -dh/dv, 1): s = -n.xy / n.z. Two channels instead of three (the fetch is
    a third of a peel frame's fill on llvmpipe), and the mip average of slopes is the slope of
    the averaged surface, where the average of unit normals is not a unit normal."""
    n = np.asarray(normal, dtype=np.float64)
    return -n[..., :2] / np.maximum(n[..., 2:3], 1e-6)


def upload_paint(ctx: moderngl.Context, paint_id: str, textures) -> PaintGPU:
    """Upload a ``PaintTextures`` (docs/architecture.md) and return its :class:`PaintGPU`."""
    table = textures.table
    data = np.asarray(table.data)
    if data.ndim != 3 or data.shape[0] != data.shape[1] or data.shape[2] != 3:
        raise ValueError(f"paint {paint_id!r}: table.data must be (N, N, 3), got {data.shape}")
    parametrisation = str(table.parametrisation)
    if parametrisation not in ("hd", "ta"):
        raise ValueError(f"paint {paint_id!r}: table.parametrisation must be 'hd' or 'ta', got {parametrisation!r}")
    coat = textures.coat
    lobes = getattr(textures, "lobes", None) if parametrisation == "hd" else None
    if lobes is not None:
        # the factored model's RGBA table: rgb the residual ratio T, alpha the lobes' Fresnel
        # F(theta_d; n) at each row's theta_d (a function of theta_d alone, so it rides in the
        # same fetch; linear between rows 0.35 deg apart at N = 256, < 1e-4 relative)
        data = np.concatenate([data.astype(np.float32), np.broadcast_to(lobes.fresnel_rows(data.shape[0])[:, None, None],
                                                                       data.shape[:2] + (1,))], axis=2)
    gpu = PaintGPU(
        paint_id=paint_id,
        parametrisation=parametrisation,
        table=table_texture(ctx, data),
        table_size=int(data.shape[0]),
        ior=float(coat.ior),
        gloss_scale=float(coat.gloss_scale),
        doi_blur_rad=float(coat.doi_blur_rad),
    )
    if lobes is not None:
        gpu.lobe_uniforms = lobes.uniforms()
        gpu.lobe_vgroove = lobes.shadowing == "vgroove"
        gpu.lobe_ggx = lobes.distribution == "ggx"
    albedo = textures.albedo
    if albedo is not None:
        gpu.albedo = _texture_2d(ctx, np.asarray(albedo, dtype=np.float32).reshape(1, -1, 3), repeat=False, mipmaps=False)
    flakes = textures.flakes
    if flakes is not None:
        gpu.flake_levels = upload_flake_levels(ctx, flakes.levels)
        correction = np.asarray(flakes.correction, dtype=np.float32)
        n_levels, grid = correction.shape[0], correction.shape[-1]
        gpu.flake_correction = _texture_2d(ctx, correction.reshape(n_levels * grid, grid), repeat=False, mipmaps=False)
        gpu.flake_correction.filter = (moderngl.NEAREST, moderngl.NEAREST)
        gpu.flake_uniforms = {
            "u_flake_tile_m": float(flakes.tile_m),
            "u_flake_mix": float(flakes.mix),
            "u_flake_lobe_rad": float(flakes.lobe_rad),
            "u_flake_g_floor": float(flakes.g_floor),
            "u_flake_texels_per_flake": float(flakes.texels_per_flake),
            "u_flake_size": int(np.asarray(flakes.levels[0]).shape[0]),
            "u_flake_level_count": int(len(flakes.levels)),
            "u_flake_grid": int(grid),
            **SparkleParams.of_textures(flakes).uniforms(),
        }
    peel = textures.peel
    if peel is not None:
        gpu.peel_tile_m = float(peel.tile_m)
        gpu.peel_h_max = float(peel.h_max)
        gpu.peel_normal = _texture_2d(ctx, peel_slopes_from_normals(peel.normal), repeat=True, mipmaps=True)
        emboss = np.asarray(peel.emboss, dtype=np.float32)
        gpu.peel_emboss = tuple(_texture_2d(ctx, emboss[i], repeat=True, mipmaps=True) for i in range(2))
    return gpu


def ambient_textures(paint: PaintGPU, environment) -> dict:
    """The ambient term's textures (common_ambient.glsl): the paint's albedo and the
    environment's irradiance cube. Raises ValueError where either is missing."""
    if environment is None or paint.albedo is None:
        raise ValueError(f"paint {paint.paint_id!r}: the ambient term needs an environment and the paint's albedo bake")
    return {"u_albedo": paint.albedo, "u_irradiance_cube": environment.irradiance_cube()}


# --- environment ---------------------------------------------------------------------------

def cube_face_directions(size: int) -> np.ndarray:
    """(6, size, size, 3) unit directions of the texel centres of a GL cube map, faces in the
    order +X, -X, +Y, -Y, +Z, -Z, row = t (OpenGL 4.5 core spec, table 8.19)."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    sc, tc = np.meshgrid(c, c)  # sc along columns, tc along rows
    one = np.ones_like(sc)
    faces = [
        (one, -tc, -sc), (-one, -tc, sc),
        (sc, one, tc), (sc, -one, -tc),
        (sc, -tc, one), (-sc, -tc, -one),
    ]
    dirs = np.stack([np.stack(f, axis=-1) for f in faces])
    return dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)


def cube_size_for_blur(blur_rad: float) -> int:
    """Face size whose texel (about (pi/2)/size rad) is no wider than half the blur lobe."""
    if blur_rad <= 0.0:
        return ENV_CUBE_MAX
    size = 2 ** math.ceil(math.log2(math.pi / blur_rad))
    return int(min(max(size, ENV_CUBE_MIN), ENV_CUBE_MAX))


class EnvironmentGPU:
    """An environment on the GPU: one cube map per DOI blur in use, from
    ``Environment.radiance(dirs, blur_rad)`` (the function the reference evaluator samples).

    moderngl 5.12 cannot write cube-map mip levels (``TextureCube.write`` has no ``level``), so
    the prefiltered chain is kept as separate cube textures, one per blur, each sampled at
    level 0 with bilinear filtering.
    """

    def __init__(self, ctx: moderngl.Context, environment, name: str = "environment"):
        self.ctx = ctx
        self.environment = environment
        self.name = name
        self._cubes: dict[float, moderngl.TextureCube] = {}
        self._irradiance: moderngl.TextureCube | None = None

    def cube(self, blur_rad: float) -> moderngl.TextureCube:
        # 1e-4 rad (0.006 deg) keys: paints whose blur differs by less share a texture
        key = round(float(blur_rad), 4)
        texture = self._cubes.get(key)
        if texture is None:
            size = cube_size_for_blur(key)

            def build() -> np.ndarray:
                dirs = cube_face_directions(size)
                # the blur is read once, for this upload: not kept (6 MiB a paint's DOI, issue 16);
                # other environments (tests' uniform ones) have radiance(directions, blur_rad) only
                keep = {"keep": False} if isinstance(self.environment, Environment) else {}
                rgb = self.environment.radiance(dirs.reshape(-1, 3), key, **keep)
                return np.asarray(rgb, np.float32).reshape(6, size, size, 3)  # env_cube_texture cleans it

            texture = self._cubes[key] = env_cube_texture(self.ctx, size, self._cached(f"cube|{size}|{key!r}", build))
        return texture

    def irradiance_cube(self) -> moderngl.TextureCube:
        """E(N) / pi per world normal N (``Environment.irradiance``, the exact cosine integral the
        reference evaluator uses), :data:`IRRADIANCE_CUBE_SIZE` texels a face."""
        if self._irradiance is None:
            size = IRRADIANCE_CUBE_SIZE

            def build() -> np.ndarray:
                return np.asarray(self.environment.irradiance(cube_face_directions(size).reshape(-1, 3)), np.float32)

            self._irradiance = env_cube_texture(self.ctx, size, self._cached(f"irradiance-cube|{size}", build))
        return self._irradiance

    def _cached(self, what: str, build) -> np.ndarray:
        """``build()`` (float32 texels) from the disk cache of what depends on the map alone
        (:func:`server.paint.environment.disk_cached`: a first frame under an environment spent
        0.85 s building its cubes on the loaded 2-core machine, issue 16); environments that are
        not :class:`~server.paint.environment.Environment` (tests' stand-ins) build each time."""
        digest = getattr(self.environment, "digest", None)
        if not isinstance(digest, str):
            return np.asarray(build(), np.float32)
        from server.paint.environment import disk_cached

        return disk_cached(what, digest, __name__, build)

    def release(self) -> None:
        for texture in self._cubes.values():
            texture.release()
        self._cubes.clear()
        if self._irradiance is not None:
            self._irradiance.release()
            self._irradiance = None
