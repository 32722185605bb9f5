"""The renderer: executes frame plans; ``Renderer.render(state, quality) -> (H, W, 3) uint8``.

Called only from the one GL thread (the server's render process owns it; ``context.assert_owner``
checks every frame). What a frame draws is decided by the GL-free planner
(:func:`server.plan.frame.plan_frame`): cells, cameras, meshes and LOD levels, tiers, features
and passes. This module turns a :class:`~server.plan.frame.FramePlan` into GL calls, and answers
the planner's questions about meshes and paints (:class:`RendererAssets`) from what it has
uploaded. Equal states give equal frames: nothing here depends on time or on the order of earlier
frames except caches keyed by their inputs.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import replace
from typing import Any

import moderngl
import numpy as np

from server.geometry.mesh import Mesh, make_mesh
from server.geometry.simplify import LodChain, lod_chain
from server.paint.environment import BUILTIN_ENVIRONMENTS
from server.plan.assets import MeshInfo, PaintInfo, paint_info
from server.plan.camera import CameraPlan, vec3
from server.plan.config import RenderConfig
from server.plan.frame import MERGED, SURFACE, DrawPlan, FramePlan, plan_frame
from server.plan.placement import IDENTITY, Placement
from server.plan.stereo import anaglyph
from server.scene import Light, SceneState
from server.stream.frames import DepthBlock
from server.view.framing import MeshSurface

from .compositor import Compositor, Targets
from .depth import depth_block, stride_for
from .context import adopt_context, assert_owner, check_gl, create_context
from .passes.base import FrameUniforms, MeshGPU, light_arrays
from .passes.glass import GlassPass
from .passes.lightmap import LightMapPass
from .passes.merged import MergedPass
from .passes.multi import MultiPass
from .passes.resources import EnvironmentGPU, PaintGPU, upload_paint
from .passes.shader import ProgramCache
from .passes.surface import SurfacePass
from .stage import StageRenderer

#: Paints kept on the GPU; beyond it the least recently used is freed (4 viewports x 2 sessions).
PAINT_CACHE_ENTRIES = 8
#: Environments kept built: every built-in one (the warm-up builds them while no session is open,
#: so that a switch costs no build: 2.7-7 s on the loaded 2-core llvmpipe machine, holding every
#: session's frames) and one uploaded .hdr; beyond that the least recently used is freed (~22 MiB
#: each in the render process with RGB32F cubes and the blurs kept; ~3 MiB now, RGB9_E5 cubes).
ENVIRONMENT_CACHE_ENTRIES = len(BUILTIN_ENVIRONMENTS) + 1


def frame_uniforms(camera: CameraPlan, lights: Sequence[Light], exposure_ev: float = 0.0,
                   adaptation: np.ndarray | None = None) -> FrameUniforms:
    """The per-view uniforms of one cell: its camera and the frame's lights."""
    view = camera.view
    direction, rgb, count = light_arrays(lights)
    key = max(lights, key=lambda light: light.irradiance).to_light() if lights else (0.0, 1.0, 0.0)
    return FrameUniforms(
        view_proj=(camera.projection @ view).astype(np.float32),
        view_rot=view[:3, :3].astype(np.float32),
        eye=np.asarray(camera.eye).astype(np.float32),
        light_dir=direction,
        light_rgb=rgb,
        light_count=count,
        key_light=tuple(float(x) for x in key),
        exposure_ev=float(exposure_ev),
        adaptation=np.eye(3, dtype=np.float32) if adaptation is None else np.asarray(adaptation, np.float32),
    )


def placed_mesh(mesh: Mesh, placement: Placement, name: str) -> Mesh:
    """``mesh`` moved into the world by ``placement`` (the passes shade in world space and have no
    model-matrix uniform, so a placed copy is uploaded once per placement and level)."""
    positions = placement.to_world(mesh.positions)
    normals = np.asarray(mesh.normals, np.float64) @ placement.rotation.T
    return make_mesh(name, positions, normals, mesh.indices, painted=mesh.painted, base_colour=mesh.base_colour,
                     transmission=0.0 if mesh.transmission is None else mesh.transmission)


