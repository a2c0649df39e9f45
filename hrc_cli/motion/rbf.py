"""Gaussian radial basis functions on the DMP phase (seed 000 Eqs. 1-3, 6-7).

Centres are spread evenly in *time* (seed 000: "each Gaussian kernel function should be evenly
distributed along the time axis"), i.e. ``c_i = exp(-alpha_x * i / (M - 1))`` on the phase, and the
widths follow the spacing, ``h_i = width_factor / (c_{i+1} - c_i)^2`` (the last one repeats).

The forcing term of Eqs. 6-7 is ``f(x) = sum w_i psi_i(x) / sum psi_i(x) * x * (p - p0)``. We keep the
normalised RBF mixture of Eq. 1 but replace the decaying factor ``x`` by the *gate*
``s(x) = (x - x_end) / (1 - x_end)`` clipped at 0: it is ``x`` rescaled so that it reaches exactly
zero at the phase of the nominal end time. The forcing term therefore vanishes exactly after the
nominal end (no drift, see docs/dmp.md), where ``x`` alone only decays towards zero.
"""

from __future__ import annotations

import numpy as np


def centres_widths(n_basis: int, alpha_x: float, width_factor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``c_i`` (phase) and widths ``h_i`` of Eq. 3, evenly spaced in nominal time."""
    if n_basis < 2:
        raise ValueError("n_basis must be >= 2")
    c = np.exp(-alpha_x * np.linspace(0.0, 1.0, n_basis))
    d = np.diff(c)
    h = width_factor / np.concatenate([d, d[-1:]]) ** 2
    return c, h


def activations(x: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """``psi_i(x) = exp(-h_i (x - c_i)^2)`` (Eq. 3), shape ``(len(x), M)``."""
    x = np.asarray(x, dtype=float).reshape(-1, 1)
    return np.exp(-widths[None, :] * (x - centres[None, :]) ** 2)


def normalized(x: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Normalised activations ``psi_i / sum_j psi_j`` (the mixture of Eqs. 1-2), rows sum to 1."""
    psi = activations(x, centres, widths)
    s = psi.sum(axis=1, keepdims=True)
    return psi / np.maximum(s, 1e-300)


def gate(x: np.ndarray, x_end: float) -> np.ndarray:
    """``s(x) = max(0, (x - x_end) / (1 - x_end))``: the phase factor of Eqs. 6-7, exactly 0 from x_end on."""
    x = np.asarray(x, dtype=float)
    return np.maximum(0.0, (x - x_end) / (1.0 - x_end))


def features(x: np.ndarray, centres: np.ndarray, widths: np.ndarray, x_end: float) -> np.ndarray:
    """Regression features ``s(x) psi_i(x) / sum psi(x)``: the forcing term is ``features @ w``."""
    return normalized(x, centres, widths) * gate(x, x_end)[..., None]
