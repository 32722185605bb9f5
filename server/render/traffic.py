"""The traffic scene of the paper's driving-simulation case (sec. 3.4): many cars on a road.

A driver's camera looks down a straight four-lane road (+Z ahead); 30-100 cars stand in the
lanes at 5-300 m, the two right lanes (-X) driving away (heading 0: we see their tails), the two
left lanes (+X) oncoming (heading 180), in mixed catalog paints. Each car is one draw through the
renderer's own passes (``SurfacePass`` / ``MultiPass`` / ``MergedPass`` via ``Renderer``), with
its LOD tier chosen by :func:`server.render.lod.resolve_tier` from its own projected size.

The passes shade in world space and have no model-matrix uniform, so each car is uploaded once
as a world-space copy of the built-in car (an instanced draw would need a per-instance transform
in every shader). With ``geometry='auto'`` a car is drawn from a coarse copy made by vertex clustering
(:func:`cluster_decimate`) with the largest cell in :data:`CLUSTER_CELLS_M` that spans at most
:data:`CLUSTER_MAX_PX` pixels at the car: without it a car 300 m away costs the full car's ~105k
triangles of vertex work, as much as a near one (docs/renderer.md, 'Where the time goes'), and
the shading tiers of lod.py alone cannot make a road of cars cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from server.scene import Camera, Light, SceneState, default_lights

from . import lod
from .context import assert_owner, check_gl
from .mesh import Mesh, builtin_mesh, make_mesh
from .passes.base import FrameUniforms, MeshGPU, light_arrays
from .renderer import look_at, perspective

#: Lane centres, metres from the road's axis (3.5 m lanes, the usual motorway width). Looking
#: down +Z with +Y up, +X is the driver's left (the world frame is right-handed).
LANES_X_M = (-5.25, -1.75, 1.75, 5.25)
#: Heading per lane, degrees about +Y: the right lanes (-X) drive away, the left lanes (+X) are
#: oncoming (heading 180: the car's front, +Z, toward us).
LANE_HEADING_DEG = (0.0, 0.0, 180.0, 180.0)
#: Driver's eye height, metres (a saloon car's seat).
EYE_HEIGHT_M = 1.2
#: Nearest and farthest car, metres ahead of the camera (issue 6: 5-300 m).
NEAR_CAR_M, FAR_CAR_M = 5.0, 300.0
#: Clustering cells of the coarse car copies, metres (the geometric LOD chain).
CLUSTER_CELLS_M = (0.02, 0.04, 0.08, 0.16, 0.32, 0.64)
#: A coarse copy is used while its cell spans at most this many pixels (a clustered vertex
#: moves by at most 0.87 cell, half the cube's diagonal). Measured with
#: ``python -m server bench traffic`` (60 cars, 1280x720, docs/results/traffic.json; 2-core CPU,
#: llvmpipe): 0.5 px -> 1.6x the all-full rate, 1 px -> 2.3x, 2 px -> 3.0-3.4x, at image mean
#: ΔE00 0.008 / 0.025 / 0.12 against all full; but over the car pixels, and at 640x360 (the
#: interactive tier's size), 2 px is 2.6 mean ΔE00 against 0.42 at 1 px (0.08 at 0.5 px): the
#: image mean meets issue 6's budget at 2 px only because the background dilutes it. 1 px keeps
#: the cars themselves under half a JND at both sizes; the 3x target is then missed (2.3x).
#: The car's triangles are ~2 cm, so cells under 2 cm merge almost nothing: near cars stay at
#: full geometry, and closing the gap needs a real simplifier (quadric edge collapse on the
#: smooth body) or a coarser generated car, not a looser threshold.
CLUSTER_MAX_PX = 1.0
#: Paints of the traffic: solids, metallics, pearls, a colour shift.
TRAFFIC_PAINTS = ("silver-metallic", "blue-metallic", "red-solid", "white-pearl", "black-solid", "candy-red",
                  "merl-colour-shift", "midnight-blue")
LodChoice = str  # 'auto' | 'full' | 'merged' (any lod.TIERS name)


@dataclass(frozen=True)
class CarInstance:
    """One car: where, which way and in which paint.

    Attributes
    ----------
    position_m : (x, y, z)
        The car's origin (ground, centre of its footprint), world metres.
    heading_deg : float
        Rotation about +Y; 0 = the car's front toward +Z.
    paint_id : str
    """

    position_m: tuple[float, float, float]
    heading_deg: float
    paint_id: str


@dataclass
class TrafficScene:
    """Cars on the road, the camera and the lights of one traffic frame."""

    cars: list[CarInstance]
    camera: Camera = field(default_factory=lambda: Camera(target_m=(0.0, EYE_HEIGHT_M, 50.0), distance_m=50.0,
                                                          azimuth_deg=180.0, elevation_deg=0.0, fov_deg=50.0))
    lights: list[Light] = field(default_factory=default_lights)
    environment: str = "showroom"
    light_mode: str = "explicit"
    passes: str = "single"
    exposure_ev: float = 0.0


def build_traffic(n_cars: int = 60, seed: int = 0, paints=TRAFFIC_PAINTS) -> TrafficScene:
    """A road with ``n_cars`` cars (30-100) at 5-300 m, lanes and paints mixed by ``seed``.

    Distances are spaced geometrically (as traffic seen from a car appears: dense far away in
    the image), each car in a random lane with a small random offset, no two cars of a lane
    closer than 6 m.
    """
    if not 1 <= n_cars <= 200:
        raise ValueError(f"n_cars: must be 1..200, got {n_cars}")
    rng = np.random.default_rng(seed)
    distances = np.geomspace(NEAR_CAR_M, FAR_CAR_M, n_cars)
    last_in_lane = [-1e9] * len(LANES_X_M)
    cars = []
    for i, d in enumerate(distances):
        order = rng.permutation(len(LANES_X_M))
        lane = next((k for k in order if d - last_in_lane[k] >= 6.0), int(order[0]))
        if d - last_in_lane[lane] < 6.0:
            d = last_in_lane[lane] + 6.0
        last_in_lane[lane] = d
        x = LANES_X_M[lane] + rng.uniform(-0.3, 0.3)
        cars.append(CarInstance((float(x), 0.0, float(d)), LANE_HEADING_DEG[lane], paints[i % len(paints)]))
    return TrafficScene(cars=cars)


def cluster_decimate(mesh: Mesh, cell_m: float) -> Mesh:
    """A coarse copy of ``mesh`` by vertex clustering (Rossignac & Borrel 1993, "Multi-resolution
    3D approximations for rendering complex scenes"): vertices in one ``cell_m`` cube merge to
    their mean, normals to their normalised mean; triangles that collapse are dropped."""
    if not cell_m > 0.0:
        raise ValueError(f"cell_m: must be > 0 metres, got {cell_m}")
    positions = np.asarray(mesh.positions, np.float64)
    cells = np.floor((positions - positions.min(axis=0)) / cell_m).astype(np.int64)
    _, cluster, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.ravel()
    k = counts.size

    def mean(values):
        out = np.zeros((k, values.shape[1]))
        np.add.at(out, cluster, values)
        return out / counts[:, None]

    normals = mean(np.nan_to_num(np.asarray(mesh.normals, np.float64)))
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 1e-9, normals / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])
    painted = mean(np.asarray(mesh.painted, np.float64).reshape(-1, 1))[:, 0]
    tri = cluster[np.asarray(mesh.indices).reshape(-1, 3)]
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return make_mesh(f"{mesh.name}-cluster{cell_m:g}", mean(positions), normals, tri[keep],
                     painted=np.where(painted > 0.5, 1.0, 0.0), base_colour=mean(np.asarray(mesh.base_colour, np.float64)))


def _placed(mesh: Mesh, car: CarInstance, name: str) -> Mesh:
    """``mesh`` rotated by the car's heading about +Y and moved to its position (world metres)."""
    h = math.radians(car.heading_deg)
    rot = np.array([[math.cos(h), 0.0, math.sin(h)], [0.0, 1.0, 0.0], [-math.sin(h), 0.0, math.cos(h)]])
    positions = np.asarray(mesh.positions, np.float64) @ rot.T + np.asarray(car.position_m)
    normals = np.asarray(mesh.normals, np.float64) @ rot.T
    return make_mesh(name, positions, normals, mesh.indices, painted=mesh.painted, base_colour=mesh.base_colour)


class TrafficRenderer:
    """Draws a :class:`TrafficScene` through a :class:`server.render.renderer.Renderer`'s passes.

    Parameters
    ----------
    renderer : Renderer
        Its context, paints, environments, passes and compositor are used as they are.
    scene : TrafficScene
    base_mesh : str
        The built-in mesh every car is a copy of.
    """

    def __init__(self, renderer, scene: TrafficScene, base_mesh: str = "car"):
        self.renderer = renderer
        self.scene = scene
        self._base = builtin_mesh(base_mesh)
        self._coarse: dict[float, Mesh] = {}
        self._gpu: dict[tuple[int, float], MeshGPU] = {}
        self.last_tiers: list[str] = []
        self.last_cells: list[float] = []
        #: pixels a clustering cell may span (CLUSTER_MAX_PX; the benchmark sweeps it)
        self.max_cell_px = CLUSTER_MAX_PX
        self.last_triangles = 0

    def coarse(self, cell_m: float) -> Mesh:
        """The base car clustered at ``cell_m`` (0: the base car itself), made once."""
        if cell_m <= 0.0:
            return self._base
        if cell_m not in self._coarse:
            self._coarse[cell_m] = cluster_decimate(self._base, cell_m)
        return self._coarse[cell_m]

    def cell_for(self, ppm: float) -> float:
        """The coarsest clustering cell (metres; 0 = full mesh) spanning <= :attr:`max_cell_px` at ``ppm``."""
        fitting = [c for c in CLUSTER_CELLS_M if c * ppm <= self.max_cell_px]
        return max(fitting) if fitting else 0.0

    def _mesh(self, index: int, cell_m: float) -> MeshGPU:
        key = (index, cell_m)
        gpu = self._gpu.get(key)
        if gpu is None:
            source = self.coarse(cell_m)
            gpu = self._gpu[key] = MeshGPU(self.renderer.ctx, _placed(source, self.scene.cars[index], f"car{index}-{cell_m:g}"))
        return gpu

    def frame(self, size: tuple[int, int]) -> FrameUniforms:
        """The camera and lights of the whole road: one projection for every car, so depth
        testing between cars is consistent (near 0.5 m, far past the farthest car)."""
        cam = self.scene.camera
        eye = cam.eye()
        view = look_at(eye, np.asarray(cam.target_m, np.float64))
        proj = perspective(cam.fov_deg, size[0] / max(size[1], 1), 0.5, FAR_CAR_M + 50.0)
        direction, rgb, count = light_arrays(self.scene.lights)
        lights = self.scene.lights
        key = max(lights, key=lambda light: light.irradiance).to_light() if lights else (0.0, 1.0, 0.0)
        return FrameUniforms(view_proj=(proj @ view).astype(np.float32), view_rot=view[:3, :3].astype(np.float32),
                             eye=eye.astype(np.float32), light_dir=direction, light_rgb=rgb, light_count=count,
                             key_light=tuple(float(x) for x in key))

    def projected(self, size: tuple[int, int]) -> list[float]:
        """Pixels per metre at each car's centre (lod.pixels_per_metre)."""
        eye = self.scene.camera.eye()
        return [lod.pixels_per_metre(float(np.linalg.norm(np.asarray(car.position_m) + (0.0, 0.7, 0.0) - eye)),
                                     self.scene.camera.fov_deg, size[1]) for car in self.scene.cars]

    def tiers(self, size: tuple[int, int], lod_mode: LodChoice) -> list[str]:
        """The tier of each car: ``lod_mode`` for every car, or from its projected size ('auto')."""
        r = self.renderer
        out = []
        for car, ppm in zip(self.scene.cars, self.projected(size)):
            paint = r.paint(car.paint_id)
            out.append(lod.resolve_tier(lod_mode, ppm, paint.flake_size_m, paint.peel_wavelength_m))
        return out

    def _draw(self, size: tuple[int, int], lod_mode: LodChoice, geometry: str):
        r = self.renderer
        assert_owner(r.ctx)
        check_gl(r.ctx, "before traffic frame")
        environment = r.environment(self.scene.environment)
        frame = self.frame(size)
        state = SceneState(paints=[self.scene.cars[0].paint_id], light_mode=self.scene.light_mode,
                           passes=self.scene.passes)
        targets = r.compositor.targets(size, 1)
        r.compositor.begin(targets)
        targets.scene.viewport = (0, 0, *size)
        tiers = self.tiers(size, lod_mode)
        if geometry not in ("auto", "full"):
            raise ValueError(f"geometry: must be 'auto' or 'full', got {geometry!r}")
        cells = [self.cell_for(ppm) if geometry == "auto" else 0.0 for ppm in self.projected(size)]
        # far to near is not needed (depth test), but near first lets early-z reject hidden far cars
        order = np.argsort([np.linalg.norm(np.asarray(c.position_m) - frame.eye) for c in self.scene.cars])
        self.last_triangles = 0
        for i in order:
            car, tier = self.scene.cars[i], tiers[i]
            paint = r.paint(car.paint_id)
            mesh = self._mesh(int(i), cells[i])
            self.last_triangles += mesh.triangles
            r._draw_paint(mesh, paint, environment, frame, r.features_for(state, paint, tier), tier, self.scene.passes)
        r.compositor.finish(targets, self.scene.exposure_ev)
        self.last_tiers = tiers
        self.last_cells = cells
        return targets

    def render(self, size: tuple[int, int], lod_mode: LodChoice = "auto", geometry: str = "auto") -> np.ndarray:
        """The traffic frame, (H, W, 3) uint8 display sRGB, top row first.

        ``lod_mode``: the shading tier of every car ('auto': per car from its projected size);
        ``geometry``: 'auto' (clustered copies by projected size) or 'full' (the full car)."""
        targets = self._draw(size, lod_mode, geometry)
        frame = self.renderer.compositor.read(targets)
        check_gl(self.renderer.ctx, "TrafficRenderer.render")
        return frame

    def render_linear(self, size: tuple[int, int], lod_mode: LodChoice = "auto", geometry: str = "auto") -> np.ndarray:
        """The scene-linear traffic frame, (H, W, 4) float32, alpha 1 where a car was drawn."""
        targets = self._draw(size, lod_mode, geometry)
        image = self.renderer.compositor.read_linear(targets)
        check_gl(self.renderer.ctx, "TrafficRenderer.render_linear")
        return image

    def release(self) -> None:
        """Free the car copies (the renderer's own objects stay)."""
        for gpu in self._gpu.values():
            gpu.release()
        self._gpu.clear()
