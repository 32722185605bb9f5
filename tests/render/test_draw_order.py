"""Front-to-back pre-sorted index ranges (passes/base.py): the same triangles, sorted, and the
same image as the file's order."""

from __future__ import annotations

import numpy as np
import pytest

import server.render.passes.base as base
from server.paint import colorimetry
from server.scene import SceneState, Viewport


def test_depth_orders_are_sorted_permutations():
    rng = np.random.default_rng(3)
    positions = rng.normal(size=(300, 3))
    indices = rng.integers(0, 300, size=(500, 3)).astype(np.uint32)
    orders = base.depth_orders(indices.reshape(-1), positions)
    assert orders.shape == (1 + len(base.ORDER_DIRECTIONS), indices.size)
    assert np.array_equal(orders[0], indices.reshape(-1))
    for order, d in zip(orders[1:], base.ORDER_DIRECTIONS):
        tri = order.reshape(-1, 3)
        assert sorted(map(tuple, tri)) == sorted(map(tuple, indices))  # a permutation of whole triangles
        depth = positions[tri].mean(axis=1) @ d
        slab = np.floor((depth - depth.min()) / (np.ptp(depth) + 1e-12) * base.ORDER_SLABS).clip(0, base.ORDER_SLABS - 1)
        assert np.all(np.diff(slab) >= 0)  # nearest slab first for a camera looking along d
        assert np.ptp(depth[: len(depth) // 4]) < np.ptp(depth)  # and really sorted, not the file order
        # inside a slab the file's order is kept (vertex-cache locality)
        first = slab == slab[0]
        original = {tuple(t): i for i, t in enumerate(indices)}
        assert np.all(np.diff([original[tuple(t)] for t in tri[first]]) > 0)


def test_sorted_draw_gives_the_same_frame(renderer, monkeypatch):
    state = SceneState(paints=["blue-metallic"], viewport=Viewport(width_px=256, height_px=144),
                       camera={"azimuth_deg": 130.0, "elevation_deg": 25.0})
    assert renderer.mesh("car").sorted, "the built-in car is above ORDER_MIN_TRIANGLES"
    sorted_frame = renderer.render_at(state, (256, 144))
    original = base.MeshGPU.draw
    monkeypatch.setattr(base.MeshGPU, "draw", lambda self, program, frame=None, group=None: original(self, program, None, group))
    plain_frame = renderer.render_at(state, (256, 144))
    assert np.array_equal(sorted_frame, plain_frame)


def test_unpainted_triangles_come_first_in_every_range(renderer):
    mesh = renderer.mesh("car")
    car = renderer._mesh_source("car")
    painted = np.asarray(car.painted) > 0.0
    glass = np.asarray(car.transmission) > 0.0
    tri = np.asarray(car.indices).reshape(-1, 3)
    assert mesh.glass_count == 3 * int(glass[tri].any(axis=1).sum()) > 0
    assert mesh.unpainted_count == 3 * int((~painted[tri].any(axis=1) & ~glass[tri].any(axis=1)).sum()) > 0
    ranges = np.frombuffer(mesh.ibo.read(), np.uint16 if mesh.index_size == 2 else np.uint32).reshape(-1, mesh.index_count)
    opaque = mesh.index_count - mesh.glass_count
    for order in ranges:
        head, body = order[: mesh.unpainted_count].reshape(-1, 3), order[mesh.unpainted_count:opaque].reshape(-1, 3)
        assert not painted[head].any() and not glass[head].any() and painted[body].any(axis=1).all()
        assert glass[order[opaque:].reshape(-1, 3)].any(axis=1).all()
        assert sorted(map(tuple, order.reshape(-1, 3))) == sorted(map(tuple, tri))


@pytest.mark.parametrize("light_mode", ["explicit", "vertex", "spheremap"])
@pytest.mark.parametrize("passes", ["single", "multi"])
def test_unpainted_parts_drawn_apart_give_the_same_frame(renderer, light_mode, passes):
    """SurfacePass draws glass, tyres and trim with the UNPAINTED variant (no paint work): the
    frame is the one-program frame, full tier (flakes, peel) and interactive included."""
    state = SceneState(paints=["blue-metallic"], viewport=Viewport(width_px=256, height_px=144), light_mode=light_mode,
                       passes=passes, lod="full", camera={"distance_m": 3.0, "azimuth_deg": 60.0})
    try:
        split = renderer.render_linear(state, (256, 144))
        renderer.surface.split_unpainted = False
        whole = renderer.render_linear(state, (256, 144))
    finally:
        renderer.surface.split_unpainted = True
    assert (split[..., 3] > 0.5).sum() > 5000
    if light_mode == "spheremap":
        # the one-program frame looked the unpainted parts' light up with the paint's peel normal
        stats = colorimetry.image_delta_E(colorimetry.display_encode(split[..., :3]), colorimetry.display_encode(whole[..., :3]))
        assert stats.mean < 0.05 and stats.p95 < 0.5, stats
    else:
        np.testing.assert_allclose(split, whole, atol=1e-6)
