"""Flakes: average preservation at every mip level, glints that follow H, coverage and size."""

from __future__ import annotations

import numpy as np
import pytest

from server.paint import flakes as fl
from server.paint.schema import Flakes

FLAT_N = np.array([0.0, 0.0, 1.0])


def _dir(theta_deg: float, phi_deg: float = 0.0) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


# (V, L) pairs: specular at normal incidence, near specular off-axis, off-specular, grazing,
# one with H outside the grid's nodes, one with H between nodes
GEOMETRIES = [
    (_dir(0), _dir(0)),
    (_dir(30, 0), _dir(34, 180)),
    (_dir(45, 20), _dir(40, 150)),
    (_dir(80, 0), _dir(75, 95)),
    (_dir(15, 33), _dir(60, 250)),
    (_dir(5, 0), _dir(9.7, 181)),
]


@pytest.fixture(scope="module")
def textures():
    return {
        "typical": fl.build_flakes(Flakes(size_um=20, coverage=0.4, sparkle=2.0, orientation_spread_deg=8), size=128, seed=1),
        "dense-wide": fl.build_flakes(Flakes(size_um=40, coverage=0.95, sparkle=10.0, orientation_spread_deg=20), size=128, seed=2),
        "sparse-aligned": fl.build_flakes(Flakes(size_um=8, coverage=0.05, sparkle=1.0, orientation_spread_deg=0.0), size=128, seed=3),
    }


def _level_uv(size: int) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size]
    return np.stack([(xx + 0.5) / size, (yy + 0.5) / size], axis=-1)


@pytest.mark.parametrize("name", ["typical", "dense-wide", "sparse-aligned"])
def test_mean_is_one_at_every_level_and_geometry(textures, name):
    tex = textures[name]
    for k, level in enumerate(tex.levels):
        uv = _level_uv(level.shape[0])
        for V, L in GEOMETRIES:
            # the level's own glints at full strength, and the shader's faded factor
            for fade in (False, True):
                F = fl.flake_factor(tex, uv, float(k), FLAT_N, V, L, lod_fade=fade)
                assert abs(F.mean() - 1.0) < 1e-3, (name, k, fade, F.mean())
                assert F.min() >= 0.0


def test_levels_are_not_trivially_flat(textures):
    # the mean test means something only where the factor actually varies
    tex = textures["typical"]
    V, L = GEOMETRIES[1]
    for k in range(4):
        F = fl.flake_factor(tex, _level_uv(tex.levels[k].shape[0]), float(k), FLAT_N, V, L, lod_fade=False)
        assert F.std() > 0.1, (k, F.std())


def test_tilted_surface_mean_is_one(textures):
    # a surface whose normal is not an axis: its own tangent frame, same exactness
    tex = textures["typical"]
    N = np.array([0.3, 0.8, 0.52])
    N /= np.linalg.norm(N)
    T, B = fl.tangent_frame(N)
    V = 0.9 * N + 0.43 * T
    L = 0.8 * N - 0.5 * B + 0.3 * T
    F = fl.flake_factor(tex, _level_uv(tex.size), 0.0, N, V, L)
    assert abs(F.mean() - 1.0) < 1e-3


def test_glints_follow_the_half_vector(textures):
    tex = textures["typical"]
    level0 = tex.levels[0]
    uv = _level_uv(tex.size)
    lit = level0[..., 3] > 0.5
    bright_sets = []
    for H_dir in (_dir(0), _dir(8, 0), _dir(8, 90)):
        # V = L = H puts the half vector exactly there
        F = fl.flake_factor(tex, uv, 0.0, FLAT_N, H_dir, H_dir)
        top = F >= np.quantile(F[lit], 0.99)
        angles = np.degrees(np.arccos(np.clip(level0[top][:, :3] @ H_dir, -1, 1)))
        # the brightest 1 % of flake texels have normals within a few lobe widths of H
        assert np.median(angles) < 3 * np.degrees(fl.LOBE_RAD), np.median(angles)
        bright_sets.append(top)
    # and moving H lights other flakes
    overlap = (bright_sets[1] & bright_sets[2]).sum() / bright_sets[1].sum()
    assert overlap < 0.2


def test_coverage_size_and_spread(textures):
    for tex, cov in ((textures["typical"], 0.4), (textures["dense-wide"], 0.95), (textures["sparse-aligned"], 0.05)):
        assert abs(tex.coverage - cov) <= 1.0 / tex.size**2 + 1e-9
        assert abs(tex.levels[0][..., 3].astype(np.float64).mean() - tex.coverage) < 1e-9
    # one flake is TEXELS_PER_FLAKE texels across: the tile scales with the flake size
    assert textures["typical"].tile_m == pytest.approx(128 * 20e-6 / fl.TEXELS_PER_FLAKE)
    assert textures["dense-wide"].tile_m / textures["typical"].tile_m == pytest.approx(2.0)
    # mean flake area in texels ~ a disk of that diameter (fewer where Voronoi cells clip it)
    sparse = textures["sparse-aligned"]
    area = sparse.coverage * sparse.size**2 / sparse.flake_count
    assert 0.6 * np.pi * 4 <= area <= 1.1 * np.pi * 4
    # tilt spread: zero spread gives flat flakes, 20 deg gives a per-axis slope std ~ tan(20)
    n0 = sparse.levels[0][sparse.levels[0][..., 3] > 0][:, :3]
    assert np.allclose(n0, [0, 0, 1], atol=1e-6)
    lv = textures["dense-wide"].levels[0]
    n = np.unique(lv[lv[..., 3] > 0][:, :3], axis=0)
    slope = -n[:, :2] / n[:, 2:3]
    assert slope.std() == pytest.approx(np.tan(np.radians(20)), rel=0.1)


