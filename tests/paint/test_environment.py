"""Environment: presets, .hdr loading, radiance, cube map, sphere map, DOI blur chain."""

from __future__ import annotations


import numpy as np
import pytest

from server.paint import environment as env_mod
from server.paint import hdr
from server.paint.environment import Environment

from tests.shared_assets import SHARED_DIR

ENVMAPS = SHARED_DIR / "assets" / "envmaps"


def _random_dirs(n: int, seed: int = 0) -> np.ndarray:
    d = np.random.default_rng(seed).standard_normal((n, 3))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@pytest.fixture(scope="module")
def showroom() -> Environment:
    return env_mod.showroom(512)


def test_hdr_files_load():
    files = sorted(ENVMAPS.glob("*.hdr")) if ENVMAPS.is_dir() else []
    if not files:
        pytest.skip(f"no .hdr files in {ENVMAPS} (shared assets not mounted)")
    for f in files:
        env = Environment.from_hdr(f)
        h, w = env.equirect.shape[:2]
        assert w == 2 * h
        assert np.isfinite(env.equirect).all() and env.equirect.min() >= 0
        # a real photograph: bright light sources well above the mean
        assert env.equirect.max() > 20 * env.mean_radiance().max()
    small = Environment.from_hdr(files[0], max_width=256)
    assert small.equirect.shape == (128, 256, 3)
    # box downsampling keeps the energy
    assert np.allclose(small.mean_radiance(), Environment.from_hdr(files[0]).mean_radiance(), rtol=0.01)


def test_showroom_looks_like_a_studio(showroom):
    L = showroom.radiance(_random_dirs(20000))
    assert np.isfinite(L).all() and L.min() > 0
    Y = L.mean(axis=-1)
    assert 3.0 <= Y.max() <= 6.0  # softboxes (calibrated against the lights: see below)
    assert 0.05 <= np.median(Y) <= 0.3  # walls, floor
    up = showroom.radiance(np.array([0.0, 1.0, 0.0]))  # the middle overhead strip
    assert up.mean() > 3.5
    side = showroom.radiance(np.array([1.0, 0.40, 0.0]))  # a side softbox, 22 deg up
    assert side.mean() > 2.5
    # a white diffuser facing up gets about what the key light gives it (cos 35 deg = 0.82), so
    # the ambient term lights the basecoat without clipping every bonnet
    assert 0.7 <= showroom.irradiance(np.array([0.0, 1.0, 0.0])).mean() <= 1.5
    wall = showroom.radiance(np.array([0.7, 0.6, -0.4]))
    assert 0.05 < wall.mean() < 0.3


@pytest.mark.parametrize("name", env_mod.list_builtin_environments())
def test_presets_are_finite_and_positive(name):
    env = env_mod.builtin(name, 256)
    assert env.equirect.shape == (128, 256, 3)
    assert np.isfinite(env.equirect).all() and env.equirect.min() > 0
    assert set(env_mod.list_builtin_environments()) == {"showroom", "overcast", "low-sun", "night"}


def test_unknown_preset_names_the_valid_ones():
    with pytest.raises(ValueError, match="showroom"):
        env_mod.load_environment("disco")


def test_radiance_on_nonfinite_directions(showroom):
    d = np.array([[np.nan, 0, 1], [np.inf, 0, 0], [0, 0, 0], [0, -1.0, 0], [0, 1.0, 0]])
    for blur in (0.0, 0.05):
        L = showroom.radiance(d, blur)
        assert np.isfinite(L).all() and L.min() >= 0


def test_blur_equirect_is_a_spherical_gaussian():
    # a small bright patch at -Z (8 x 8 px, aligned to the working grid so downsampling does
    # not move it): after blurring, the radiance falls as exp(-angle^2 / (2 sigma_eff^2))
    img = np.zeros((256, 512, 3))
    img[124:132, 252:260] = 1000.0
    sigma = np.radians(6.0)
    patch = np.radians(8 * 180.0 / 256)  # its width; a box adds width^2 / 12 to the variance
    sigma_eff = np.sqrt(sigma**2 + patch**2 / 12)
    env = Environment(img.astype(np.float32))
    centre = np.array([0.0, 0.0, -1.0])
    for angle in (0.0, 4.0, 8.0):
        for axis in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, -1.0, 0])):
            d = np.cos(np.radians(angle)) * centre + np.sin(np.radians(angle)) * axis
            ratio = env.radiance(d, sigma).mean() / env.radiance(centre, sigma).mean()
            assert ratio == pytest.approx(np.exp(-np.radians(angle) ** 2 / (2 * sigma_eff**2)), abs=0.04)


