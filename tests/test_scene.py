"""Scene state validation: the edge every client message passes."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from server.scene import Camera, Light, SceneState, direction


def test_defaults_are_a_valid_single_view():
    s = SceneState()
    assert s.layout.kind == "single" and len(s.paints) == 1 and 1 <= len(s.lights) <= 64


def test_direction_convention():
    np.testing.assert_allclose(direction(0, 0), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(direction(90, 0), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(direction(0, 90), [0, 1, 0], atol=1e-12)
    eye = Camera(azimuth_deg=0, elevation_deg=0, distance_m=5, target_m=(0, 0.5, 0)).eye()
    np.testing.assert_allclose(eye, [0, 0.5, 5], atol=1e-12)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_refused_naming_the_field(value):
    with pytest.raises(ValidationError) as err:
        SceneState.model_validate({"camera": {"fov_deg": value}})
    assert err.value.errors()[0]["loc"] == ("camera", "fov_deg")


def test_layout_and_paint_count_must_agree():
    with pytest.raises(ValidationError, match="wipe"):
        SceneState(paints=["a"], layout={"kind": "wipe"})
    SceneState(paints=["a", "b", "c", "d"], layout={"kind": "grid"})


def test_unknown_fields_and_too_many_lights_are_refused():
    with pytest.raises(ValidationError):
        SceneState.model_validate({"camera": {"zoom": 2}})
    with pytest.raises(ValidationError):
        SceneState(lights=[Light(azimuth_deg=0, elevation_deg=10)] * 65)
