"""The traffic scene (issue 6 item 3): cars where they are asked to be, LOD per car, and the
automatic tiers close to all full (small frame; the benchmark measures the full-size case)."""

from __future__ import annotations

import numpy as np
import pytest

from server.bench.common import delta_E_stats, display
from server.render.mesh import builtin_mesh
from server.render.traffic import (FAR_CAR_M, NEAR_CAR_M, TrafficRenderer, TrafficScene, build_traffic,
                                   cluster_decimate)

SIZE = (192, 108)


def test_build_traffic_places_cars_on_the_road():
    scene = build_traffic(40, seed=3)
    z = np.array([c.position_m[2] for c in scene.cars])
    assert len(scene.cars) == 40
    assert z.min() >= NEAR_CAR_M - 1e-9 and z.max() <= FAR_CAR_M + 6.0 * 4
    assert len({c.paint_id for c in scene.cars}) >= 4, "mixed paints"
    with pytest.raises(ValueError, match="n_cars"):
        build_traffic(0)


def test_cluster_decimate_keeps_the_shape():
    car = builtin_mesh("car")
    coarse = cluster_decimate(car, 0.1)
    assert coarse.indices.size < car.indices.size / 4
    lo, hi = (np.asarray(b) for b in car.bounds)
    clo, chi = (np.asarray(b) for b in coarse.bounds)
    assert np.abs(clo - lo).max() < 0.1 and np.abs(chi - hi).max() < 0.1, "bounds move by under one cell"
    assert np.allclose(np.linalg.norm(coarse.normals, axis=1), 1.0, atol=1e-4)
    with pytest.raises(ValueError, match="cell_m"):
        cluster_decimate(car, 0.0)


def test_one_car_lands_where_placed(renderer):
    """A single car straight ahead covers the centre of the frame; moved to -X (the driver's
    right: +X is left looking down +Z with +Y up) it covers the right half only."""
    from server.render.traffic import CarInstance

    for x, side in ((0.0, "centre"), (-1.75, "right")):
        scene = TrafficScene(cars=[CarInstance((x, 0.0, 8.0), 0.0, "red-solid")])
        traffic = TrafficRenderer(renderer, scene)
        try:
            drawn = traffic.render_linear(SIZE, "full", "full")[..., 3] > 0.5
        finally:
            traffic.release()
        columns = np.nonzero(drawn.any(axis=0))[0]
        assert columns.size > 10
        if side == "centre":
            assert columns.min() < SIZE[0] / 2 < columns.max()
        else:
            assert columns.min() > SIZE[0] * 0.45 and columns.mean() > SIZE[0] / 2


def test_auto_lod_close_to_all_full(renderer):
    """Issue 6's budget (mean ΔE00 <= 1.0 over the image) at 320x180; below that size most cars
    are merged and the merged tier's own error (lod.py) dominates."""
    size = (320, 180)
    scene = build_traffic(30, seed=1)
    traffic = TrafficRenderer(renderer, scene)
    try:
        auto = traffic.render_linear(size, "auto", "auto")
        tiers = list(traffic.last_tiers)
        full = traffic.render_linear(size, "full", "full")
    finally:
        traffic.release()
    assert np.isfinite(auto).all() and np.isfinite(full).all()
    assert "merged" in tiers and tiers.count("merged") < len(tiers), "near cars shaded, far cars merged"
    cars = full[..., 3] > 0.5
    assert cars.sum() > 500
    stats = delta_E_stats(display(auto), display(full), np.ones(cars.shape, bool))
    assert stats["mean"] <= 1.0, f"auto vs all full over the image: {stats}"
