"""Spatial learning: offsets to the demonstrated path, updated each cycle (seed 001 Eqs. 5-10).

The demonstration ``p0(s), q0(s)`` stays encoded once; only the offsets are learned, so DMP
integration noise does not accumulate over cycles. All functions work on arrays over the phase
grid (leading axis), with ``p_m``/``q_m`` the measured poses *aligned* to each phase (align.py).
"""

from __future__ import annotations

import numpy as np

from hrc_cli.motion import quaternion as Q


def learned_position(p0: np.ndarray, p_tilde: np.ndarray) -> np.ndarray:
    """Eq. 5: ``p_l(s) = p0(s) + p~_l(s)``."""
    return np.asarray(p0, dtype=float) + np.asarray(p_tilde, dtype=float)


def offset_update(p_tilde: np.ndarray, p_l: np.ndarray, p_m: np.ndarray, zeta_p: float) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 6-7: ``dp = p_m - p_l``, ``p~_l+1 = zeta_p dp + p~_l``; returns (p~_l+1, dp)."""
    dp = np.asarray(p_m, dtype=float) - np.asarray(p_l, dtype=float)
    return zeta_p * dp + np.asarray(p_tilde, dtype=float), dp


def learned_orientation(q_tilde: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Eq. 8: ``q_l(s) = q~_l(s) * q0(s)``."""
    return Q.normalize(Q.mul(q_tilde, q0))


def orientation_error(q_m: np.ndarray, q_l: np.ndarray) -> np.ndarray:
    """Eq. 10: ``omega = 2 log(q_m * conj(q_l))`` (rad), taking the shorter way round."""
    d = Q.mul(q_m, Q.conj(q_l))
    d = np.where(d[..., 3:4] < 0.0, -d, d)
    return 2.0 * Q.log(d)


def quat_offset_update(q_tilde: np.ndarray, q_l: np.ndarray, q_m: np.ndarray, zeta_o: float) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 9-10: ``q~_l+1 = exp(zeta_o omega / 2) * q~_l``; returns (q~_l+1, omega)."""
    omega = orientation_error(q_m, q_l)
    return Q.normalize(Q.mul(Q.exp(0.5 * zeta_o * omega), q_tilde)), omega
