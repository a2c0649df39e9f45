"""Speed scaling of the SCDMP and temporal learning (seed 001 Eqs. 1-4, 11-12, 14).

``nu(s) = nu_c(s) + nu_h(s)`` (Eq. 2): ``nu_c`` is the learned commanded speed factor, an RBF
function of the phase (Eq. 3, initially 1), ``nu_h`` comes from the operator's force and torque
projected on the path tangents through a sigmoid (Eq. 4). The phase is integrated,
``tau ds/dt = -alpha_x nu s``, so ``nu = 0`` stops the motion and ``nu > 0`` restarts it smoothly.

Choices where the paper is open:

* Eq. 4's sigmoid ``1 / (1 + exp(-a x))`` is 0.5 at zero force, so sensor noise would jitter the
  speed; we apply it to ``|F| - f0`` with a dead band ``f0`` (profile ``force_deadband``, N; 0
  gives the literal paper formula), likewise ``|M| - m0`` for torques.
* ``nu`` is clamped to ``[0, nu_max]`` (the paper's ``nu in [0, inf)`` with a safety ceiling).
* Eq. 12 ``delta_nu = nu_l - nu_{l-1} + nu_h,l`` is used literally (a PD-type iterative update);
  in the first cycle there is no ``nu_{l-1}`` and ``delta_nu = nu_h``.
* "Temporal learning is suspended while the operator stops the robot": samples where the human
  term cancels most of the commanded one (``nu < stop_fraction * nu_c`` with ``nu_h < 0``) are
  masked, dilated by ``stop_margin`` seconds on both sides so the deceleration and restart are not
  learned either; masked phases keep their previous ``nu_c``.
"""

from __future__ import annotations

import math

import numpy as np


def sigm(x: float | np.ndarray, a: float) -> float | np.ndarray:
    """Sigmoid of Eq. 4: ``1 / (1 + exp(-a x))`` (overflow-safe)."""
    z = np.clip(-a * np.asarray(x, dtype=float), -700.0, 700.0)
    out = 1.0 / (1.0 + np.exp(z))
    return float(out) if np.ndim(out) == 0 else out


def human_speed_factor(
    force: np.ndarray,
    torque: np.ndarray,
    t_p: np.ndarray,
    t_r: np.ndarray,
    *,
    nu_p: float,
    nu_o: float,
    a: float,
    force_deadband: float = 0.0,
    torque_deadband: float = 0.0,
) -> float:
    """Eq. 4: ``nu_h = nu_p sigm(|F| - f0) F.t_p + nu_o sigm(|M| - m0) M.t_r`` (1/N, 1/(N m))."""
    f = np.asarray(force, dtype=float)
    m = np.asarray(torque, dtype=float)
    fn = math.sqrt(float(f @ f))
    mn = math.sqrt(float(m @ m))
    out = nu_p * _sig(fn - force_deadband, a) * float(f @ t_p)
    if nu_o > 0.0:
        out += nu_o * _sig(mn - torque_deadband, a) * float(m @ t_r)
    return out


def _sig(x: float, a: float) -> float:
    z = -a * x
    if z > 700.0:
        return 0.0
    return 1.0 / (1.0 + math.exp(z))


def speed_factor(nu_c: float, nu_h: float, nu_max: float = math.inf) -> float:
    """Eq. 2 ``nu = nu_c + nu_h``, clamped to ``[0, nu_max]`` (the robot never runs backwards)."""
    return min(max(nu_c + nu_h, 0.0), nu_max)


class PhaseClock:
    """Integrated phase ``tau ds/dt = -alpha_x nu s`` (exact over one step for constant nu)."""

    def __init__(self, tau: float, phase_end: float = 0.01) -> None:
        if tau <= 0.0 or not 0.0 < phase_end < 1.0:
            raise ValueError("tau must be > 0 and phase_end in (0, 1)")
        self.tau = tau
        self.phase_end = phase_end
        self.alpha_x = -math.log(phase_end)
        self.s = 1.0

    @property
    def done(self) -> bool:
        return self.s <= self.phase_end

    def rate(self, nu: float) -> float:
        """ds/dt at the current phase for speed factor nu."""
        return -self.alpha_x * nu * self.s / self.tau

    def step(self, dt: float, nu: float) -> float:
        self.s = max(self.s * math.exp(-self.alpha_x * nu * dt / self.tau), self.phase_end)
        return self.s


def stop_mask(
    t: np.ndarray, nu: np.ndarray, nu_c: np.ndarray, nu_h: np.ndarray, *, stop_fraction: float = 0.3, margin_s: float = 0.3
) -> np.ndarray:
    """Samples where the operator is stopping the robot (pushing against the tangent), dilated by ``margin_s``."""
    t = np.asarray(t, dtype=float)
    core = (np.asarray(nu) < stop_fraction * np.asarray(nu_c)) & (np.asarray(nu_h) < 0.0)
    if not np.any(core) or margin_s <= 0.0:
        return core
    idx = np.flatnonzero(core)
    lo = np.searchsorted(t, t[idx] - margin_s, side="left")
    hi = np.searchsorted(t, t[idx] + margin_s, side="right")
    delta = np.zeros(t.size + 1, dtype=int)
    np.add.at(delta, lo, 1)
    np.add.at(delta, hi, -1)
    return np.cumsum(delta)[:-1] > 0


def temporal_update(
    nu_c: np.ndarray,
    nu_l: np.ndarray,
    nu_prev: np.ndarray | None,
    nu_h: np.ndarray,
    zeta: float,
    suspended: np.ndarray | None = None,
) -> np.ndarray:
    """Eqs. 11-12 on the phase grid: ``nu_c,l+1 = nu_c,l + zeta (nu_l - nu_{l-1} + nu_h,l)``.

    ``nu_l``/``nu_h`` are this cycle's aligned speed factors, ``nu_prev`` last cycle's (None in the
    first cycle); where ``suspended`` is true the old ``nu_c`` is kept (operator stopping the robot).
    """
    nu_c = np.asarray(nu_c, dtype=float)
    delta = np.asarray(nu_h, dtype=float).copy()
    if nu_prev is not None:
        delta += np.asarray(nu_l, dtype=float) - np.asarray(nu_prev, dtype=float)
    new = nu_c + zeta * delta
    if suspended is not None:
        new = np.where(suspended, nu_c, new)
    return new


def speed_variance_update(sigma_nu: np.ndarray, nu_dev: np.ndarray, zeta: float, suspended: np.ndarray | None = None) -> np.ndarray:
    """Eq. 14 ``Sigma_nu,l+1 = (1 - zeta)(Sigma_nu,l + zeta dnu^2)`` with ``dnu = nu - nu_c`` (= nu_h).

    The paper writes ``nu^2``; a variance needs the deviation, so we use the speed factor's
    deviation from the commanded one. Suspended (stopped) phases keep their variance.
    """
    sigma_nu = np.asarray(sigma_nu, dtype=float)
    new = (1.0 - zeta) * (sigma_nu + zeta * np.asarray(nu_dev, dtype=float) ** 2)
    if suspended is not None:
        new = np.where(suspended, sigma_nu, new)
    return new
