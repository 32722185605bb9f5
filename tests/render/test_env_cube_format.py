"""The environment's cubes in the product's storage format (``resources.ENV_CUBE_FORMAT``,
RGB9_E5: 4 bytes a texel against RGB32F's 12 on llvmpipe; issue 16, item 6) render the frame
within a small fraction of a JND of RGB32F cubes, and the brightest built-in sun is kept, not
clamped nor overflowed. tools/env_cube_error.py measures every built-in environment and view."""

from __future__ import annotations

import numpy as np
import pytest

from server.paint import colorimetry
from server.render.gbuffer import render_gbuffer
from server.render.passes import resources
from server.render.renderer import Renderer
from server.scene import SceneState, Viewport

from .imagecheck import assert_delta_E

SIZE = (240, 135)
CAMERA = {"distance_m": 6.5, "target_m": (0.0, 0.6, 0.0), "azimuth_deg": 35.0, "elevation_deg": 12.0}
#: (paint, lights): the black solid without lights is the coat's reflection and the ambient alone
CASES = (("silver-metallic", True), ("black-solid", False))
#: ΔE00 (mean, p95) bounds against RGB32F cubes, 2-3x the largest measured here (RGB9_E5, 2-core
#: CPU, llvmpipe): painted pixels mean 0.021-0.038, p95 0.057-0.072 (max 0.15); the whole frame
#: (the backdrop is the sharp cube itself) mean 0.038-0.078, p95 0.084-0.123 (max 0.27; overcast's
#: sky is the largest). RGB16F measured mean <= 0.015, p95 <= 0.049 over every built-in environment.
PAINTED_BOUNDS = (0.1, 0.2)
FRAME_BOUNDS = (0.2, 0.3)


def _frames(ctx, environment: str) -> tuple[dict, float]:
    renderer = Renderer(ctx)
    try:
        frames = {}
        for paint, lit in CASES:
            state = SceneState(paints=[paint], mesh="car", environment=environment, camera=CAMERA,
                               viewport=Viewport(width_px=SIZE[0], height_px=SIZE[1]), **({} if lit else {"lights": []}))
            linear = renderer.render_linear(state, size=SIZE)[..., :3]
            frames[paint] = (state, colorimetry.display_encode(linear))
        cube = renderer.environment(environment).cube(0.0)
        texels = np.frombuffer(b"".join(cube.read(face=f, alignment=1) for f in range(6)), dtype=np.float32)
        masks = {paint: render_gbuffer(renderer, state, size=SIZE).mask for paint, (state, _) in frames.items()}
        return {paint: (image, masks[paint]) for paint, (_, image) in frames.items()}, float(texels.max())
    finally:
        renderer.release()


@pytest.mark.parametrize("environment", ["overcast", "low-sun"])
def test_product_cube_format_renders_as_rgb32f_does(gl_context_session, gl_ctx, monkeypatch, environment):
    product, product_peak = _frames(gl_context_session, environment)
    monkeypatch.setattr(resources, "ENV_CUBE_FORMAT", "rgb32f")
    exact, exact_peak = _frames(gl_context_session, environment)
    for paint, (image, mask) in product.items():
        expected = exact[paint][0]
        assert mask.sum() > 2000, "the car should cover a good part of the frame"
        stats = assert_delta_E(f"cube-format-{environment}-{paint}", image, expected, mask, *PAINTED_BOUNDS)
        print(f"\n{environment} {paint} painted: {stats.as_dict()}")
        stats = assert_delta_E(f"cube-format-{environment}-{paint}-frame", image, expected, np.ones(mask.shape, bool), *FRAME_BOUNDS)
        print(f"{environment} {paint} frame: {stats.as_dict()}")
    # low-sun's sun peaks at ~676 (rgb32f 675.5): finite, kept within the format's 2^-9 step
    assert np.isfinite(product_peak) and product_peak == pytest.approx(exact_peak, rel=2e-3)


def test_cube_format_is_validated(gl_ctx):
    with pytest.raises(ValueError, match="rgb9e5"):
        resources.env_cube_texture(gl_ctx, 2, np.zeros((6, 2, 2, 3)), fmt="rgb8")
