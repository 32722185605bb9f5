"""What every surface pass shares: the mesh on the GPU, per-frame uniforms, uniform setting."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import moderngl
import numpy as np

from server.geometry.mesh import closed_edge_fraction
from server.paint import colorimetry

#: interleaved vertex layout: position (3f), normal (3f), painted (1f), base colour (3f)
VERTEX_FORMAT = "3f 3f 1f 3f"
VERTEX_ATTRIBUTES = ("in_position", "in_normal", "in_painted", "in_base_colour")
MAX_LIGHTS = 64  # scene.MAX_LIGHTS, and MAX_LIGHTS in common_lights.glsl


#: Front-to-back draw order (fewer fragments shaded behind nearer ones: llvmpipe tests depth
#: before the fragment shader). The triangles are pre-sorted by centroid depth along each of these
#: view directions (6 axes + 8 diagonals; the nearest to the camera's is drawn), one index range
#: each, so nothing is sorted per frame. Measured on the car at 1280x720 (2-core CPU, llvmpipe):
#: 1.42 fragments rasterised per covered pixel, 1.20 shaded in the file's order.
ORDER_DIRECTIONS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
                            + [[x, y, z] for x in (1, -1) for y in (1, -1) for z in (1, -1)], np.float64)
ORDER_DIRECTIONS /= np.linalg.norm(ORDER_DIRECTIONS, axis=1, keepdims=True)
#: Below this many triangles the extra index ranges are not worth their memory (14 x the IBO).
ORDER_MIN_TRIANGLES = 20_000
#: Depth slabs of the sort: within a slab the file's order stays, which keeps neighbouring
#: triangles together for llvmpipe's post-transform vertex cache. Measured on the car (2-core CPU,
#: llvmpipe, same run): 16 slabs vs an exact sort, 1280x720 -8 %, 640x360 -10 %; 64: -6 / -11 %;
#: 256: -5 / -6 %.
ORDER_SLABS = 16


def depth_orders(indices: np.ndarray, positions: np.ndarray, directions: np.ndarray = ORDER_DIRECTIONS,
                 slabs: int = ORDER_SLABS) -> np.ndarray:
    """(len(directions) + 1, T * 3) index lists: the file's order first, then the triangles in
    ``slabs`` depth slabs front to back for a camera looking along each (unit) direction
    (slab of centroid . d ascending; the file's order inside a slab)."""
    tri = np.asarray(indices, np.uint32).reshape(-1, 3)
    centroids = np.asarray(positions, np.float64)[tri].mean(axis=1)
    orders = [tri.reshape(-1)]
    for d in directions:
        depth = centroids @ d
        slab = np.floor((depth - depth.min()) / (np.ptp(depth) + 1e-12) * slabs).clip(0, slabs - 1)
        orders.append(tri[np.argsort(slab, kind="stable")].reshape(-1))
    return np.stack(orders)


class MeshGPU:
    """A :class:`server.geometry.mesh.Mesh` uploaded once: one interleaved VBO and an IBO; one VAO
    per program that draws it."""

    def __init__(self, ctx: moderngl.Context, mesh):
        self.ctx = ctx
        self.name = mesh.name
        vertices = np.concatenate(
            [
                np.asarray(mesh.positions, np.float32),
                np.asarray(mesh.normals, np.float32),
                np.asarray(mesh.painted, np.float32).reshape(-1, 1),
                np.asarray(mesh.base_colour, np.float32),
            ],
            axis=1,
        )
        self.vbo = ctx.buffer(np.ascontiguousarray(vertices).tobytes())
        triangles = np.ascontiguousarray(mesh.indices, dtype=np.uint32).reshape(-1, 3)
        # Unpainted triangles (no vertex painted: tyres, trim) first, then the painted ones, then
        # the transmissive ones (glass, lenses: any vertex with transmission > 0), so a pass can
        # draw each group with its own program (SurfacePass: the unpainted ones need none of the
        # paint's work; GlassPass blends the glass after both); each group keeps the file's order.
        transmission = getattr(mesh, "transmission", None)
        if transmission is None:
            transmission = np.zeros(len(mesh.positions), np.float32)
        glass = (np.asarray(transmission, np.float32) > 0.0)[triangles].any(axis=1)
        unpainted = ~(np.asarray(mesh.painted, np.float32) > 0.0)[triangles].any(axis=1) & ~glass
        groups = [triangles[unpainted], triangles[~unpainted & ~glass], triangles[glass]]
        #: indices of the unpainted group, which comes first in every index range
        self.unpainted_count = 3 * int(unpainted.sum())
        #: indices of the glass group, which comes last in every index range
        self.glass_count = 3 * int(glass.sum())
        #: per-vertex transmission (GlassPass reads it as a second vertex buffer)
        self.transmission_vbo = ctx.buffer(np.ascontiguousarray(transmission, np.float32).tobytes()) if self.glass_count else None
        self.index_count = 3 * len(triangles)
        self.sorted = len(triangles) >= ORDER_MIN_TRIANGLES
        if self.sorted:
            indices = np.concatenate([depth_orders(g, mesh.positions) for g in groups if len(g)], axis=1)
        else:
            indices = np.concatenate(groups).reshape(-1)
        # index range 0 is the file's order by group (what a plain vao.render draws), 1.. the sorted ones
        # 16-bit indices where the vertices allow (every level of the built-in car: 54,610
        # vertices at level 0): the sorted copies make the index buffer the largest GPU object
        # of a mesh (18 MiB of the car's 37 MiB at 32 bits; llvmpipe keeps buffers in CPU memory)
        self.index_size = 2 if len(mesh.positions) <= 65536 else 4
        self.ibo = ctx.buffer(np.ascontiguousarray(indices, dtype=np.uint16 if self.index_size == 2 else np.uint32).tobytes())
        lo, hi = (np.asarray(b, np.float64) for b in mesh.bounds)
        self.centre = (lo + hi) / 2.0
        self.radius = float(np.linalg.norm(hi - lo) / 2.0)
        self.triangles = int(np.asarray(mesh.indices).size // 3)
        self.bounds = (lo, hi)
        self.closed_fraction = closed_edge_fraction(np.asarray(mesh.indices), np.asarray(mesh.positions))
        self._vaos: dict[int, moderngl.VertexArray] = {}

    def vao(self, program: moderngl.Program) -> moderngl.VertexArray:
        vao = self._vaos.get(program.glo)
        if vao is None:
            vao = self.ctx.vertex_array(
                program, [(self.vbo, VERTEX_FORMAT, *VERTEX_ATTRIBUTES)], self.ibo, index_element_size=self.index_size, skip_errors=True
            )
            vao.vertices = self.index_count  # one index range, not all the sorted copies
            self._vaos[program.glo] = vao
        return vao

    def glass_vao(self, program: moderngl.Program) -> moderngl.VertexArray:
        """A VAO of ``program`` with the transmission buffer as ``in_transmission``."""
        key = -program.glo - 1
        vao = self._vaos.get(key)
        if vao is None:
            buffers = [(self.vbo, VERTEX_FORMAT, *VERTEX_ATTRIBUTES)]
            if self.transmission_vbo is not None:
                buffers.append((self.transmission_vbo, "1f", "in_transmission"))
            vao = self.ctx.vertex_array(program, buffers, self.ibo, index_element_size=self.index_size, skip_errors=True)
            vao.vertices = self.index_count
            self._vaos[key] = vao
        return vao

    def draw(self, program: moderngl.Program, frame: "FrameUniforms | None" = None, group: str | None = None) -> None:
        """Draw ``group`` ('unpainted', 'painted', 'opaque' = both, 'glass'; None: every triangle) with ``program``; with
        ``frame``, in the pre-sorted front-to-back order nearest the camera's view direction (the
        same order for every pass of a frame, so the multi-pass depth-EQUAL passes see identical
        depths)."""
        opaque = self.index_count - self.glass_count
        first, count = {None: (0, self.index_count), "unpainted": (0, self.unpainted_count),
                        "painted": (self.unpainted_count, opaque - self.unpainted_count),
                        "opaque": (0, opaque), "glass": (opaque, self.glass_count)}[group]
        if count == 0:
            return
        vao = self.glass_vao(program) if group == "glass" else self.vao(program)
        k = 0
        if self.sorted and frame is not None:
            forward = -np.asarray(frame.view_rot, np.float64)[2]  # view_rot row 2 is -forward (look_at)
            k = 1 + int(np.argmax(ORDER_DIRECTIONS @ forward))
        vao.render(moderngl.TRIANGLES, vertices=count, first=k * self.index_count + first)

    def release(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        self.vbo.release()
        self.ibo.release()
        if self.transmission_vbo is not None:
            self.transmission_vbo.release()


@dataclass
class FrameUniforms:
    """Per-view values every surface pass sets: camera and lights, float32, column-major."""

    view_proj: np.ndarray    # (4, 4) world -> clip
    view_rot: np.ndarray     # (3, 3) world -> eye rotation
    eye: np.ndarray          # (3,) metres
    light_dir: np.ndarray    # (64, 4) unit vector toward each light
    light_rgb: np.ndarray    # (64, 4) c_l E_l
    light_count: int
    key_light: tuple = (0.0, 1.0, 0.0)  # unit vector toward the strongest light
    exposure_ev: float = 0.0  # display exposure, stops (read by DISPLAY_OUT variants only)
    adaptation: np.ndarray = field(default_factory=lambda: np.eye(3, dtype=np.float32))  # (3, 3) white balance

    def light_key(self) -> tuple:
        n = self.light_count
        return (n, self.light_dir[:n].round(6).tobytes(), self.light_rgb[:n].round(6).tobytes())

    def orientation_key(self) -> bytes:
        # 1e-6 of rotation is far below a sphere-map texel (2/256)
        return self.view_rot.round(6).tobytes()


@lru_cache(maxsize=256)
def _light_colours(ccts_K: tuple[float, ...]) -> np.ndarray:
    # one vectorised colour-science call a light set; per light it cost ~2 ms of CPU a frame
    # (64 lights: more than the GPU work of a merged frame)
    return np.atleast_2d(colorimetry.cct_to_linear_rgb(np.asarray(ccts_K, dtype=np.float64)))


def light_arrays(lights) -> tuple[np.ndarray, np.ndarray, int]:
    """(64, 4) directions, (64, 4) colour x irradiance, and the count, from ``scene.Light``s."""
    direction = np.zeros((MAX_LIGHTS, 4), np.float32)
    rgb = np.zeros((MAX_LIGHTS, 4), np.float32)
    lights = list(lights)[:MAX_LIGHTS]
    if lights:
        colours = _light_colours(tuple(float(light.cct_K) for light in lights))
        for i, light in enumerate(lights):
            direction[i, :3] = light.to_light()
            rgb[i, :3] = colours[i] * light.irradiance
    return direction, rgb, len(lights)


def set_uniforms(program: moderngl.Program, values: dict) -> None:
    """Set the uniforms ``program`` has; a name it lacks (optimised out, or another variant's) is skipped."""
    for name, value in values.items():
        if name not in program:
            continue
        member = program[name]
        if isinstance(value, np.ndarray):
            member.write(np.ascontiguousarray(value, dtype=np.float32).tobytes())
        else:
            member.value = value


def frame_values(frame: FrameUniforms) -> dict:
    return {
        "u_view_proj": frame.view_proj.T,  # GL reads column-major
        "u_view_rot": frame.view_rot.T,
        "u_eye": tuple(float(x) for x in frame.eye),
        "u_light_dir": frame.light_dir,
        "u_light_rgb": frame.light_rgb,
        "u_light_count": int(frame.light_count),
        "u_key_light": tuple(float(x) for x in frame.key_light),
        "u_luminance_weights": tuple(float(x) for x in colorimetry.LUMINANCE_WEIGHTS),
        "u_tone_knee": float(colorimetry.TONE_KNEE),
        "u_tone_desaturation": float(colorimetry.TONE_DESATURATION),
        "u_adaptation": np.asarray(frame.adaptation, np.float32).T,  # GL reads column-major
        "u_exposure_ev": float(frame.exposure_ev),
    }


def paint_values(paint) -> dict:
    """Uniforms of a :class:`PaintGPU` (textures are bound by the pass)."""
    return {
        "u_table_size": float(paint.table_size),
        "u_coat_ior": float(paint.ior),
        "u_gloss_scale": float(paint.gloss_scale),
        "u_env_lod": 0.0,
        "u_peel_tile_m": float(paint.peel_tile_m or 1.0),
        "u_emboss_tile_m": float(paint.peel_tile_m or 1.0),
        "u_emboss_h_max": float(paint.peel_h_max),
        **paint.flake_uniforms,
        **getattr(paint, "lobe_uniforms", {}),
    }


def bind_textures(program: moderngl.Program, textures: dict) -> None:
    """Bind ``{uniform name: texture}`` to consecutive units, skipping names the program lacks."""
    unit = 0
    for name, texture in textures.items():
        if texture is None or name not in program:
            continue
        texture.use(location=unit)
        program[name].value = unit
        unit += 1