def _cube_lookup(cube: np.ndarray, d: np.ndarray) -> np.ndarray:
    """GL cube-map sampling (OpenGL 4.5 table 8.19), bilinear inside a face, clamped at edges."""
    size = cube.shape[1]
    ax = np.argmax(np.abs(d), axis=-1)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    out = np.empty(d.shape[:-1] + (3,))
    for i in range(d.shape[0]):
        a, sign = ax[i], np.sign(d[i, ax[i]])
        if a == 0:
            face, sc, tc, ma = (0, -z[i], -y[i], x[i]) if sign > 0 else (1, z[i], -y[i], -x[i])
        elif a == 1:
            face, sc, tc, ma = (2, x[i], z[i], y[i]) if sign > 0 else (3, x[i], -z[i], -y[i])
        else:
            face, sc, tc, ma = (4, x[i], -y[i], z[i]) if sign > 0 else (5, -x[i], -y[i], -z[i])
        s, t = (sc / ma + 1) / 2, (tc / ma + 1) / 2
        fx, fy = np.clip(s * size - 0.5, 0, size - 1), np.clip(t * size - 0.5, 0, size - 1)
        i0, j0 = min(int(fx), size - 2), min(int(fy), size - 2)
        wx, wy = fx - i0, fy - j0
        c = cube[face]
        out[i] = (c[j0, i0] * (1 - wx) * (1 - wy) + c[j0, i0 + 1] * wx * (1 - wy)
                  + c[j0 + 1, i0] * (1 - wx) * wy + c[j0 + 1, i0 + 1] * wx * wy)
    return out


def test_cube_map_agrees_with_radiance(showroom):
    blur = np.radians(3.0)  # smooth at the texel scale, so bilinear lookups are accurate
    cube = showroom.cube_map(128, blur)
    d = _random_dirs(400, seed=3)
    expected = showroom.radiance(d, blur)
    got = _cube_lookup(cube.astype(np.float64), d)
    assert np.median(np.abs(got - expected) / expected) < 0.01
    assert np.max(np.abs(got - expected) / expected) < 0.08
    # texel centres are exact
    dirs = env_mod.cube_directions(128)
    assert np.allclose(cube, showroom.radiance(dirs, blur), rtol=1e-5)


def test_sphere_map_agrees_with_radiance_and_has_no_nan(showroom):
    blur = np.radians(3.0)
    # a camera turned 40 deg about Y and tilted 10 deg: rows = right, up, back in world axes
    a, b = np.radians(40), np.radians(10)
    Ry = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(b), np.sin(b)], [0, -np.sin(b), np.cos(b)]])
    M = Rx @ Ry
    size = 256
    sm = showroom.sphere_map(size, M, blur).astype(np.float64)
    assert np.isfinite(sm).all() and sm.min() > 0
    d = _random_dirs(400, seed=5)
    R_eye = d @ M.T
    keep = R_eye[:, 2] > -0.6  # away from the rim, where the map is compressed
    st = env_mod.sphere_map_coords(R_eye[keep])
    from server.paint.peel import bilinear_periodic

    got = bilinear_periodic(sm, st)
    expected = showroom.radiance(d[keep], blur)
    assert np.median(np.abs(got - expected) / expected) < 0.02
    # the singular direction R = (0, 0, -1): on the rim, and outside the disk is its radiance
    st0 = env_mod.sphere_map_coords(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [np.nan, 0, 0]]))
    assert np.isfinite(st0).all()
    assert np.hypot(st0[0, 0] - 0.5, st0[0, 1] - 0.5) == pytest.approx(0.5)
    behind = showroom.radiance(M.T @ np.array([0.0, 0.0, -1.0]), blur)
    assert np.allclose(sm[0, 0], behind, rtol=1e-5)
    # near the singular direction the coordinates approach the rim, never NaN
    near = env_mod.sphere_map_coords(np.array([[1e-7, 0.0, -1.0], [0.0, -1e-9, -1.0]]))
    assert np.isfinite(near).all() and np.allclose(np.hypot(near[:, 0] - 0.5, near[:, 1] - 0.5), 0.5, atol=1e-3)


def test_hdr_round_trip_and_rle(tmp_path):
    rgb = np.random.default_rng(0).uniform(0, 50, size=(8, 16, 3))
    back = hdr.decode_hdr(hdr.encode_hdr(rgb))
    assert np.allclose(back, rgb, rtol=0.01, atol=0.01 * rgb.max(axis=-1, keepdims=True))
    # one new-RLE scanline of width 8: every channel a single run
    head = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 8\n"
    body = bytes([2, 2, 0, 8]) + bytes([128 + 8, 128]) + bytes([128 + 8, 64]) + bytes([128 + 4, 0, 4, 1, 2, 3, 4]) + bytes([128 + 8, 129])
    px = hdr.decode_hdr(head + body)
    assert px.shape == (1, 8, 3)
    assert np.allclose(px[0, :, 0], (128 + 0.5) / 256 * 2.0)
    assert np.allclose(px[0, 4:, 2], (np.array([1, 2, 3, 4]) + 0.5) / 256 * 2.0)


