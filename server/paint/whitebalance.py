"""White balance: the white a viewer of the picture is adapted to (issue 17, item 4).

A viewer in a booth or showroom adapts to its lights: a white diffuser under 3000 K lamps looks
white, not orange, and a dark blue looks blue. The picture is shown on a D65 display, so the
renderer adapts the scene's white to D65 with a chromatic adaptation transform (CAT), one 3x3
matrix on linear RGB applied first in the display transform (colorimetry.display_encode and
common_display.glsl). Which white is adapted:

===========  ==================================================================================
``d65``      none (the identity): the picture as a D65 camera with no white balance sees it
``key``      the strongest light's CCT (colorimetry.cct_to_linear_rgb)
``lights``   the scene's mean illuminant: the colour of a white diffuse sphere averaged over its
             surface, sum of E_l c_l / 4 (a directional light reaches a quarter of a sphere's
             mean cosine) plus the environment's mean radiance (a diffuser's share of the
             ambient light): what a viewer in the booth adapts to, the default
===========  ==================================================================================

The transform is CAT16 (Li et al. 2017, "Comprehensive color solutions: CAM16, CAT16, and
CAM16-UCS"), through ``colour.adaptation.matrix_chromatic_adaptation_VonKries``, complete
adaptation (D = 1). CAT16 rather than Bradford or CAT02: it is the CAT of CAM16, the current CIE
recommendation line, and its sharpened space was derived so that saturated colours (a midnight
blue's, exactly the paints that went pink under warm light) stay inside the spectral locus after
adaptation, where CAT02 is known to give negative tristimulus values for saturated blues.
Bradford would give nearly the same matrices for these whites (ΔE00 < 0.5 on the built-in
paints under the 'lowsun' set); the choice matters only for saturated colours.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np

WhiteBalance = Literal["d65", "key", "lights"]
#: The modes, for the page and the API (in the order the page lists them).
WHITE_BALANCES: tuple[str, ...] = ("lights", "key", "d65")
#: colour-science's name of the transform (see the module docstring for why).
CAT = "CAT16"
IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


# colour-science and colorimetry are imported by the functions that convert, not here: the server
# process imports this module for WHITE_BALANCES only and never converts (issue 16, memory:
# colour-science and scipy are ~60 MiB a process; tests/test_lazy_imports.py)


@lru_cache(maxsize=1)
def display_white_XYZ() -> np.ndarray:
    """What the display is adapted to: D65, CIE 1931 2 deg (the display white, colorimetry.D65_2)."""
    import colour

    from server.paint import colorimetry

    return np.asarray(colour.xy_to_XYZ(colorimetry.D65_2))


def adapted_white_rgb(mode: str, lights: Sequence, environment_rgb: Sequence[float] | None = None) -> np.ndarray:
    """Linear RGB (Y = 1) of the white ``mode`` adapts (``lights``: ``scene.Light``-like objects
    with ``cct_K`` and ``irradiance``; ``environment_rgb``: the environment's mean radiance,
    linear RGB, or None); D65 white (1, 1, 1) for 'd65' or where nothing lights the scene."""
    from server.paint import colorimetry

    if mode not in WHITE_BALANCES:
        raise ValueError(f"white_balance must be one of {', '.join(repr(m) for m in WHITE_BALANCES)}, got {mode!r}")
    lit = [light for light in lights if light.irradiance > 0.0]
    rgb = np.zeros(3)
    if mode == "key" and lit:
        rgb = colorimetry.cct_to_linear_rgb(max(lit, key=lambda light: light.irradiance).cct_K)
    elif mode == "lights":
        if lit:
            colours = np.atleast_2d(colorimetry.cct_to_linear_rgb(np.array([light.cct_K for light in lit])))
            rgb = (colours * np.array([light.irradiance for light in lit])[:, None]).sum(axis=0) / 4.0
        if environment_rgb is not None:
            rgb = rgb + np.maximum(np.nan_to_num(np.asarray(environment_rgb, np.float64)), 0.0)
    Y = float(colorimetry.luminance(rgb))
    if mode == "d65" or Y <= 1e-9:
        return np.ones(3)
    return rgb / Y


def environment_mean(name_or_path: str) -> tuple[float, float, float] | None:
    """Mean radiance (linear RGB) of an environment by name or .hdr path (cached by name and the
    file's mtime); None where it cannot be loaded (the white balance then follows the lights)."""
    path = Path(name_or_path)
    try:
        mtime_ns = path.stat().st_mtime_ns if path.suffix.lower() in (".hdr", ".pic") else 0
    except OSError:
        return None
    return _environment_mean(str(name_or_path), mtime_ns)


@lru_cache(maxsize=32)
def _environment_mean(name_or_path: str, mtime_ns: int) -> tuple[float, float, float] | None:
    from server.paint import environment

    try:
        r, g, b = (float(x) for x in environment.load_environment(name_or_path).mean_radiance())
    except (ValueError, OSError):
        return None
    return (r, g, b)


def adaptation_matrix(mode: str, lights: Sequence, environment_rgb: Sequence[float] | None = None) -> np.ndarray:
    """(3, 3) matrix on linear sRGB that maps the adapted white of ``mode`` to the display's D65
    white (CAT16, complete adaptation, Y kept): ``M @ rgb``. The identity for 'd65'."""
    import colour

    from server.paint import colorimetry

    white = adapted_white_rgb(mode, lights, environment_rgb)
    if np.allclose(white, 1.0, atol=1e-9):
        return np.eye(3)
    to_xyz = colorimetry.SRGB.matrix_RGB_to_XYZ
    XYZ_w = to_xyz @ white
    cat = colour.adaptation.matrix_chromatic_adaptation_VonKries(XYZ_w, display_white_XYZ(), transform=CAT)
    result: np.ndarray = colorimetry.SRGB.matrix_XYZ_to_RGB @ cat @ to_xyz
    return result


def adaptation_tuple(mode: str, lights: Sequence, environment: str | None = None) -> tuple[float, ...]:
    """:func:`adaptation_matrix` row-major as 9 floats (a FramePlan field: hashable, pickles);
    ``environment`` by name or path (its mean radiance joins the lights in 'lights' mode)."""
    if mode == "d65":
        return IDENTITY
    env = environment_mean(environment) if mode == "lights" and environment is not None else None
    return _adaptation_cached(mode, tuple((float(light.cct_K), float(light.irradiance)) for light in lights), env)


class _Light(NamedTuple):
    cct_K: float
    irradiance: float


@lru_cache(maxsize=256)
def _adaptation_cached(mode: str, lights: tuple[tuple[float, float], ...],
                       environment_rgb: tuple[float, float, float] | None) -> tuple[float, ...]:
    # colour-science builds the matrix in ~1 ms; a frame asks once
    matrix = adaptation_matrix(mode, [_Light(*light) for light in lights], environment_rgb)
    return tuple(float(x) for x in matrix.ravel())


def describe(mode: str, lights: Sequence, environment: str | None = None) -> str:
    """One line for people: what the picture is adapted to."""
    import colour

    from server.paint import colorimetry

    if mode == "d65":
        return "picture adapted to D65 (no white balance)"
    env = environment_mean(environment) if mode == "lights" and environment is not None else None
    white = adapted_white_rgb(mode, lights, env)
    xy = colour.XYZ_to_xy(colorimetry.SRGB.matrix_RGB_to_XYZ @ white)
    cct = float(colour.xy_to_CCT(xy, method="McCamy 1992"))
    what = "the key light" if mode == "key" else "the scene's mean light"
    return f"picture adapted to {what} (~{cct:.0f} K) by {CAT}"
