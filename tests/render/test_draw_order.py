"""Front-to-back pre-sorted index ranges (passes/base.py): the same triangles, sorted, and the
same image as the file's order."""

from __future__ import annotations

import numpy as np

import server.render.passes.base as base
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
    monkeypatch.setattr(base.MeshGPU, "draw", lambda self, program, frame=None: original(self, program, None))
    plain_frame = renderer.render_at(state, (256, 144))
    assert np.array_equal(sorted_frame, plain_frame)