def test_bad_hdr_files_give_clear_errors(tmp_path):
    cases = {
        "text.hdr": (b"hello world\n", "not a Radiance file"),
        "xyz.hdr": (b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 2 +X 4\n" + bytes(32), "FORMAT"),
        "rotated.hdr": (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n+X 4 -Y 2\n" + bytes(32), "orientation"),
        "short.hdr": (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 8\n" + bytes(20), "truncated"),
        "noend.hdr": (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe", "header"),
    }
    for name, (data, reason) in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(hdr.HDRFormatError, match=reason) as info:
            Environment.from_hdr(path)
        assert name in str(info.value)
    square = tmp_path / "square.hdr"
    square.write_bytes(hdr.encode_hdr(np.ones((8, 8, 3))))
    with pytest.raises(hdr.HDRFormatError, match="equirectangular"):
        Environment.from_hdr(square)
    with pytest.raises(hdr.HDRFormatError, match="bytes"):
        hdr.read_hdr(square, max_bytes=16)
    with pytest.raises(hdr.HDRFormatError, match="no such file"):
        hdr.read_hdr(tmp_path / "missing.hdr")


def test_environment_refuses_bad_arrays():
    with pytest.raises(ValueError, match="twice as wide"):
        Environment(np.ones((8, 8, 3)))
    with pytest.raises(ValueError, match="non-negative"):
        Environment(-np.ones((8, 16, 3)))
    bad = np.ones((8, 16, 3))
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        Environment(bad)


def test_cube_face_orientation_follows_the_gl_table():
    # OpenGL 4.5 table 8.19, read independently: face centre = its axis; on +Y, s grows with +x
    # and t with +z; on +Z, s grows with +x and t with -y; on -X, s grows with +z
    d = env_mod.cube_directions(4)
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    centres = d[:, 1:3, 1:3].mean(axis=(1, 2))
    assert np.allclose(centres / np.linalg.norm(centres, axis=-1, keepdims=True), axes, atol=1e-9)
    assert d[2, 0, 3, 0] > 0 > d[2, 0, 0, 0] and d[2, 3, 0, 2] > 0 > d[2, 0, 0, 2]  # +Y: [t, s]
    assert d[4, 0, 3, 0] > 0 > d[4, 0, 0, 0] and d[4, 0, 0, 1] > 0 > d[4, 3, 0, 1]  # +Z
    assert d[1, 0, 3, 2] > 0 > d[1, 0, 0, 2]  # -X


def test_sphere_map_centre_faces_the_camera(showroom):
    # the disk centre reflects straight back at the viewer: world direction = the camera's +Z_eye
    a = np.radians(70)
    M = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])
    sm = showroom.sphere_map(65, M)
    R, inside = env_mod.sphere_map_directions(65)
    assert np.allclose(R[32, 32], [0, 0, 1], atol=0.05) and inside[32, 32] and not inside[0, 0]
    assert np.allclose(sm[32, 32], showroom.radiance(M.T @ R[32, 32]), rtol=1e-5)


def test_a_released_preset_map_is_rebuilt_bit_for_bit():
    """Issue 16, memory: a renderer frees the maps of the environments it does not show; the
    map comes back identical on its next use, and so do the blurs and lookups made from it."""
    env = env_mod.builtin("night", 256)
    original = env.equirect.copy()
    blurred = env.radiance(_random_dirs(500), 0.02, keep=False)
    assert env.release_map()
    assert env._equirect is None and not env.release_map()  # released once; nothing to free twice
    np.testing.assert_array_equal(env.radiance(_random_dirs(500), 0.02, keep=False), blurred)
    np.testing.assert_array_equal(env.equirect, original)


def test_a_map_without_a_rebuild_is_kept():
    env = Environment(np.ones((8, 16, 3), np.float32), name="uploaded")
    assert not env.release_map()
    assert env.equirect.shape == (8, 16, 3)


def test_irradiance_table_is_cached_on_disk_bit_for_bit(monkeypatch, tmp_path):
    """The irradiance table (the floor's ambient and the ambient term's cube) is computed once
    per map and code version; a new Environment of the same map loads it, the same float64 values."""
    monkeypatch.setenv("CLEARCOAT_STAGE_CACHE_DIR", str(tmp_path))
    img = env_mod.builtin("night", 256).equirect
    first = Environment(img.copy(), "a")
    up = np.array([[0.0, 1.0, 0.0]])
    value = first.irradiance(up)
    assert list(tmp_path.glob("env-*.npy"))
    computed = env_mod.brute_force_irradiance(img, env_mod.equirect_directions(64, 128))
    calls = []
    monkeypatch.setattr(env_mod, "brute_force_irradiance", lambda *a, **k: calls.append(1) or computed)
    second = Environment(img.copy(), "b")
    assert np.array_equal(second.irradiance(up), value) and not calls  # from the disk
    assert np.array_equal(second._irradiance_table, computed)
    other = Environment(img * 0.5, "dimmer")  # another map: another entry
    other.irradiance(up)
    assert calls == [1]


def test_brute_force_irradiance_chunks_agree_bit_for_bit():
    img = env_mod.builtin("overcast", 256).equirect
    normals = env_mod.equirect_directions(16, 32)
    assert np.array_equal(env_mod.brute_force_irradiance(img, normals, chunk=512),
                          env_mod.brute_force_irradiance(img, normals, chunk=2048))
