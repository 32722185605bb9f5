"""LOD tier choice from projected size."""

from __future__ import annotations

import math

import pytest

from server.render import lod


def test_pixels_per_metre_follows_the_projection():
    # 720 px over the height 2 d tan(fov/2) seen at distance d
    assert lod.pixels_per_metre(6.5, 35.0, 720) == pytest.approx(720 / (2 * 6.5 * math.tan(math.radians(17.5))))
    assert lod.pixels_per_metre(13.0, 35.0, 720) == pytest.approx(lod.pixels_per_metre(6.5, 35.0, 360))


def test_tiers_drop_features_monotonically_with_distance():
    order = {tier: i for i, tier in enumerate(lod.TIERS)}
    previous = 0
    for distance in (0.02, 0.05, 0.2, 0.5, 1, 2, 5, 10, 30, 100, 300, 1e6):
        tier = lod.choose_tier(lod.pixels_per_metre(distance, 35.0, 720), flake_size_m=20e-6, peel_wavelength_m=3.8e-3)
        assert order[tier] >= previous, f"{tier} at {distance} m is richer than the tier nearer the camera"
        previous = order[tier]
    # a 20 um flake spans 1.1 px at 2 cm from a 720-line camera: flakes are drawn
    assert lod.choose_tier(lod.pixels_per_metre(0.02, 35.0, 720), 20e-6, 3.8e-3) == "full"
    assert lod.choose_tier(lod.pixels_per_metre(300.0, 35.0, 720), 20e-6, 3.8e-3) == "merged"


def test_paint_without_flakes_or_peel_never_gets_them():
    assert lod.choose_tier(1e6, flake_size_m=0.0, peel_wavelength_m=0.0) == "no-peel"
    assert lod.choose_tier(float("nan"), 20e-6, 3.8e-3) == "merged"


def test_unknown_tier_is_refused_with_the_valid_names():
    with pytest.raises(ValueError, match="'full', 'no-flakes', 'no-peel', 'merged'"):
        lod.resolve_tier("medium", 100.0, 0.0, 0.0)
