"""Kalman filter on the 6-axis F/T signal; the force impulse ``df_H`` is its filtered derivative.

Seed paper 000, Section 2 ("a Kalman filtering algorithm is applied to the force sensor data to
smooth out the force curves") and Section 3.3 (``df_H``, the first derivative of the operator force,
used by Eq. 11). The paper gives no state model, so we choose one and write it down:

* one independent **constant-velocity** (ramp) model per axis, state ``[w, dw/dt]`` —
  ``w_{k+1} = w_k + dt * dw_k``, ``dw_{k+1} = dw_k`` plus white "force jerk" process noise of
  spectral density ``q`` (N²/s³ for force, N²m²/s³ for torque);
* measurement ``z_k = w_k + e_k`` with variance ``r`` (N², N²m²), i.e. sensor noise std ``sqrt(r)``.

A ramp is therefore tracked without lag in steady state, and the impulse is a state of the filter,
not a finite difference of a smoothed signal. Because the three force axes share ``q``, ``r`` and
``dt``, they share one covariance: the filter keeps two 2×2 covariances (force, torque) and
updates six scalar states. Everything is plain scalar Python — on 3-vectors numpy call overhead
costs more than the arithmetic (measured: ``np.cross`` on 3-vectors ~47 µs in numpy 2.4), and this runs once per control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hrc_cli.config import Settings, setting


@dataclass(frozen=True)
class KalmanParams(Settings, table="intent.kalman"):
    """``[intent.kalman]``: process (jerk) densities ``q_*`` and measurement variances ``r_*``."""

    q_force: float = setting(400.0, unit="N²/s³", min=1e-12, help="process noise: how fast the operator's force rate may change")
    r_force: float = setting(0.25, unit="N²", min=1e-12, help="sensor force noise variance (0.5 N std)")
    q_torque: float = setting(4.0, unit="N²m²/s³", min=1e-12, help="process noise of the torque rate")
    r_torque: float = setting(0.0025, unit="N²m²", min=1e-12, help="sensor torque noise variance (0.05 N·m std)")
    p0_force: float = setting(25.0, unit="N²", min=1e-12, help="initial variance of the force state")
    p0_rate: float = setting(400.0, unit="(N/s)²", min=1e-12, help="initial variance of the force-rate state")


class SharedCovariance:
    """One shared 2×2 covariance ``[[a, b], [b, c]]`` for a group of axes; returns the gains."""

    __slots__ = ("a", "b", "c", "p0_rate", "p0_value", "q", "r")

    def __init__(self, q: float, r: float, p0_value: float, p0_rate: float) -> None:
        self.q, self.r, self.p0_value, self.p0_rate = q, r, p0_value, p0_rate
        self.reset()

    def reset(self) -> None:
        self.a, self.b, self.c = self.p0_value, 0.0, self.p0_rate

    def gains(self, dt: float) -> tuple[float, float]:
        """Predict over ``dt`` and return the Kalman gains (K0 for the value, K1 for the rate)."""
        q, dt2 = self.q, dt * dt
        a = self.a + dt * (2.0 * self.b + dt * self.c) + q * dt2 * dt / 3.0
        b = self.b + dt * self.c + q * dt2 * 0.5
        c = self.c + q * dt
        s = a + self.r
        k0, k1 = a / s, b / s
        self.a = (1.0 - k0) * a
        self.b = (1.0 - k0) * b
        self.c = c - k1 * b
        return k0, k1


class WrenchKalman:
    """Streaming filter of a 6-axis wrench: ``update(t, wrench) -> (filtered, rate)`` (N, N·m, N/s, N·m/s).

    The first sample initialises the state (value = measurement, rate = 0). ``update`` returns
    tuples of six floats; :attr:`force` / :attr:`force_rate` give the force part as 3-tuples.
    """

    def __init__(self, params: KalmanParams | None = None) -> None:
        self.params = p = params or KalmanParams()
        self._cf = SharedCovariance(p.q_force, p.r_force, p.p0_force, p.p0_rate)
        self._ct = SharedCovariance(p.q_torque, p.r_torque, p.p0_force * p.r_torque / p.r_force, p.p0_rate * p.r_torque / p.r_force)
        self.reset()

    def reset(self) -> None:
        self._x = [0.0] * 6
        self._d = [0.0] * 6
        self._t = math.nan
        self._cf.reset()
        self._ct.reset()

    @property
    def initialised(self) -> bool:
        return self._t == self._t  # not NaN

    @property
    def force(self) -> tuple[float, float, float]:
        x = self._x
        return (x[0], x[1], x[2])

    @property
    def force_rate(self) -> tuple[float, float, float]:
        d = self._d
        return (d[0], d[1], d[2])

    def update(self, t: float, wrench: object) -> tuple[list[float], list[float]]:
        """Fuse one wrench sample (any 6-sequence) taken at time ``t`` (s). Non-increasing time is
        treated as a repeated sample: it is fused with ``dt = 0`` (a pure measurement update)."""
        x, d = self._x, self._d
        if self._t != self._t:
            for i in range(6):
                x[i] = float(wrench[i])  # type: ignore[index]
                d[i] = 0.0
            self._t = t
            return x, d
        dt = t - self._t
        if dt < 0.0:
            dt = 0.0
        self._t = t if t > self._t else self._t
        for cov, lo in ((self._cf, 0), (self._ct, 3)):
            k0, k1 = cov.gains(dt)
            for i in range(lo, lo + 3):
                pred = x[i] + dt * d[i]
                y = float(wrench[i]) - pred  # type: ignore[index]
                x[i] = pred + k0 * y
                d[i] = d[i] + k1 * y
        return x, d


def filter_series(t: np.ndarray, wrench: np.ndarray, params: KalmanParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Offline: filter a (N,) time / (N, 6) wrench series; returns filtered (N, 6) and rate (N, 6).

    Rows with a non-finite value are skipped (the estimate is held and reported for that row).
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    w = np.asarray(wrench, dtype=float).reshape(-1, 6)
    kf = WrenchKalman(params)
    out = np.full((t.size, 6), np.nan)
    rate = np.full((t.size, 6), np.nan)
    good = np.all(np.isfinite(w), axis=1) & np.isfinite(t)
    rows = w.tolist()
    for i in range(t.size):
        if good[i]:
            kf.update(float(t[i]), rows[i])
        if kf.initialised:
            out[i] = kf._x
            rate[i] = kf._d
    return out, rate