def _default_paints():
    from server.paint.catalog import load_builtin_paints

    return load_builtin_paints()


def _default_bake(paint):
    from server.paint.bake import bake_paint

    return bake_paint(paint)


def _default_mesh(name: str):
    from server.geometry.builtin import resolve_mesh

    return resolve_mesh(name)


def _default_environment(name: str):
    from server.paint import environment

    return environment.load_environment(name)


def _resolver(source, what: str) -> Callable[[str], Any] | None:
    if source is None or callable(source):
        return source
    if isinstance(source, Mapping):
        def lookup(key: str):
            try:
                return source[key]
            except KeyError:
                raise KeyError(f"{what} {key!r} not found; known: {', '.join(sorted(source))}") from None
        return lookup
    raise TypeError(f"{what}: expected a dict or a callable, got {type(source).__name__}")


class _ChainErrors:
    """The errors of a mesh's LOD chain for the planner; the chain (and each level) built the
    first time the planner asks (a still frame never does)."""

    def __init__(self, mesh: Mesh):
        self._mesh = mesh

    def error_m(self, level: int) -> float | None:
        return lod_chain(self._mesh).error_m(level)


class RendererAssets:
    """The planner's :class:`~server.plan.assets.SceneAssets`, answered from a renderer's caches
    (a mesh is uploaded, a paint baked and uploaded, the first time the planner names it)."""

    def __init__(self, renderer: Renderer):
        self._renderer = renderer

    def mesh(self, name: str) -> MeshInfo:
        r = self._renderer
        gpu = r.mesh(name)
        lo, hi = gpu.bounds
        return MeshInfo(name, vec3(lo), vec3(hi), gpu.triangles, gpu.closed_fraction, _ChainErrors(r.mesh_file(name)))

    def paint(self, paint_id: str) -> PaintInfo:
        return self._renderer.paint_info(paint_id)

    def surface(self, name: str) -> MeshSurface:
        """The mesh's triangles for the planner's zoom stop (``plan.frame.keep_outside``)."""
        return self._renderer.mesh_surface(name)


