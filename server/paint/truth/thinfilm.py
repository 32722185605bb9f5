"""Colour of an interference (pearl / colour-shift) flake: a thin dielectric film on a
platelet substrate, computed spectrally and integrated with colour-science.

Airy reflectance of one film (Born & Wolf, "Principles of Optics", sec. 1.6.4), averaged over
s and p polarisation:

    r = (r01 + r12 e^{i delta}) / (1 + r01 r12 e^{i delta}),   delta = 4 pi n1 d cos theta1 / lambda

with the film (index n1, thickness d) between the binder (n0) and the substrate (n2, e.g. mica),
theta1 the refracted angle in the film. The spectrum R(lambda) is integrated against the CIE 1964
10 deg observer under D65 (the measurement convention) and turned into scene-linear RGB through
:mod:`server.paint.colorimetry`; a perfect reflector gives Y = 1.
"""

from __future__ import annotations

from functools import lru_cache

import colour
import numpy as np

from .. import colorimetry

#: 5 nm over the visible range: film fringes for d <= 1 um are > 40 nm apart, so 5 nm resolves them.
SHAPE = colour.SpectralShape(380, 780, 5)
#: Angles tabulated (cos theta in the binder); the colour is smooth in angle, 65 entries interpolate
#: linearly to < 0.1 ΔE00 for films up to 600 nm.
LUT_SIZE = 65


def _airy(cos0: np.ndarray, lam_nm: np.ndarray, n0: float, n1: float, n2: float, d_nm: float) -> np.ndarray:
    sin0 = np.sqrt(np.maximum(1.0 - cos0 * cos0, 0.0))
    cos1 = np.sqrt(np.maximum(1.0 - (n0 * sin0 / n1) ** 2, 0.0)).astype(complex)
    cos2 = np.sqrt((1.0 - (n0 * sin0 / n2) ** 2).astype(complex))
    delta = 4.0 * np.pi * n1 * d_nm * cos1[:, None] / lam_nm[None, :]
    e = np.exp(1j * delta)
    R = 0.0
    for pol in ("s", "p"):
        if pol == "s":
            r01 = (n0 * cos0 - n1 * cos1) / (n0 * cos0 + n1 * cos1)
            r12 = (n1 * cos1 - n2 * cos2) / (n1 * cos1 + n2 * cos2)
        else:
            r01 = (n1 * cos0 - n0 * cos1) / (n1 * cos0 + n0 * cos1)
            r12 = (n2 * cos1 - n1 * cos2) / (n2 * cos1 + n1 * cos2)
        r01, r12 = r01[:, None], r12[:, None]
        r = (r01 + r12 * e) / (1.0 + r01 * r12 * e)
        R = R + 0.5 * np.abs(r) ** 2
    return np.clip(R, 0.0, 1.0)


@lru_cache(maxsize=32)
def film_rgb_lut(d_nm: float, n_film: float, n_substrate: float, n_binder: float) -> np.ndarray:
    """(LUT_SIZE, 3) scene-linear RGB reflectance of the film at cos theta = linspace(0, 1)."""
    cos0 = np.linspace(0.0, 1.0, LUT_SIZE)
    spectra = _airy(cos0, SHAPE.wavelengths, n_binder, n_film, n_substrate, d_nm)
    cmfs = colour.MSDS_CMFS["CIE 1964 10 Degree Standard Observer"].copy().align(SHAPE)
    illuminant = colour.SDS_ILLUMINANTS["D65"].copy().align(SHAPE)
    XYZ = colour.msds_to_XYZ(spectra, cmfs, illuminant, method="Integration", shape=SHAPE) / 100.0
    return colorimetry.xyz_to_linear_rgb(XYZ, colorimetry.D65_10)


def film_rgb(cos_theta: np.ndarray, d_nm: float, n_film: float, n_substrate: float, n_binder: float) -> np.ndarray:
    """Linear RGB reflectance (..., 3) of the film at incidence cosine ``cos_theta`` (in the binder)."""
    lut = film_rgb_lut(float(d_nm), float(n_film), float(n_substrate), float(n_binder))
    x = np.clip(np.asarray(cos_theta, dtype=np.float64), 0.0, 1.0) * (LUT_SIZE - 1)
    i0 = np.minimum(np.floor(x).astype(int), LUT_SIZE - 2)
    t = (x - i0)[..., None]
    return lut[i0] * (1.0 - t) + lut[i0 + 1] * t
