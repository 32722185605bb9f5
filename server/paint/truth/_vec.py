"""Small vector helpers shared by the truth models (float64, broadcasting over leading axes)."""

from __future__ import annotations

import numpy as np


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along ``v`` (..., 3); a zero or non-finite vector becomes (0, 0, 0)."""
    v = np.nan_to_num(np.asarray(v, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-300)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def prepare(N: np.ndarray, V: np.ndarray, L: np.ndarray):
    """Broadcast and normalise (N, V, L); return them with NoV, NoL, H, NoH, LoH and a mask of
    the geometries where both viewer and light are above the surface."""
    N, V, L = np.broadcast_arrays(normalize(N), normalize(V), normalize(L))
    NoV = dot(N, V)
    NoL = dot(N, L)
    H = normalize(L + V)
    NoH = np.clip(dot(N, H), 0.0, 1.0)
    LoH = np.clip(dot(L, H), 0.0, 1.0)
    above = (NoV > 0.0) & (NoL > 0.0) & (np.linalg.norm(L + V, axis=-1) > 1e-12)
    return N, V, L, NoV, NoL, H, NoH, LoH, above
