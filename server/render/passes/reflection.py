"""The floor's planar reflection: the car drawn mirrored about the floor, into a texture per cell.

A mirror's image of the car is the car seen from the mirrored eye: world points ``p`` projected
by ``P V M`` with ``M = diag(1, -1, 1)`` (the reflection about y = 0), shaded with the eye at
``M e`` (the ray from the real eye meets the floor at ``x`` and goes on to ``p``; ``p``, ``x`` and
``M e`` lie on one line). ``det M = -1``: the winding of every triangle flips on screen, so the
draw runs with clockwise front faces (``Renderer.mirrored``), which also keeps ``gl_FrontFacing``
true on the outside of the body. The car parts below the floor (tyres pressed a few mm into it)
are clipped by an oblique near plane on the floor (Lengyel 2005, "Oblique View Frustum Depth
Projection and Clipping"): a matrix change, no shader change in the surface passes.

The texture covers the cell's viewport at :data:`REFLECTION_SCALE` of its pixels, one sample:
the stage pass looks it up at the floor pixel's own screen position (the mirrored car projects
where its reflection is seen), through the floor's Fresnel (4-10 % at the angles a floor is seen
at), so its errors are attenuated that much. The colour is scene-linear, premultiplied, alpha the
coverage, with a mip chain; beside it the distance pass (reflection.glsl) writes the
coverage-weighted distance floor -> car per texel, with its own mips: the stage pass blurs the
reflection by the floor's roughness with a mip level chosen from that distance; and a 1 x 1
target its mean over the whole reflection (the REDUCE variant: every texel of a mip level of at
most :data:`MEAN_TEXELS` summed). Not the mip chain's last level: Mesa's glGenerateMipmap halves
an odd-sized level with a bilinear blit, no box average (3 -> 1 takes the middle texel alone), so
at a 448 x 252 reflection (:data:`REFLECTION_SCALE` 0.35 of 1280 x 720) the 1 x 1 level sampled
the middle rows only, 0 with the car in the bottom ones, and the floor took that for "no car in
the reflection at all" (tests/render/test_floor_reflection.py holds it at several scales).
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from ..context import park_framebuffer
from .base import FrameUniforms, light_arrays
from .shader import ProgramCache

SHADER = "reflection.glsl"
#: Resolution of the reflection against its cell (per side): a quarter of the pixels. Seen
#: through a Fresnel of 4-10 % and blurred by the floor's roughness; measured enough in
#: docs/stage.md ("Car in the floor").
REFLECTION_SCALE = 0.5
#: The interactive tier's (of its own frame, already at the interactive scale): measured 20 ms
#: against 47 ms at half (the coarse car at 640 x 360 on llvmpipe), docs/stage.md.
INTERACTIVE_REFLECTION_SCALE = 0.25
MIRROR = np.diag([1.0, -1.0, 1.0, 1.0])
#: The whole reflection's mean is summed from the finest mip level of at most this many texels:
#: level 3 (80 x 45) of the still frame's 640 x 360, a few thousand fetches in one fragment.
MEAN_TEXELS = 8192


def mean_level(size: tuple[int, int], texels: int = MEAN_TEXELS) -> int:
    """The finest mip level of a ``size`` texture with at most ``texels`` texels."""
    level = 0
    while max(1, size[0] >> level) * max(1, size[1] >> level) > texels:
        level += 1
    return level


def mirrored_view(view: np.ndarray) -> np.ndarray:
    """(4, 4) world -> eye of the mirror camera: ``V M`` (M the reflection about y = 0)."""
    return np.asarray(view, np.float64) @ MIRROR


def oblique_projection(projection: np.ndarray, view: np.ndarray) -> np.ndarray:
    """``projection`` with its near plane moved onto the floor y = 0 as seen through ``view``
    (the mirror camera's): points below the floor are clipped.

    Lengyel 2005, "Oblique View Frustum Depth Projection and Clipping" (J. Game Dev. 1(2)): with
    ``C`` the clip plane in eye space (camera on its negative side), ``q = P^-1 (sgn C.x, sgn C.y,
    1, 1)`` the far corner of the frustum, the third row becomes ``2 C / (C . q) - P[3]``.
    """
    P = np.asarray(projection, np.float64).copy()
    plane_world = np.array([0.0, 1.0, 0.0, 0.0])
    C = np.linalg.inv(np.asarray(view, np.float64)).T @ plane_world
    if C[3] >= 0.0:  # the mirror eye is not below the floor (the real one not above it): leave P
        return P
    q = np.linalg.inv(P) @ np.array([np.sign(C[0]), np.sign(C[1]), 1.0, 1.0])
    P[2] = 2.0 * C / float(C @ q) - P[3]
    return P


def mirrored_frame(view: np.ndarray, projection: np.ndarray, eye: np.ndarray, lights, exposure_ev: float,
                   adaptation: np.ndarray) -> FrameUniforms:
    """The surface passes' per-view uniforms of the mirror camera (``renderer.frame_uniforms``
    with the mirrored view, its oblique projection and the mirrored eye; the lights unchanged)."""
    direction, rgb, count = light_arrays(lights)
    key = max(lights, key=lambda light: light.irradiance).to_light() if lights else (0.0, 1.0, 0.0)
    return FrameUniforms(view_proj=(projection @ view).astype(np.float32), view_rot=view[:3, :3].astype(np.float32),
                         eye=np.asarray(eye).astype(np.float32), light_dir=direction, light_rgb=rgb, light_count=count,
                         key_light=tuple(float(x) for x in key), exposure_ev=float(exposure_ev),
                         adaptation=np.asarray(adaptation, np.float32))


@dataclass
class ReflectionImage:
    """One cell's reflection, as the stage pass reads it.

    Attributes
    ----------
    colour : moderngl.Texture
        Scene-linear premultiplied RGB, alpha the car's coverage; mipmapped.
    distance : moderngl.Texture
        RG: (coverage x distance floor -> car in metres, coverage); mipmapped.
    mean : moderngl.Texture
        1 x 1 RG: ``distance``'s mean over the whole reflection.
    texels_per_rad : float
        Texels of the reflection per radian of view at the image centre (its focal length).
    scale : float
        Its texels per cell pixel, a side.
    """

    colour: moderngl.Texture
    distance: moderngl.Texture
    mean: moderngl.Texture
    texels_per_rad: float
    scale: float = REFLECTION_SCALE


@dataclass
class _Targets:
    colour: moderngl.Texture
    depth: moderngl.Texture
    distance: moderngl.Texture
    scene: moderngl.Framebuffer
    distances: moderngl.Framebuffer

    def release(self) -> None:
        for obj in (self.scene, self.distances, self.colour, self.depth, self.distance):
            obj.release()


class ReflectionPass:
    """Owns the reflection targets (one set a size, reused per cell: a cell's reflection is
    composited before the next one is drawn; the still and interactive sizes both stay) and the
    distance program."""

    def __init__(self, programs: ProgramCache):
        self.programs = programs
        self.ctx = programs.ctx
        self._targets: dict[tuple[int, int], _Targets] = {}
        self._current: _Targets | None = None
        self._cell_height = 1
        self._vao: moderngl.VertexArray | None = None
        self._mean_vao: moderngl.VertexArray | None = None
        self._mean: tuple[moderngl.Texture, moderngl.Framebuffer] | None = None

    def _targets_for(self, size: tuple[int, int]) -> _Targets:
        targets = self._targets.get(size)
        if targets is None:
            if len(self._targets) >= 4:
                park_framebuffer(self.ctx)
                self._targets.pop(next(iter(self._targets))).release()
            ctx = self.ctx
            colour = ctx.texture(size, 4, dtype="f2")
            depth = ctx.depth_texture(size)
            depth.compare_func = ""  # read as depth values, not as a shadow comparison
            distance = ctx.texture(size, 2, dtype="f2")
            for texture in (colour, distance):
                texture.repeat_x = texture.repeat_y = False
            targets = self._targets[size] = _Targets(colour, depth, distance, ctx.framebuffer([colour], depth),
                                                     ctx.framebuffer([distance]))
        return targets

    @staticmethod
    def size_for(viewport: tuple, scale: float = REFLECTION_SCALE) -> tuple[int, int]:
        """The reflection's texels for a cell viewport (x, y, w, h)."""
        return (max(1, int(round(viewport[2] * scale))), max(1, int(round(viewport[3] * scale))))

    def begin(self, viewport: tuple, scale: float = REFLECTION_SCALE) -> moderngl.Framebuffer:
        """Bind and clear the target for a cell of ``viewport`` at ``scale`` of its pixels a side;
        the caller draws the mirrored car."""
        size = self.size_for(viewport, scale)
        self._cell_height = int(viewport[3])
        targets = self._current = self._targets_for(size)
        ctx = self.ctx
        ctx.scissor = None
        targets.scene.use()
        targets.scene.viewport = (0, 0, *size)
        targets.scene.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        ctx.depth_mask = True
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        return targets.scene

    def finish(self, view_proj: np.ndarray, mirrored_eye: np.ndarray, projection: np.ndarray) -> ReflectionImage:
        """After the mirrored car was drawn: the distance pass and both mip chains."""
        targets = self._current
        assert targets is not None, "finish() without begin()"
        ctx = self.ctx
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        program = self.programs.get(SHADER)
        targets.distances.use()
        targets.distances.viewport = (0, 0, *targets.distance.size)
        targets.depth.use(location=0)
        program["u_depth"].value = 0
        program["u_inv_view_proj"].write(np.ascontiguousarray(np.linalg.inv(view_proj).T, np.float32).tobytes())
        program["u_mirrored_eye"].value = tuple(float(v) for v in mirrored_eye)
        if self._vao is None:
            self._vao = ctx.vertex_array(program, [])
        self._vao.render(moderngl.TRIANGLES, vertices=3)
        for texture in (targets.colour, targets.distance):
            texture.build_mipmaps()
            texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        mean = self._reduce(targets.distance)
        texels_per_rad = 0.5 * float(projection[1, 1]) * targets.colour.size[1]
        scale = targets.colour.size[1] / max(self._cell_height, 1)
        return ReflectionImage(targets.colour, targets.distance, mean, texels_per_rad, scale)

    def _reduce(self, distance: moderngl.Texture) -> moderngl.Texture:
        """``distance``'s mean over the whole reflection into the 1 x 1 target (REDUCE)."""
        ctx = self.ctx
        if self._mean is None:
            texture = ctx.texture((1, 1), 2, dtype="f4")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._mean = (texture, ctx.framebuffer([texture]))
        texture, fbo = self._mean
        program = self.programs.get(SHADER, {"REDUCE": True})
        fbo.use()
        fbo.viewport = (0, 0, 1, 1)
        distance.use(location=0)
        program["u_distance"].value = 0
        program["u_level"].value = mean_level(distance.size)
        if self._mean_vao is None:
            self._mean_vao = ctx.vertex_array(program, [])
        self._mean_vao.render(moderngl.TRIANGLES, vertices=3)
        return texture

    def release(self) -> None:
        park_framebuffer(self.ctx)
        for targets in self._targets.values():
            targets.release()
        self._targets.clear()
        self._current = None
        for vao in (self._vao, self._mean_vao):
            if vao is not None:
                vao.release()
        self._vao = self._mean_vao = None
        if self._mean is not None:
            for obj in reversed(self._mean):
                obj.release()
            self._mean = None
