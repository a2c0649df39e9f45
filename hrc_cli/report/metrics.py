"""Trajectory error metrics shared by the reports (pure numpy/scipy, no I/O).

- :func:`eq12_error`: seed 000 Eq. 12, ``dis(target - actual) / dis(target - original) * 100 %``.
- :func:`hausdorff`: seed 000 Eq. 13, ``h(A, B) = max_{a in A} min_{b in B} d(a, b)`` (directed; pass
  ``symmetric=True`` for ``max(h(A, B), h(B, A))``).
- :func:`rmse`, :func:`max_error`: per-sample Euclidean error between equally sampled trajectories.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def eq12_error(target: np.ndarray, actual: np.ndarray, original: np.ndarray) -> float:
    """Seed 000 Eq. 12 in percent: distance target→actual over distance target→original point.

    ``nan`` when the target equals the original point (the ratio is undefined).
    """
    target, actual, original = (np.asarray(v, dtype=float).reshape(-1) for v in (target, actual, original))
    den = float(np.linalg.norm(target - original))
    if den == 0.0:
        return float("nan")
    return 100.0 * float(np.linalg.norm(target - actual)) / den


def hausdorff(a: np.ndarray, b: np.ndarray, *, symmetric: bool = False) -> float:
    """Seed 000 Eq. 13: directed Hausdorff distance from point set ``a`` (N, d) to ``b`` (M, d)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if b.ndim == 1:
        b = b[:, None]
    if a.shape[0] == 0 or b.shape[0] == 0:
        raise ValueError("hausdorff needs two non-empty point sets")
    h = float(cKDTree(b).query(a, k=1)[0].max())
    if symmetric:
        h = max(h, float(cKDTree(a).query(b, k=1)[0].max()))
    return h


def _err(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    return np.linalg.norm(a - b, axis=-1) if a.ndim > 1 else np.abs(a - b)


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """Root mean square of the per-sample Euclidean error (same units as the inputs)."""
    return float(np.sqrt(np.mean(_err(a, b) ** 2)))


def max_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest per-sample Euclidean error."""
    return float(np.max(_err(a, b)))
