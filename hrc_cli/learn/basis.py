"""Radial basis functions of the phase, used to encode every learned signal (seed 001 Eq. 3).

Offsets (Eqs. 5-10), the commanded speed factor (Eq. 3, 11) and the covariance elements
(Eqs. 13, 14, 21) are all "encoded as a linear combination of RBFs" of the phase ``s`` in (0, 1].
We use the normalised form ``f(s) = sum_i w_i psi_i(s) / sum_i psi_i(s)``. Choice: the Gaussians are
placed evenly in nominal time, i.e. in ``u = ln(s) / ln(s_end)`` (so ``c_i = exp(-alpha_x t_i / tau)``
as in a DMP), and are Gaussian *in u*, ``psi_i = exp(-h (u - u_i)^2)`` with ``h = width / du^2``;
Gaussians in ``s`` with widths from the local spacing are lopsided where the spacing changes
fast (near ``s = 1``) and fit worse there, right where the rod leaves its groove.
Weights are fitted by ridge-regularised least squares on the aligned samples of one cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PhaseBasis:
    """``n`` Gaussian RBFs over the phase range ``[phase_end, 1]``."""

    n: int
    phase_end: float = 0.01
    width: float = 0.2  # h = width / du^2: wide enough that the normalised sum is smooth, not a staircase

    @property
    def centres(self) -> np.ndarray:
        """Centres as phases ``c_i`` (n,)."""
        return np.exp(np.log(self.phase_end) * np.linspace(0.0, 1.0, self.n))

    def features(self, s: np.ndarray) -> np.ndarray:
        """Normalised activations (N, n) at phases ``s`` (N,)."""
        s = np.clip(np.asarray(s, dtype=float).reshape(-1, 1), 1e-300, None)
        u = np.log(s) / np.log(self.phase_end)
        uc = np.linspace(0.0, 1.0, self.n)[None, :]
        h = self.width * (self.n - 1) ** 2
        psi = np.exp(-h * (u - uc) ** 2)
        total = psi.sum(axis=1, keepdims=True)
        return psi / np.maximum(total, 1e-300)

    def fit(self, s: np.ndarray, values: np.ndarray, ridge: float = 1e-6) -> np.ndarray:
        """Weights (n, d) so that ``eval(w, s) ~= values`` (N, d) in the least-squares sense."""
        values = np.asarray(values, dtype=float)
        flat = values.reshape(values.shape[0], -1)
        phi = self.features(s)
        a = phi.T @ phi + ridge * np.eye(self.n)
        w = np.linalg.solve(a, phi.T @ flat)
        return w.reshape((self.n, *values.shape[1:]))

    def eval(self, weights: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Encoded signal at phases ``s``: (N, *weights.shape[1:])."""
        weights = np.asarray(weights, dtype=float)
        phi = self.features(s)
        out = phi @ weights.reshape(self.n, -1)
        return out.reshape((phi.shape[0], *weights.shape[1:]))
