"""Shifted Gamma Distribution BRDF (Bagher, Soler, Holzschuch 2012), as in jdupuy/dj_brdf.

Per RGB channel:

    f_r = (rhoD + rhoS F(theta_d) D(theta_h) G / (cos_i cos_o)) / pi
    D   = kap exp(-a_x) / (pi a_x^p cos^4 theta_h),   a_x = alpha + tan^2 theta_h / alpha
    G   = G1(theta_i) G1(theta_o),
    G1(theta_k) = clamp(1 + lambda (1 - exp(c max(0, theta_k - theta0)^k)), 0, 1)   (radians)
    F   = f0 - f1 cos theta_d + (1 - cos theta_d)^5 (1 - f0)                        (SGD Fresnel)

checked against dj_brdf.h (``sgd__ndf``, ``sgd__g1``, ``fresnel::sgd::eval``, ``sgd::eval``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._vec import prepare
from .merl_abc import _triple
from .merl_params import SGD_CITATION, read_fit_row, rgb

PARAMS = ("rhoD", "rhoS", "alpha", "p", "f0", "f1", "kap", "lambda", "c", "k", "theta0")


@dataclass(frozen=True)
class MerlSGD:
    """SGD fit of one MERL material; every parameter is an RGB triple (linear MERL RGB)."""

    material: str
    params: dict  # name -> (3,) tuple, names in PARAMS

    model = "merl-sgd"
    coat_ior = None

    @classmethod
    def from_csv(cls, csv_path, material: str) -> "MerlSGD":
        row = read_fit_row(csv_path, material)
        return cls(material, {p: tuple(rgb(row, p)) for p in PARAMS})

    @classmethod
    def from_spec(cls, spec: dict) -> "MerlSGD":
        params = {}
        for p in PARAMS:
            if p in ("f1", "theta0"):  # may be negative in the published fits
                try:
                    v = np.asarray(spec[p], dtype=np.float64).reshape(3)
                except KeyError:
                    raise ValueError(f"source.truth.{p}: missing") from None
                if not np.all(np.isfinite(v)):
                    raise ValueError(f"source.truth.{p}: must be finite")
                params[p] = tuple(v.tolist())
            else:
                params[p] = tuple(_triple(spec, p).tolist())
        if min(params["alpha"]) <= 0:
            raise ValueError("source.truth.alpha: must be > 0")
        return cls(str(spec.get("material", "")), params)

    def to_spec(self) -> dict:
        spec = {"model": self.model, "material": self.material}
        spec.update({p: list(v) for p, v in self.params.items()})
        spec["citation"] = SGD_CITATION
        return spec

    def _g1(self, cos_k: np.ndarray) -> np.ndarray:
        # Bagher et al. 2012 eq. 12 (dj_brdf sgd__g1); theta in radians
        P = self.params
        theta = np.arccos(np.clip(cos_k, -1.0, 1.0))[..., None]
        t = np.maximum(0.0, theta - np.asarray(P["theta0"]))
        with np.errstate(over="ignore"):
            e = np.exp(np.asarray(P["c"]) * t ** np.asarray(P["k"]))
        return np.clip(1.0 + np.asarray(P["lambda"]) * (1.0 - e), 0.0, 1.0)

    def reflectance(self, N: np.ndarray, V: np.ndarray, L: np.ndarray) -> np.ndarray:
        """Reflectance factor pi * f_r, linear RGB (..., 3); 0 below the horizon."""
        P = {k: np.asarray(v) for k, v in self.params.items()}
        N, V, L, NoV, NoL, H, NoH, LoH, above = prepare(N, V, L)
        cos_i = np.where(above, NoL, 1.0)
        cos_o = np.where(above, NoV, 1.0)
        c2 = np.maximum(NoH * NoH, 1e-12)[..., None]
        t2 = (1.0 - c2) / c2
        ax = P["alpha"] + t2 / P["alpha"]
        # Bagher et al. 2012 eq. 9: the shifted gamma distribution of slopes
        D = P["kap"] * np.exp(-ax) / (np.pi * ax ** P["p"] * c2 * c2)
        c = LoH[..., None]
        F = P["f0"] - c * P["f1"] + (1.0 - c) ** 5 * (1.0 - P["f0"])
        G = self._g1(cos_i) * self._g1(cos_o)
        R = P["rhoD"] + P["rhoS"] * F * D * G / (cos_i * cos_o)[..., None]
        return np.where(above[..., None], R, 0.0)