def test_correction_is_the_exact_mean_of_the_glint(textures):
    tex = textures["dense-wide"]
    grid = fl.correction_grid()
    level = tex.levels[2].reshape(-1, 4).astype(np.float64)
    for j, i in ((31, 31), (10, 40), (63, 0)):
        g = fl.glint(level[:, :3], grid[j, i])
        assert tex.correction[2, j, i] == pytest.approx(np.mean(level[:, 3] * g), rel=1e-5)


def test_lod_fade_and_sparkle():
    tex = fl.build_flakes(Flakes(size_um=20, coverage=0.4, sparkle=2.0), size=64, seed=0)
    uv = _level_uv(64)
    V, L = GEOMETRIES[1]
    assert fl.lod_weight(0.0) == 1.0 and fl.lod_weight(5.0) == 0.0
    assert np.all(np.diff(fl.lod_weight(np.linspace(-2, 6, 50))) <= 0)
    far = fl.flake_factor(tex, uv, 4.0, FLAT_N, V, L)  # a flake is 1/4 px: exactly the table colour
    assert np.all(far == 1.0)
    # sparkle 0: no glint, F = 1 everywhere
    none = fl.build_flakes(Flakes(size_um=20, coverage=0.4, sparkle=0.0), size=64, seed=0)
    assert np.all(fl.flake_factor(none, uv, 0.0, FLAT_N, V, L) == 1.0)
    # stronger sparkle: more contrast, same mean
    strong = fl.build_flakes(Flakes(size_um=20, coverage=0.4, sparkle=8.0), size=64, seed=0)
    assert fl.flake_factor(strong, uv, 0.0, FLAT_N, V, L).std() > fl.flake_factor(tex, uv, 0.0, FLAT_N, V, L).std()


def test_seed_is_deterministic_and_tile_repeats():
    a = fl.build_flakes(Flakes(size_um=20, coverage=0.3, sparkle=1.0), size=32, seed=7)
    b = fl.build_flakes(Flakes(size_um=20, coverage=0.3, sparkle=1.0), size=32, seed=7)
    assert np.array_equal(a.levels[0], b.levels[0])
    uv = np.random.default_rng(0).uniform(-3, 3, size=(100, 2))
    V, L = GEOMETRIES[2]
    assert np.allclose(fl.flake_factor(a, uv, 0.0, FLAT_N, V, L), fl.flake_factor(a, uv + 5.0, 0.0, FLAT_N, V, L))


def test_bad_and_nonfinite_inputs():
    tex = fl.build_flakes(Flakes(size_um=20, coverage=0.3, sparkle=1.0), size=32, seed=0)
    bad = np.array([[np.nan, 0.0, 1.0], [np.inf, 0, 0], [0.0, 0.0, 0.0], [0, 0, -1.0]])
    uv = np.array([[np.nan, 0.2], [np.inf, -np.inf], [0.1, 0.1], [1e12, -1e12]])
    F = fl.flake_factor(tex, uv, np.array([np.nan, np.inf, -np.inf, 0.0]), bad, bad[::-1], bad)
    assert np.all(np.isfinite(F)) and np.all(F >= 0)
    with pytest.raises(ValueError, match="size"):
        fl.build_flakes(Flakes(size_um=20, coverage=0.3, sparkle=1.0), size=100)


def test_planar_uv_and_frame():
    P = np.array([[1.0, 2.0, 3.0]] * 3)
    N = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0.2, 0.9]])
    uv = fl.planar_uv(P, N, 0.5)
    assert np.allclose(uv, [[6.0, 4.0], [2.0, 6.0], [2.0, 4.0]])
    T, B = fl.tangent_frame(N)
    Nn = N / np.linalg.norm(N, axis=-1, keepdims=True)
    assert np.allclose(np.sum(T * Nn, -1), 0) and np.allclose(np.sum(B * Nn, -1), 0)
    assert np.allclose(np.sum(np.cross(T, B) * Nn, -1), 1.0)  # right-handed (T, B, N)


def test_coverage_too_small_for_one_texel_is_neutral():
    tex = fl.build_flakes(Flakes(size_um=20, coverage=1e-6, sparkle=3.0), size=16, seed=0)
    assert tex.coverage == 0.0
    F = fl.flake_factor(tex, _level_uv(16), 0.0, FLAT_N, GEOMETRIES[1][0], GEOMETRIES[1][1])
    assert np.all(np.isfinite(F)) and abs(F.mean() - 1.0) < 1e-3
