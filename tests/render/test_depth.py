"""The depth block of an interactive frame (server/render/depth.py): unprojected with the camera
it carries, each sample lands on the surface the G-buffer drew at that pixel."""

from __future__ import annotations

import numpy as np

from server.render.gbuffer import render_gbuffer
from server.scene import Camera, SceneState
from server.stream.frames import DEPTH_BACKGROUND, DEPTH_ENCODING, DepthBlock, unpack_depth


def test_depth_unprojects_onto_the_gbuffer_surface(renderer):
    state = SceneState().model_copy(update={"interacting": True})
    rgb, block = renderer.render_with_depth(state, "interactive")
    assert block is not None and rgb.shape[:2] == (block.frame_height, block.frame_width)
    np.testing.assert_array_equal(rgb, renderer.render(state, "interactive"))  # the frame is unchanged
    size = (block.frame_width, block.frame_height)
    gb = render_gbuffer(renderer, state, size)
    z = block.depth_m()
    drawn = np.isfinite(z)
    assert 0.2 < drawn.mean() < 0.9  # the car, not the background
    i, j = np.nonzero(drawn)
    py, px = i * block.stride + block.stride // 2, j * block.stride + block.stride // 2
    ndc_x = 2 * (px + 0.5) / block.frame_width - 1
    ndc_y = 1 - 2 * (py + 0.5) / block.frame_height
    p = block.projection
    eye = np.stack([(ndc_x + p[0, 2]) * z[drawn] / p[0, 0], ndc_y * z[drawn] / p[1, 1], -z[drawn], np.ones_like(ndc_x)])
    world = (np.linalg.inv(block.view) @ eye)[:3].T
    covered = gb.coverage[py, px]
    error = np.linalg.norm(world[covered] - gb.position[py, px][covered], axis=1)
    # measured: median 0.1 mm, p99 2 mm (the G-buffer draws the still tier's full mesh, the
    # interactive frame its coarse LOD level)
    assert covered.mean() > 0.98
    assert np.median(error) < 1e-3 and np.percentile(error, 95) < 0.02


def test_comparison_layouts_carry_no_depth(renderer):
    state = SceneState.model_validate({"interacting": True, "paints": ["silver-metallic", "silver-metallic"],
                                       "layout": {"kind": "wipe"}})
    _, block = renderer.render_with_depth(state, "interactive")
    assert block is None
    _, still = renderer.render_with_depth(SceneState(), "still")
    assert still is None  # the still tier is antialiased: no single-sample depth, and the page needs none


def _round_trip(codes: np.ndarray) -> None:
    block = DepthBlock(codes.shape[1], codes.shape[0], 4, 4 * codes.shape[1], 4 * codes.shape[0], 2.0, 6.0,
                       np.eye(4), np.eye(4), np.ascontiguousarray(codes, np.uint16))
    packed = block.pack()
    assert packed[6] == DEPTH_ENCODING  # the product's encoding, not the plain one
    got = unpack_depth(packed)
    assert got.codes.dtype == np.uint16 and got.codes.shape == codes.shape
    np.testing.assert_array_equal(got.codes, codes)


def test_the_depth_codes_round_trip_bit_exact_on_real_frames(renderer):
    # an orbit's interactive frames of the default state (the car, the showroom's floor and walls
    # as background), and a close, low view where the car fills the frame
    for camera in (Camera(azimuth_deg=35.0), Camera(azimuth_deg=160.0, elevation_deg=30.0),
                   Camera(azimuth_deg=-100.0, elevation_deg=2.0, distance_m=2.0)):
        state = SceneState(camera=camera, interacting=True)
        _, block = renderer.render_with_depth(state, "interactive")
        assert block is not None and 0.05 < (block.codes != DEPTH_BACKGROUND).mean()
        _round_trip(block.codes)


def test_the_depth_codes_round_trip_bit_exact_on_edge_cases():
    h, w = 90, 160
    background = np.full((h, w), DEPTH_BACKGROUND, np.uint16)
    _round_trip(background)  # nothing drawn
    line = background.copy()
    line[:, 77] = 1234  # a one-sample-wide object (a pole, an aerial), next to the background
    line[40, :] = 4321  # and a one-row-high one
    _round_trip(line)
    extremes = background.copy()
    extremes[::2, ::3] = 0  # the nearest code beside the background code: the largest steps both ways
    extremes[1::2, 1::3] = DEPTH_BACKGROUND - 1  # the farthest drawn code
    _round_trip(extremes)
    rng = np.random.default_rng(11)
    _round_trip(rng.integers(0, 65536, size=(h, w), dtype=np.uint16))  # no structure at all
    for shape in ((1, 1), (1, 160), (90, 1)):  # one sample, one row, one column
        _round_trip(rng.integers(0, 65536, size=shape, dtype=np.uint16))
    ramp = np.cumsum(np.full((h, w), 700, np.int64), axis=1) % 65535  # wraps through 0
    _round_trip(ramp.astype(np.uint16))
