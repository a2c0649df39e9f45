"""Radial basis functions of the phase, used to encode every learned signal (seed 001 Eq. 3).

Offsets (Eqs. 5-10), the commanded speed factor (Eq. 3, 11) and the covariance elements
(Eqs. 13, 14, 21) are all "encoded as a linear combination of RBFs" of the phase ``s`` in (0, 1].
We use the normalised form ``f(s) = sum_i w_i psi_i(s) / sum_i psi_i(s)`` with
``psi_i(s) = exp(-h_i (s - c_i)^2)``; centres are spaced evenly in time at nu = 1
(``c_i = exp(-alpha_x t_i / tau)``), widths ``h_i = width / (c_{i+1} - c_i)^2`` as in a DMP.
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
    width: float = 1.0

    @property
    def centres(self) -> np.ndarray:
        return np.exp(np.log(self.phase_end) * np.linspace(0.0, 1.0, self.n))

    @property
    def widths(self) -> np.ndarray:
        c = self.centres
        d = np.abs(np.diff(c))
        d = np.concatenate([d, d[-1:]])
        return self.width / np.maximum(d, 1e-12) ** 2

    def features(self, s: np.ndarray) -> np.ndarray:
        """Normalised activations (N, n) at phases ``s`` (N,)."""
        s = np.asarray(s, dtype=float).reshape(-1, 1)
        psi = np.exp(-self.widths[None, :] * (s - self.centres[None, :]) ** 2)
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