class Renderer:
    """Renders a :class:`SceneState` into an 8-bit frame by planning it and executing the plan.

    Satisfies :class:`server.plan.contract.Renderer`.

    Parameters
    ----------
    ctx
        A context from :func:`server.render.context.create_context`; None creates one (on the
        calling thread, which then owns it).
    config
        :class:`~server.plan.config.RenderConfig` (None: the defaults of ``Settings``).
    paints
        id -> ``PaintFile``: a dict or a callable; default the built-in catalog.
    meshes
        name -> ``Mesh``; default ``server.geometry.builtin`` (built-ins, else a file path).
    environments
        name -> ``Environment`` (``radiance(directions, blur_rad)``, ``irradiance(normals)``); default
        ``server.paint.environment.load_environment`` (presets or .hdr).
    textures
        ``PaintFile`` -> ``PaintTextures``; default ``server.paint.bake.bake_paint``.
    """

    def __init__(self, ctx: moderngl.Context | None = None, config: RenderConfig | None = None, paints=None,
                 meshes=None, environments=None, textures=None):
        if ctx is None:
            ctx = create_context()
        else:
            adopt_context(ctx)
        self.ctx = ctx
        config = config or RenderConfig.from_settings()
        self.config = replace(config, max_samples=min(config.max_samples, max(1, ctx.max_samples)))
        self._paint_source = _resolver(paints, "paint")
        self._mesh_source = _resolver(meshes, "mesh") or _default_mesh
        #: meshes are the built-ins and files by name (what the server process resolves too)
        self.default_meshes = meshes is None
        self._env_source = _resolver(environments, "environment") or _default_environment
        self._bake = textures or _default_bake
        self.assets = RendererAssets(self)
        self.programs = ProgramCache(ctx)
        self.surface = SurfacePass(self.programs)
        self.lightmaps = LightMapPass(self.programs)
        self.merged = MergedPass(self.programs, self.lightmaps)
        self.multi = MultiPass(self.programs, self.surface)
        self.glass = GlassPass(self.programs)
        self.compositor = Compositor(self.programs)
        #: floor, contact shadow and backdrop (server/stage/), composited under the surfaces
        self.stage = StageRenderer(self)
        #: drawing through the floor's mirror (det -1 view): front faces are clockwise
        self.mirrored = False
        self._mesh_files: dict[str, Mesh] = {}
        self._surfaces: dict[str, MeshSurface] = {}
        self._meshes: dict[str, MeshGPU] = {}
        self._levels: dict[tuple[str, int, Placement], MeshGPU] = {}
        self._environments: OrderedDict[str, EnvironmentGPU] = OrderedDict()
        #: the environment of the last frame: its CPU-side map outlives release_idle
        self._env_shown: str | None = None
        self._paints: OrderedDict[str, PaintGPU] = OrderedDict()
        self._paint_info: dict[str, PaintInfo] = {}
        self._paint_files: dict[str, object] = {}
        #: shader variants the warm-up has executed (server/render/warmup.py)
        self._warm_variants: set = set()
        #: the plan the last frame executed (tiers, levels, features of every draw)
        self.last_plan: FramePlan | None = None
        #: triangles the last frame drew, summed over its draws
        self.last_triangles = 0
        check_gl(ctx, "Renderer()")

    # --- resources -------------------------------------------------------------------------

    def paint_file(self, paint_id: str):
        if paint_id not in self._paint_files:
            if self._paint_source is None:
                self._paint_source = _resolver(_default_paints(), "paint")
            self._paint_files[paint_id] = self._paint_source(paint_id)
        return self._paint_files[paint_id]

    def paint(self, paint_id: str) -> PaintGPU:
        gpu = self._paints.get(paint_id)
        if gpu is None:
            paint = self.paint_file(paint_id)
            textures = self._bake(paint)
            gpu = upload_paint(self.ctx, paint_id, textures)
            self._paints[paint_id] = gpu
            self._paint_info[paint_id] = paint_info(paint, textures)
            while len(self._paints) > PAINT_CACHE_ENTRIES:
                old_id, old = self._paints.popitem(last=False)
                self._paint_info.pop(old_id, None)
                old.release()
        else:
            self._paints.move_to_end(paint_id)
        return gpu

    def paint_info(self, paint_id: str) -> PaintInfo:
        """What the planner knows of a paint (baked and uploaded on first use)."""
        self.paint(paint_id)
        return self._paint_info[paint_id]

    def mesh_file(self, name: str) -> Mesh:
        """The :class:`~server.geometry.mesh.Mesh` of ``name``, read once."""
        if name not in self._mesh_files:
            self._mesh_files[name] = self._mesh_source(name)
        return self._mesh_files[name]

    def mesh(self, name: str) -> MeshGPU:
        if name not in self._meshes:
            self._meshes[name] = MeshGPU(self.ctx, self.mesh_file(name))
        return self._meshes[name]

    def mesh_surface(self, name: str) -> MeshSurface:
        """Ray caster of mesh ``name`` (the full mesh: the zoom stop is on the surface drawn)."""
        if name not in self._surfaces:
            if self.default_meshes:
                # the server process's zoom stop maps the same disk cache (server/view/framing.py):
                # its pages are shared between the two processes, where a copy built here was
                # ~15 MiB of the render process's own (issue 16, memory)
                from server.view.framing import zoom_surface

                try:
                    self._surfaces[name] = zoom_surface(name)[0]
                    return self._surfaces[name]
                except (OSError, ValueError):
                    pass
            mesh = self.mesh_file(name)
            self._surfaces[name] = MeshSurface(mesh.positions, mesh.indices)
        return self._surfaces[name]

    def lod_chain(self, name: str) -> LodChain:
        """The geometric LOD chain of mesh ``name`` (levels built on first use)."""
        return lod_chain(self.mesh_file(name))

    def draw_mesh(self, draw: DrawPlan) -> MeshGPU:
        """The mesh a draw asks for: its LOD level, placed (each uploaded once)."""
        return self.mesh_level(draw.mesh, draw.level, draw.placement)

    def mesh_level(self, name: str, level: int, placement: Placement = IDENTITY) -> MeshGPU:
        """Level ``level`` of mesh ``name``'s LOD chain, placed (each uploaded once)."""
        if level == 0 and placement == IDENTITY:
            return self.mesh(name)
        key = (name, level, placement)
        gpu = self._levels.get(key)
        if gpu is None:
            source = self.mesh_file(name)
            if level:
                lod = self.lod_chain(name).level(level)
                if lod is None:
                    raise ValueError(f"mesh {name!r} has no LOD level {level}")
                source = lod.mesh
            if placement != IDENTITY:
                source = placed_mesh(source, placement, f"{name}-lod{level}-placed")
            gpu = self._levels[key] = MeshGPU(self.ctx, source)
        return gpu

    def environment(self, name: str) -> EnvironmentGPU:
        """The maps of environment ``name``, built on first use and kept in a least-recently-used
        cache of :data:`ENVIRONMENT_CACHE_ENTRIES` (issue 16, memory: each built-in environment
        held ~22 MiB in the render process, its RGB32F cubes and the CPU-side blurs they came
        from; now ~3 MiB of RGB9_E5 cubes, the blurs not kept and the map released at
        :meth:`release_idle`: the bound is for uploaded environments)."""
        gpu = self._environments.get(name)
        if gpu is None:
            gpu = self._environments[name] = EnvironmentGPU(self.ctx, self._env_source(name), name)
            while len(self._environments) > ENVIRONMENT_CACHE_ENTRIES:
                _, old = self._environments.popitem(last=False)
                old.release()
                drop = getattr(old.environment, "drop_caches", None)
                if drop is not None:  # its blurs and irradiance table: rebuilt on its next use
                    drop()
        else:
            self._environments.move_to_end(name)
        self._env_shown = name
        return gpu

    def release_paints(self, paint_ids: Sequence[str] | None = None) -> None:
        """Free the GPU copies of ``paint_ids`` (all when None): a session closing, a paint edited."""
        for paint_id in list(self._paints if paint_ids is None else paint_ids):
            gpu = self._paints.pop(paint_id, None)
            if gpu is not None:
                gpu.release()
            self._paint_info.pop(paint_id, None)
            self._paint_files.pop(paint_id, None)

    def release_placed(self) -> None:
        """Free the placed copies of meshes (a traffic scene's cars); LOD levels in place stay."""
        for key in [k for k in self._levels if k[2] != IDENTITY]:
            self._levels.pop(key).release()

    def release_idle(self) -> None:
        """Free what only a frame in progress needs: the render targets (a 1280 x 720 still
        frame's MSAA set is ~60 MiB); the next frame allocates its own again (a few ms). The
        render process calls it when its sessions pause (server/stream/render_process.py).

        Also the CPU-side maps of the environments but the last frame's: 6 MiB a built-in, read
        only to build a cube for a blur not built yet (a new paint's DOI, a floor roughness), and
        then rebuilt bit for bit (0.1-0.7 s; issue 16, memory). Here, not on a switch: sessions in
        two environments, or the warm-up's steps between swatches, would rebuild them in turn."""
        self.compositor.release_targets()
        for name, gpu in self._environments.items():
            release = getattr(gpu.environment, "release_map", None)
            if name != self._env_shown and release is not None:
                release()

    def release(self) -> None:
        """Free every GL object this renderer made (the context itself stays)."""
        self.release_paints()
        for mesh in [*self._meshes.values(), *self._levels.values()]:
            mesh.release()
        self._levels.clear()
        for env in self._environments.values():
            env.release()
        self._meshes.clear()
        self._mesh_files.clear()
        self._environments.clear()
        self.lightmaps.release()
        self.stage.release()
        self.compositor.release()
        self.programs.release()

    # --- plans -----------------------------------------------------------------------------

    def plan(self, state: SceneState, quality: str | None = None, **options: Any) -> FramePlan:
        """The frame plan of ``state`` under this renderer's config (``options``: those of
        :func:`server.plan.frame.plan_frame`: size, samples, labels, coarse, linear)."""
        return plan_frame(state, self.config, self.assets, quality, **options)

    def render(self, state: SceneState, quality: str | None = None, labels: bool = True) -> np.ndarray:
        """The frame of ``state``: (H, W, 3) uint8 display sRGB, top row first.

        ``quality`` 'interactive' | 'still' (None: from ``state.quality``, 'auto' following
        ``state.interacting``).
        """
        return self.execute(self.plan(state, quality, labels=labels))

    def render_with_depth(self, state: SceneState, quality: str | None = None,
                          stride: int | None = None) -> tuple[np.ndarray, DepthBlock | None]:
        """As :meth:`render`, with the frame's depth for the page's reprojection
        (:mod:`server.render.depth`; ``stride`` default :func:`~server.render.depth.stride_for` the
        frame's width): None unless the frame is one single-sample cell (no
        comparison layout, no stereo), the frames a reprojection can redraw."""
        plan = self.plan(state, quality)
        if plan.stereo is not None or len(plan.cells) != 1 or plan.samples != 1:
            return self.execute(plan), None
        targets = self._draw(plan)
        frame = self.compositor.read(targets)
        window = self.compositor.read_depth(targets)
        check_gl(self.ctx, "Renderer.render_with_depth")
        return frame, depth_block(window, plan.cells[0].camera, stride or stride_for(plan.size[0]))

    def render_at(self, state: SceneState, size: tuple[int, int], samples: int = 1, labels: bool = True,
                  coarse: bool = False) -> np.ndarray:
        """As :meth:`render` at an explicit frame ``size`` (width, height) and MSAA ``samples``
        (benchmarks: the paper's 500 x 500 without antialiasing); ``coarse`` draws the
        interactive tier's LOD level (within ``config.interactive_max_error_px``)."""
        return self.execute(self.plan(state, size=size, samples=samples, labels=labels, coarse=coarse))

    def render_linear(self, state: SceneState, size: tuple[int, int] | None = None, samples: int = 1) -> np.ndarray:
        """The scene-linear frame (H, W, 4) float32 before the display transform (alpha: 1 where
        geometry was drawn), for comparisons against the reference evaluator."""
        return self.execute_linear(self.plan(state, "still", size=size, samples=samples, labels=False, coarse=False,
                                             linear=True))

    def prepare(self, state: SceneState) -> None:
        """Build now what the interactive tier of ``state`` draws (the coarse car: levels of the
        mesh's LOD chain, whose first build on a machine measures their errors, seconds for the
        built-in car), so the first drag after a still frame does not wait for it. The scheduler
        calls it after a still frame once nothing waits (server/stream/scheduler.py); it is a
        lookup once built."""
        plan = self.plan(state, "interactive")
        for draw in plan.draws:
            self.draw_mesh(draw)
        self.stage.prepare(plan)  # and the coarser car its floor reflects

    def warm_up_steps(self, state: SceneState) -> list[str]:
        """The steps of :func:`server.render.warmup.plan_steps` for sessions that start from ``state``."""
        from .warmup import plan_steps

        return plan_steps(state)

    def warm_up(self, state: SceneState, step: str) -> None:
        """Do one warm-up step (:mod:`server.render.warmup`): what a first frame would build, now."""
        from .warmup import run_step

        run_step(self, state, step, self._warm_variants)

    def execute(self, plan: FramePlan) -> np.ndarray:
        """Draw ``plan``; the displayed frame (H, W, 3) uint8, top row first (an anaglyph plan:
        each eye drawn as a frame of its own, then mixed, server/plan/stereo.py)."""
        if plan.stereo == "anaglyph":
            left, right = (self.execute(replace(plan, cells=(cell,), stereo=None)) for cell in plan.cells)
            self.last_plan = plan
            return anaglyph(left, right)
        frame = self.compositor.read(self._draw(plan))
        check_gl(self.ctx, "Renderer.execute")
        return frame

    def execute_linear(self, plan: FramePlan) -> np.ndarray:
        """Draw ``plan`` (planned with ``linear=True``); the scene-linear frame (H, W, 4) float32."""
        if plan.display_out:
            raise ValueError("a linear read-back needs a plan without the display fold (plan it with linear=True)")
        image = self.compositor.read_linear(self._draw(plan))
        check_gl(self.ctx, "Renderer.execute_linear")
        return image

    def _draw(self, plan: FramePlan) -> Targets:
        assert_owner(self.ctx)
        check_gl(self.ctx, "before frame")
        environment = self.environment(plan.environment)
        targets = self.compositor.targets(plan.size, plan.samples)
        under = self.stage.under(plan, environment)  # bakes first: they may take a while
        self.compositor.begin(targets, plan.display_out, plan.exposure_ev, transparent=under is not None,
                              adaptation=plan.adaptation if under is not None else None)  # a stage: all adapted
        triangles = 0
        labels = []
        for cell in plan.cells:
            self.compositor.cell(targets, cell, transparent=under is not None)
            frame = frame_uniforms(cell.camera, plan.lights, plan.exposure_ev, plan.adaptation_matrix)
            for draw in cell.draws:
                mesh = self.draw_mesh(draw)
                triangles += mesh.triangles
                self.draw(draw, mesh, environment, frame)
            if cell.label is not None:
                labels.append((cell.label, cell.scissor))
        self.compositor.finish(targets, plan.exposure_ev, labels, list(plan.dividers), plan.label_scale, under,
                               plan.adaptation_matrix)
        self.last_plan, self.last_triangles = plan, triangles
        return targets

    def cull(self, cull: bool) -> None:
        """Back-face culling on or off (counter-clockwise front faces; clockwise while
        :attr:`mirrored`: the floor's reflection draws the car through a mirror, server/render/stage.py)."""
        if cull:
            self.ctx.enable(moderngl.CULL_FACE)
            self.ctx.cull_face = "back"
            self.ctx.front_face = "cw" if self.mirrored else "ccw"
        else:
            self.ctx.disable(moderngl.CULL_FACE)

    def draw(self, draw: DrawPlan, mesh: MeshGPU, environment: EnvironmentGPU, frame: FrameUniforms) -> None:
        """Run the passes of one draw."""
        paint = self.paint(draw.paint)
        features = draw.features
        # bakes first: a bake binds its own framebuffer and state, the draw's state comes after
        if draw.passes == (MERGED,):
            self.lightmaps.get("merged", paint, environment, frame, features.ambient)
            self.cull(draw.cull_back_faces)
            self.merged.render(mesh, paint, environment, frame, display_out=features.display_out, ambient=features.ambient)
            return
        light_sphere = self.lightmaps.get("lights", paint, environment, frame) if features.light_mode == "spheremap" else None
        env_sphere = self.lightmaps.get("env", paint, environment, frame) if features.environment == "sphere" else None
        self.cull(draw.cull_back_faces)
        if draw.passes == (SURFACE,):
            self.surface.render(mesh, paint, environment, frame, features, light_sphere, env_sphere)
            if self.surface.glass_apart:
                self.glass.render(mesh, environment, frame, features.display_out)  # after the opaque parts
        else:
            self.multi.render(mesh, paint, environment, frame, features, draw.passes, light_sphere, env_sphere)


@contextmanager
def configured(renderer: Renderer, **changes: Any) -> Iterator[RenderConfig]:
    """``renderer.config`` with ``changes`` (fields of :class:`RenderConfig`) inside the block,
    restored after it (benchmarks and tests switch features this way)."""
    previous = renderer.config
    renderer.config = replace(previous, **changes)
    try:
        yield renderer.config
    finally:
        renderer.config = previous
