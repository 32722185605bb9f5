"""The stage pass: floor, contact shadow and backdrop behind the car (stage.glsl).

Drawn once per cell after the surfaces (and after the MSAA resolve) and composited under them:
``C = C_surfaces + (1 - coverage) C_stage``, each cell having been cleared to 0 (the compositor
clears a frame to the flat background, then each cell to transparent black, so cells a layout
leaves empty keep the background). Under-compositing after the resolve shades each pixel once,
where drawing the backdrop first would shade every MSAA sample (llvmpipe shades per sample); the
surfaces' antialiased edges and the glass keep their coverage's share of it, and alpha stays the
surfaces' coverage (``read_linear`` still tells geometry from stage).

The still frame computes the stage per pixel (one full-screen triangle). The interactive tier
computes it at the vertices of a :data:`GRID_CELLS_PX`-pixel screen grid and interpolates
(``STAGE_VERTEX``): on llvmpipe the per-pixel stage cost the 640 x 360 interactive frame as much
as a third of its time, the grid a few per cent (docs/stage.md, "Cost"). In a one-sample frame
coverage is 0 or 1 and the depth buffer says which: the geometry sits on the far plane and is
depth-tested (``<=``), so llvmpipe's early depth test skips the car's pixels.
"""

from __future__ import annotations

import moderngl
import numpy as np

from server.plan.camera import CameraPlan
from server.stage.bake import FloorBake
from server.stage.shading import StageTerms

from .base import set_uniforms
from .reflection import ReflectionImage
from .resources import EnvironmentGPU
from .shader import ProgramCache

SHADER = "stage.glsl"
#: Interactive tier: the stage is evaluated on a screen grid of cells this many pixels a side
#: (640 x 360: 40 x 23 cells) and interpolated.
GRID_CELLS_PX = 16
_KIND_DEFINES = {"room": "STAGE_ROOM", "dome": "STAGE_DOME", "studio": "STAGE_STUDIO"}


