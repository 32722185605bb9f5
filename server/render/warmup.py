"""Warm-up: build at start what a session's first frames would otherwise build on first use.

Measured on the 2-core llvmpipe machine (loaded), a fresh render process with cold disk caches
took 7.6 s for its first still frame of the default state (bake, shader compiles) and 7.4 s for
its first interactive one (the car's LOD chain measured, the interactive variant compiled); with
warm disk caches still 2.9 s and 0.58 s. Each of these is paid once per process, so a session's
first drag was slower than its fifth (issue 16). The steps here pay them before the server says
it is ready (``/healthz``: ``ready``), one at a time, on the GL thread, between session frames:

* ``paint:<id>``: bake (or load from the disk cache) and upload the state's paints;
* ``environment:<name>``: the environment's maps;
* ``mesh:<name>``: upload the mesh and build every level of its LOD chain (the interactive tier
  draws them), each level uploaded;
* ``variants:<layout>:<tier>``: execute the plans a page can reach in that layout and tier, at
  three camera distances (the page's zoom range and the default), each plan once with and
  without flakes and orange peel (the planner switches them by footprint, and a solid paint has
  no flakes) and with either lobe shadowing of the factored colour model (a paint's own).
  Executing, not only linking, matters on llvmpipe: it compiles its shader code at the first
  draw with a given state (target format, samples, blending). Plans whose draws add no new
  variant are skipped;
* ``ready``: a marker, not work: ``/healthz`` says ready from here (a first drag builds nothing);
* ``environment:<name>`` for the other built-in environments (measured: a first frame under a new
  one took 4.4-4.9 s, its maps and prefiltered lobes built; 0.5 s after), done after ``ready``
  so that a first session does not wait for them, yet before any environment switch of a
  session that starts a while after the server. They cost ~22 MiB each in the render process
  (~3 MiB since the cubes are RGB9_E5 and their blurs and maps are not kept, docs/page-speed.md sec. 4);
  building them on a switch instead (tried, for memory) made a first switch 7.1 s in
  ``bench page`` against 1.5-2.9 s and held every session's frames meanwhile, so they stay
  (``Renderer.environment`` keeps every built-in one and one upload).

The mesh step also writes the zoom stop's ray caster to its disk cache
(``server.view.framing.zoom_surface``), so that the server process never loads the mesh.

Everything is keyed by what it builds, so a step already done is a lookup, and the warm-up
changes no frame: equal states still give equal frames.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any

from server.paint.environment import BUILTIN_ENVIRONMENTS
from server.plan.frame import FramePlan
from server.scene import LAYOUT_PAINTS, Camera, Layout, SceneState, Viewport

log = logging.getLogger(__name__)

#: The step after which the server reports ready (server/stream/scheduler.py WarmUp).
READY = "ready"

TIERS = ("interactive", "still")
#: Camera distances rehearsed (m): the flake close-up preset, the default orbit, the page's
#: farthest zoom (webui/js/camera.js DISTANCE_RANGE_M) where the planner may merge passes.
DISTANCES_M = (0.12, 6.5, 40.0)
#: The viewport the variants are rehearsed at: what a frame compiles does not depend on its size,
#: and a small one keeps each still frame of the rehearsal cheap (~0.1 s on llvmpipe).
REHEARSAL_VIEWPORT = Viewport(width_px=640, height_px=360)


def plan_steps(state: SceneState) -> list[str]:
    """The warm-up steps for a server whose sessions start from ``state``, in order."""
    steps = [f"paint:{pid}" for pid in dict.fromkeys(state.paints)]
    steps += [f"environment:{state.environment}", f"mesh:{state.mesh}"]
    steps += [f"variants:{layout}:{tier}" for layout in LAYOUT_PAINTS for tier in TIERS]
    steps.append(READY)
    steps += [f"environment:{name}" for name in BUILTIN_ENVIRONMENTS if name != state.environment]
    return steps


def _share_zoom_surface(mesh: str) -> None:
    """Write the zoom stop's ray caster of ``mesh`` to its disk cache (server/view/framing.py
    ``zoom_surface``), built here from the mesh this process has loaded anyway, so that the
    server process maps the arrays from the file instead of loading the mesh (~70 MiB PSS)."""
    from server.view.framing import zoom_surface

    try:
        zoom_surface(mesh)
    except (OSError, ValueError) as exc:  # the server builds it itself then: memory, not correctness
        log.warning("zoom surface of %s not cached: %s", mesh, exc)


def _signature(plan: FramePlan) -> frozenset:
    return frozenset((plan.samples, plan.display_out, d.passes, d.features, d.cull_back_faces)
                     for c in plan.cells for d in c.draws)  # fmt: skip


def _with_features(plan: FramePlan, flakes: bool, peel: bool, vgroove: bool | None = None) -> FramePlan:
    def draw(d):
        if d.features.unpainted:
            return d
        features = replace(d.features, flakes=flakes, peel=peel)
        if vgroove is not None and features.factored:
            features = replace(features, lobe_vgroove=vgroove)
        return replace(d, features=features)

    cells = tuple(replace(c, draws=tuple(draw(d) for d in c.draws)) for c in plan.cells)
    return replace(plan, cells=cells)


def rehearsal_states(state: SceneState, layout: str) -> list[SceneState]:
    """The states rehearsed for ``layout``: ``state``'s first paint in every viewport, at each
    distance of :data:`DISTANCES_M`."""
    n = LAYOUT_PAINTS[layout][0]
    paints = [state.paints[0]] * n
    out = []
    for distance in DISTANCES_M:
        camera = Camera(**{**state.camera.model_dump(), "distance_m": distance})
        out.append(state.model_copy(update={"paints": paints, "layout": Layout(kind=layout), "camera": camera,
                                            "viewport": REHEARSAL_VIEWPORT}))  # fmt: skip
    return out


def run_step(renderer: Any, state: SceneState, step: str, seen: set) -> int:
    """Do one step of :func:`plan_steps` with ``renderer`` (a :class:`server.render.renderer.Renderer`,
    which imports this module); returns the frames it executed. ``seen`` collects the
    variants executed so far (kept by the caller across steps)."""
    kind, _, rest = step.partition(":")
    if step == READY:
        return 0
    if kind == "paint":
        renderer.paint(rest)
        return 0
    if kind == "environment":
        renderer.environment(rest)
        if rest != state.environment:  # its lobes for the default paint: one small still frame
            renderer.render(state.model_copy(update={"environment": rest, "viewport": REHEARSAL_VIEWPORT}), "still")
        return 1
    if kind == "mesh":
        renderer.mesh(rest)
        for index in range(1, len(renderer.lod_chain(rest).build_all())):
            renderer.mesh_level(rest, index)
        if getattr(renderer, "default_meshes", False):
            _share_zoom_surface(rest)
        return 0
    if kind != "variants":
        raise ValueError(f"unknown warm-up step {step!r}")
    layout, _, tier = rest.partition(":")
    has_flakes = renderer.paint_info(state.paints[0]).flakes is not None
    frames = 0
    for rehearsed in rehearsal_states(state, layout):
        base = renderer.plan(rehearsed, tier)
        factored = any(d.features.factored for c in base.cells for d in c.draws)
        for flakes in (False, True) if has_flakes else (False,):
            for peel in (False, True):
                # the factored colour model's lobe shadowing is the paint's (V-groove or Smith): both
                for vgroove in (False, True) if factored else (None,):
                    plan = _with_features(base, flakes, peel, vgroove)
                    signature = _signature(plan)
                    if signature <= seen:
                        continue
                    renderer.execute(plan)
                    seen |= signature
                    frames += 1
    return frames
