"""The renderer's side of the stage: which bake and terms a frame's stage uses, and its pass.

:class:`StageRenderer` answers, for a :class:`~server.plan.frame.FramePlan` with a stage, the
floor bake of its mesh under its lights (:func:`server.stage.bake.bake_floor`, cached on disk and
here), the per-frame terms (:func:`server.stage.shading.stage_terms`) and the function the
compositor calls to composite the stage under each cell (:class:`~.passes.stage.StagePass`),
and, where the floor is a polished one, the car mirrored in it (:meth:`StageRenderer.reflect`,
:class:`~.passes.reflection.ReflectionPass`), drawn per cell just before that cell's stage.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Protocol

import moderngl
import numpy as np

from server.plan import lod
from server.plan.frame import SURFACE, CellPlan, FramePlan
from server.stage.bake import FloorBake, bake_floor
from server.stage.proxy import proxy_for
from server.stage.shading import StageTerms, stage_terms

from .passes.reflection import (INTERACTIVE_REFLECTION_SCALE, REFLECTION_SCALE, ReflectionImage, ReflectionPass,
                                mirrored_frame, mirrored_view, oblique_projection)
from .passes.resources import EnvironmentGPU
from .passes.shader import ProgramCache
from .passes.stage import StagePass


class _Owner(Protocol):
    """What the stage asks of its renderer (server.render.renderer.Renderer)."""

    programs: ProgramCache
    mirrored: bool
    config: Any
    assets: Any

    def mesh_file(self, name: str) -> Any: ...

    def environment(self, name: str) -> EnvironmentGPU: ...

    def draw_mesh(self, draw: Any) -> Any: ...

    def draw(self, draw: Any, mesh: Any, environment: EnvironmentGPU, frame: Any) -> None: ...


def _light_key(lights) -> tuple:
    return tuple((round(light.azimuth_deg, 4), round(light.elevation_deg, 4), round(light.irradiance, 5),
                  round(light.cct_K, 1)) for light in lights)


class StageRenderer:
    """Bakes, terms and the stage pass of one renderer."""

    def __init__(self, renderer: _Owner):
        self.renderer = renderer
        self.pass_ = StagePass(renderer.programs)
        self.reflection = ReflectionPass(renderer.programs)
        #: the car mirrored in a polished floor (benchmarks and the before/after pictures turn it off)
        self.car_reflection = True
        #: the interactive tier's too (a quarter-size reflection): off, its measured cost (1.13-1.28x
        #: of that tier's frame on a quiet machine, docs/stage.md "Car in the floor") is more than
        #: the stage may add there; the still frame that lands after a drag has the car in the floor
        self.interactive_reflection = False
        #: tests: the stage pass writes the reflection as the floor reads it instead of the stage
        self.reflection_out = False
        self._bakes: OrderedDict[tuple, FloorBake] = OrderedDict()
        self._terms: OrderedDict[tuple, StageTerms] = OrderedDict()

    def bake(self, mesh: str, lights) -> FloorBake:
        """The floor bake of mesh ``mesh`` (its full level, as placed by the layout) under ``lights``."""
        key = (mesh, _light_key(lights))
        bake = self._bakes.get(key)
        if bake is None:
            source = self.renderer.mesh_file(mesh)
            bake = self._bakes[key] = bake_floor(source.positions, source.indices, lights)
            while len(self._bakes) > 8:
                self._bakes.popitem(last=False)
        return bake

    def terms(self, plan: FramePlan) -> StageTerms:
        assert plan.stage is not None
        key = (plan.environment, plan.stage.kind, plan.stage.floor_roughness, _light_key(plan.lights))
        terms = self._terms.get(key)
        if terms is None:
            environment = self.renderer.environment(plan.environment).environment
            terms = self._terms[key] = stage_terms(proxy_for(plan.environment, plan.stage.kind), environment,
                                                   plan.lights, plan.stage.floor_roughness)
            while len(self._terms) > 16:
                self._terms.popitem(last=False)
        return terms

    def under(self, plan: FramePlan, environment: EnvironmentGPU) -> Callable[[moderngl.Framebuffer], None] | None:
        """What the compositor calls to draw the stage of ``plan`` (None: the plan has none)."""
        if plan.stage is None:
            return None
        meshes = [draw.mesh for draw in plan.draws]
        if not meshes:
            return None
        bake = self.bake(meshes[0], plan.lights)
        terms = self.terms(plan)

        per_vertex = plan.quality == "interactive"

        def draw(fbo: moderngl.Framebuffer) -> None:
            for cell in plan.cells:
                reflection = None
                if terms.proxy.reflective and self.car_reflection and (self.interactive_reflection or not per_vertex):
                    reflection = self.reflect(plan, cell, environment)
                    fbo.use()
                self.pass_.render(fbo, cell.viewport, cell.scissor, cell.camera, terms, bake, environment,
                                  plan.display_out, plan.exposure_ev, depth_tested=plan.samples == 1,
                                  per_vertex=per_vertex, adaptation=plan.adaptation_matrix, reflection=reflection,
                                  reflection_out=self.reflection_out)

        return draw

    def reflect(self, plan: FramePlan, cell: CellPlan, environment: EnvironmentGPU) -> ReflectionImage | None:
        """The car of ``cell`` mirrored in the floor, drawn into the reflection target (None: the
        eye is not above the floor, which it then cannot see).

        The draws are the cell's own at a coarse level of the LOD chain (the interactive tier's
        error bound at the reflection's resolution), without flakes or peel (a reflection seen
        through 4-10 % Fresnel and blurred by the roughness cannot show them), scene-linear.
        """
        camera = cell.camera
        eye = np.asarray(camera.eye, np.float64)
        if not eye[1] > 0.0 or not cell.draws:
            return None
        view = mirrored_view(camera.view)
        projection = oblique_projection(camera.projection, view)
        view_proj = projection @ view
        mirrored_eye = eye * [1.0, -1.0, 1.0]
        frame = mirrored_frame(view, projection, mirrored_eye, plan.lights, plan.exposure_ev, plan.adaptation_matrix)
        renderer = self.renderer
        scale = INTERACTIVE_REFLECTION_SCALE if plan.quality == "interactive" else REFLECTION_SCALE
        target = self.reflection.begin(cell.viewport, scale)
        renderer.mirrored = True
        self.reflection.ctx.front_face = "cw"  # gl_FrontFacing on the body's outside, culled or not
        try:
            for draw in cell.draws:
                mirrored = self._reflected_draw(draw, scale)
                mesh = renderer.draw_mesh(mirrored)
                target.use()  # a lightmap bake may have bound its own target
                renderer.draw(mirrored, mesh, environment, frame)
        finally:
            renderer.mirrored = False
            self.reflection.ctx.front_face = "ccw"
        return self.reflection.finish(view_proj, mirrored_eye, projection)

    def prepare(self, plan: FramePlan) -> None:
        """Build the LOD levels the car in the floor of ``plan`` (an interactive one) draws, as
        :meth:`Renderer.prepare` does for the car itself."""
        if plan.stage is None or not self.car_reflection or not self.interactive_reflection:
            return
        if not proxy_for(plan.environment, plan.stage.kind).reflective:
            return
        for cell in plan.cells:
            for draw in cell.draws:
                self.renderer.draw_mesh(self._reflected_draw(draw, INTERACTIVE_REFLECTION_SCALE))

    def _reflected_draw(self, draw, scale: float = REFLECTION_SCALE):
        """The draw of the car in the floor: coarse, no flakes or peel, linear, single pass, and
        nothing baked per view orientation (the mirror's is another one each frame): the light
        sphere map's lights per vertex instead, the environment sphere map's cube, the merged
        tier's single pass (their maps are the main view's, rebaked when it turns)."""
        features = replace(draw.features, flakes=False, peel=False, display_out=False)
        if features.light_mode == "spheremap":
            features = replace(features, light_mode="vertex")
        if features.environment == "sphere":
            features = replace(features, environment="cube")
        passes = (SURFACE,)
        config = self.renderer.config
        level = draw.level
        info = self.renderer.assets.mesh(draw.mesh)
        if info.triangles >= lod.COARSE_MIN_TRIANGLES and config.interactive_max_error_px > 0:
            level = max(level, lod.lod_level(info.lod, draw.footprint.ppm_near * scale,
                                             config.interactive_max_error_px))
        return replace(draw, features=features, passes=passes, level=level,
                       cull_back_faces=draw.cull_back_faces and level == 0)

    def release(self) -> None:
        self.reflection.release()
        self.pass_.release()
        self._bakes.clear()
        self._terms.clear()