class StagePass:
    """Owns the stage programs and the occlusion textures of the bakes in use."""

    def __init__(self, programs: ProgramCache):
        self.programs = programs
        self.ctx = programs.ctx
        self._vao: dict[int, moderngl.VertexArray] = {}
        self._occlusion: dict[int, tuple[FloorBake, moderngl.Texture]] = {}

    def occlusion(self, bake: FloorBake) -> moderngl.Texture:
        """The bake as an RG32F texture (u along x, v along z; LINEAR, clamped to the edges)."""
        entry = self._occlusion.get(id(bake))
        if entry is None or entry[0] is not bake:
            while len(self._occlusion) >= 8:
                self._occlusion.pop(next(iter(self._occlusion)))[1].release()
            nz, nx = bake.ao.shape
            data = np.ascontiguousarray(np.stack([bake.ao, bake.vis], axis=-1), np.float32)
            texture = self.ctx.texture((nx, nz), 2, data.tobytes(), dtype="f4")
            texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
            texture.repeat_x = texture.repeat_y = False
            entry = self._occlusion[id(bake)] = (bake, texture)
        return entry[1]

    def render(self, fbo: moderngl.Framebuffer, viewport: tuple, scissor: tuple, camera: CameraPlan,
               terms: StageTerms, bake: FloorBake, environment: EnvironmentGPU, display_out: bool,
               exposure_ev: float, depth_tested: bool = False, per_vertex: bool = False,
               adaptation: np.ndarray | None = None, reflection: ReflectionImage | None = None,
               reflection_out: bool = False) -> None:
        """Composite the stage of one cell under what ``fbo`` holds (the cell cleared to 0);
        ``adaptation``: the frame's white balance (a staged frame is adapted whole);
        ``reflection``: the car mirrored in the floor (passes/reflection.py; None: the floor
        reflects the environment alone); ``reflection_out`` writes, instead of the stage, the
        reflection as the floor reads it (premultiplied RGB, coverage) where the floor shows:
        the input the reference evaluator is given (tests)."""
        proxy = terms.proxy
        defines: dict[str, object] = {_KIND_DEFINES[proxy.kind]: True}
        if proxy.reflective:
            defines["REFLECTIVE"] = True
        if display_out:
            defines["DISPLAY_OUT"] = True
        if per_vertex:
            defines["STAGE_VERTEX"] = True
        if reflection is not None and proxy.reflective:
            defines["FLOOR_REFLECTION"] = True
            if reflection_out:
                defines["REFLECTION_OUT"] = True
        else:
            reflection = None
        program = self.programs.get(SHADER, defines)
        fbo.viewport = viewport
        self.ctx.scissor = scissor
        inverse = np.linalg.inv(np.asarray(camera.view_proj, np.float64))
        set_uniforms(program, {
            "u_inv_view_proj": inverse.T,
            "u_viewport": tuple(float(v) for v in viewport),
            "u_eye": tuple(float(v) for v in camera.eye),
            "u_grid_origin": tuple(float(v) for v in bake.origin_m),
            "u_grid_size": tuple(float(v) for v in bake.size_m),
            "u_E_amb": terms.E_amb,
            "u_E_dir": terms.E_dir,
            "u_studio_floor": terms.studio_floor,
            "u_centre_y": float(proxy.centre_y_m),
            "u_room": tuple(float(v) for v in proxy.room_m),
            "u_radius": float(proxy.radius_m),
            "u_exposure_ev": float(exposure_ev),
        })
        from server.paint import colorimetry

        set_uniforms(program, {"u_luminance_weights": tuple(float(x) for x in colorimetry.LUMINANCE_WEIGHTS),
                               "u_tone_knee": float(colorimetry.TONE_KNEE),
                               "u_tone_desaturation": float(colorimetry.TONE_DESATURATION),
                               # the white balance of the frame (server/paint/whitebalance.py)
                               "u_adaptation": (np.eye(3) if adaptation is None else np.asarray(adaptation)).T})
        units = {"u_env": environment.cube(0.0), "u_env_rough": environment.cube(terms.blur_rad),
                 "u_occlusion": self.occlusion(bake)}
        if reflection is not None:
            units.update({"u_reflection": reflection.colour, "u_reflection_distance": reflection.distance,
                          "u_reflection_mean": reflection.mean})
            set_uniforms(program, {"u_reflection_texels_per_rad": reflection.texels_per_rad,
                                   # the interactive grid's "near the car" test: mip of ~64 cell pixels
                                   "u_near_car_lod": float(np.log2(max(64.0 * reflection.scale, 1.0))),
                                   "u_blur_tan": float(np.tan(terms.blur_rad))})
        for unit, (name, texture) in enumerate(units.items()):
            if name in program:
                texture.use(location=unit)
                program[name].value = unit
        self.ctx.disable(moderngl.CULL_FACE)
        if depth_tested:
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.depth_func = "<="
            self.ctx.depth_mask = False
        else:
            self.ctx.disable(moderngl.DEPTH_TEST)
        if reflection_out and reflection is not None:
            self.ctx.disable(moderngl.BLEND)  # all four channels, alpha the reflection's coverage
        else:
            self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = (moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE, moderngl.ZERO, moderngl.ONE)
        if per_vertex:
            cells = (max(1, round(viewport[2] / GRID_CELLS_PX)), max(1, round(viewport[3] / GRID_CELLS_PX)))
            program["u_grid_cells"].value = cells
            self._draw(program, 6 * cells[0] * cells[1])
        else:
            self._draw(program, 3)
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        self.ctx.blend_func = moderngl.DEFAULT_BLENDING
        self.ctx.depth_mask = True
        self.ctx.depth_func = "<"

    def _draw(self, program: moderngl.Program, vertices: int) -> None:
        vao = self._vao.get(program.glo)
        if vao is None:
            vao = self._vao[program.glo] = self.ctx.vertex_array(program, [])
        vao.render(moderngl.TRIANGLES, vertices=vertices)

    def release(self) -> None:
        for vao in self._vao.values():
            vao.release()
        self._vao.clear()
        for _, texture in self._occlusion.values():
            texture.release()
        self._occlusion.clear()
