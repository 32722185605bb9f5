"""Fresnel reflectance of a smooth dielectric interface."""

from __future__ import annotations

import numpy as np


def fresnel_dielectric(cos_theta: np.ndarray, ior: float | np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance for light arriving from the outside (n = 1).

    Exact form of Cook & Torrance 1982 (eq. in Walter et al. 2007, "Microfacet Models for
    Refraction through Rough Surfaces", eq. 22): with c = cos theta, g^2 = n^2 + c^2 - 1,
    F = (g-c)^2 / (2 (g+c)^2) * (1 + (c(g+c) - 1)^2 / (c(g-c) + 1)^2).

    Parameters
    ----------
    cos_theta : array_like
        Cosine of the angle of incidence, [0, 1] (clamped).
    ior : float or array_like
        Relative refractive index n > 1 (broadcasts, e.g. per RGB channel).

    Returns
    -------
    ndarray
        Reflectance in [0, 1]; 1 at grazing incidence, ((n-1)/(n+1))^2 at normal incidence.
    """
    c = np.clip(np.nan_to_num(np.asarray(cos_theta, dtype=np.float64)), 0.0, 1.0)
    n = np.asarray(ior, dtype=np.float64)
    g = np.sqrt(np.maximum(n * n + c * c - 1.0, 0.0))
    a = (g - c) / (g + c)
    b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
    return np.clip(0.5 * a * a * (1.0 + b * b), 0.0, 1.0)


def refract_cos(cos_theta: np.ndarray, ior: float) -> np.ndarray:
    """Cosine of the refracted angle inside a medium of index ``ior`` (Snell: sin t = sin i / n)."""
    c = np.clip(np.asarray(cos_theta, dtype=np.float64), 0.0, 1.0)
    return np.sqrt(np.maximum(1.0 - (1.0 - c * c) / (ior * ior), 0.0))


def hemispherical_fresnel(ior: float, samples: int = 2048) -> float:
    """Cosine-weighted hemispherical average of :func:`fresnel_dielectric` from outside,
    F_avg = 2 int_0^1 F(c) c dc (midpoint rule; smooth integrand, 2048 points give 1e-7)."""
    c = (np.arange(samples) + 0.5) / samples
    return float(2.0 * np.mean(fresnel_dielectric(c, ior) * c))
