"""Stiffness learning from phase-wise variability (seed 001 Eqs. 13-21).

* Eq. 13 / 21: covariance of the positional / orientational displacement,
  ``Sigma_l+1 = (1 - zeta)(Sigma_l + zeta d d^T)``.
* Eqs. 15-18: Frenet-Serret frame ``R = [t n b]`` (columns, base frame) of the learned path from
  its velocity and acceleration. When ``|v|`` gets close to zero (the motion stops) the frame is
  held; when ``|v x a|`` gets close to zero (straight motion) the binormal is held (re-orthogonalised
  to the new tangent) until the path bends again. Before the first bend, the binormal is the
  direction orthogonal to the tangent closest to ``up`` (world z, or x if the tangent is vertical).
* Eq. 19: the covariance in the path frame. With ``R`` holding the axes as columns this is
  ``R^T Sigma R`` (the paper writes ``R Sigma R^T`` with ``R`` as the base-to-path rotation).
* Eq. 20: ``K' = diag(k_nu / (Sigma_nu + eps_nu), k_o / (Sigma'_yy + eps_o), k_o / (Sigma'_zz + eps_o))``
  and ``K = R K' R^T``. We parametrise ``k = k_max * eps`` so ``k_max`` (N/m) is the paper's upper
  bound ``k / eps`` directly, and clip below at ``k_min`` (the most compliant the robot gets).
* Damping (the paper: "it is necessary to adjust also the controller damping"): per path axis
  ``d_i = 2 xi sqrt(m k_i)``, ``D = R diag(d) R^T`` (critically damped for ``xi = 1``).
* Ours, the deviation that feeds Eq. 13 (``[learning] variance_rule``): ``paper`` takes the measured
  ``d = p_m - p_l``; ``force`` and ``stiffness`` take :func:`hand_deviation`, the person's intended
  deviation estimated from the measured one and the F/T force or the robot's impedance force, so that a stiff robot does not read a soft hand's
  variability as consistency (docs/operator.md, issue 15). The ``force`` rule takes the force's slow
  part (:func:`quasi_static_force`, ``variance_force_cutoff``): tremor, noise and a stale sample are
  not the person's intention.
* Rotational stiffness: Eq. 21's covariance in the Frenet-Serret frame of the angular motion
  (tangent = normalised angular velocity), ``k_r,i = k_r,max eps_r / (Sigma'_q,ii + eps_r)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hrc_cli.config import Section, Settings, setting


def covariance_update(sigma: np.ndarray, delta: np.ndarray, zeta: float) -> np.ndarray:
    """Eqs. 13 and 21 on a phase grid: ``(1 - zeta) (Sigma + zeta d d^T)``; sigma (G,3,3), delta (G,3)."""
    d = np.asarray(delta, dtype=float)
    return (1.0 - zeta) * (np.asarray(sigma, dtype=float) + zeta * np.einsum("gi,gj->gij", d, d))


def hand_deviation(delta: np.ndarray, force: np.ndarray, tangent: np.ndarray, hand_stiffness: float) -> np.ndarray:
    """The person's intended deviation across the path, ``d_h = d + P F / K_h`` (G, 3), ``P = I - t t^T``.

    The interaction is the person's hand, a spring ``K_h`` towards the intended point ``h``, in series
    with the robot's impedance ``K_r`` around its reference ``p_l``: the hand's force is
    ``F = K_h (h - p)``, so ``h - p_l = (p - p_l) + F / K_h`` (hand damping aside). Quasi-statically
    ``F = K_r d`` and the measured deviation is ``d = K_h / (K_h + K_r) d_h``: Eq. 13 on ``d`` sees
    ``(K_h / (K_h + K_r))^2`` of the person's variance, which falls as Eq. 20 stiffens the robot, which
    stiffens it further (a positive feedback, worst for a soft hand). ``K_h`` is not known to the
    robot; with an assumed ``hand_stiffness`` ``K^`` the estimate is, quasi-statically,
    ``d_h K_h / (K_h + K_r) (K^ + K_r) / K^``: exact for ``K_h = K^``, and for a softer hand it tends to
    ``K_h / K^`` of the intended deviation as ``K_r`` grows instead of to 0 (the paper's ``d``), so the
    feedback stays bounded. ``force`` (G, 3) is the F/T reading aligned to the grid (``force`` rule:
    it also holds the force the admittance's damping and mass take, and in contact the share the walls
    take) or the robot's impedance force ``K_r d`` (``stiffness`` rule: quasi-static, blind to the
    walls). Only the components across the path (``tangent``, unit rows) are corrected: along it the
    person's force sets the speed (Eqs. 2-4), not the path."""
    return np.asarray(delta, dtype=float) + across_path(force, tangent) / float(hand_stiffness)


#: samples of the median that removes an isolated reading (a stale or glitched F/T sample) before the low-pass
SPIKE_SAMPLES = 5


def quasi_static_force(t: np.ndarray, force: np.ndarray, cutoff: float) -> np.ndarray:
    """The slow part of a cycle's force (N, 3), what :func:`hand_deviation`'s ``F = K_h (h - p)`` is about.

    The hand's force also holds its damping ``D (h_dot + tremor_dot - v)`` and stiffness on the
    physiological tremor (the simulated person's 8-12 Hz band; with their ``D / K = 0.05 s`` the
    damper's share at 10 Hz is ``2 pi 10 * 0.05 = 3.1`` times the spring's), the sensor's noise and,
    at a cycle's first period, any stale reading: none of it is the person's intended deviation, which
    changes over the path (a via point per cycle, below 1 Hz), and each adds variance to every phase
    alike, which flattens Eq. 20's ratio of the stiff ends to the compliant middle. A median over
    :data:`SPIKE_SAMPLES` samples removes isolated readings, then a zero-phase second-order
    Butterworth low-pass at ``cutoff`` Hz (applied forward and back: the cycle is over; ``t`` gives the
    sample period) keeps the slow part. ``cutoff <= 0`` returns the force as it is (the raw reading)."""
    f = np.asarray(force, dtype=float)
    if cutoff <= 0.0:
        return f
    from scipy.signal import butter, medfilt, sosfiltfilt

    dt = float(np.median(np.diff(np.asarray(t, dtype=float))))
    nyquist = 0.5 / dt
    if f.shape[0] < 3 * SPIKE_SAMPLES or cutoff >= nyquist:
        return f
    med = np.column_stack([medfilt(f[:, k], SPIKE_SAMPLES) for k in range(f.shape[1])])
    # medfilt pads with zeros: the first and last samples keep their neighbours' median instead
    h = SPIKE_SAMPLES // 2
    med[:h] = np.median(f[: SPIKE_SAMPLES], axis=0)
    med[-h:] = np.median(f[-SPIKE_SAMPLES:], axis=0)
    sos = butter(2, cutoff / nyquist, output="sos")
    # each end extended by point reflection over one period of the cutoff, about the value there of a
    # straight line fitted to that period: the filter starts from the local trend, not from the first
    # sample (scipy's odd extension pivots on it, tremor and all) and not from a mirrored slope
    pad = min(f.shape[0] - 1, max(round(1.0 / (cutoff * dt)), 2))
    head = 2.0 * _line_end(med[: pad + 1]) - med[pad:0:-1]
    tail = 2.0 * _line_end(med[::-1][: pad + 1]) - med[-2 : -pad - 2 : -1]
    return sosfiltfilt(sos, np.vstack([head, med, tail]), axis=0, padlen=0)[pad:-pad]


def _line_end(x: np.ndarray) -> np.ndarray:
    """The value at the first row of the least-squares straight line through the rows of ``x`` (n, k)."""
    coef = np.polyfit(np.arange(x.shape[0], dtype=float), x, 1)  # rows: slope, intercept
    return coef[1]


def across_path(v: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    """``(I - t t^T) v`` per row: the part of each vector (G, 3) across the path (``tangent``: unit rows)."""
    v = np.asarray(v, dtype=float)
    t = np.asarray(tangent, dtype=float)
    return v - np.sum(v * t, axis=1, keepdims=True) * t


def frenet_serret(
    vel: np.ndarray, acc: np.ndarray, *, speed_eps: float = 1e-6, straight_eps: float = 1e-9, up: np.ndarray | None = None
) -> np.ndarray:
    """Eqs. 15-18 along a path: rotation matrices (G, 3, 3) with columns tangent, normal, binormal."""
    vel = np.asarray(vel, dtype=float)
    acc = np.asarray(acc, dtype=float)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=float)
    g = vel.shape[0]
    out = np.empty((g, 3, 3))
    t_prev: np.ndarray | None = None
    b_prev: np.ndarray | None = None
    for i in range(g):
        v = vel[i]
        sp = float(np.linalg.norm(v))
        if sp < speed_eps:  # the motion stops: suspend the update of R (Eq. 16)
            if t_prev is None:
                out[i] = np.nan
                continue
            t = t_prev
        else:
            t = v / sp
        c = np.cross(v, acc[i])
        cn = float(np.linalg.norm(c))
        if sp >= speed_eps and cn > straight_eps * max(sp, 1.0) ** 2:
            b = c / cn  # Eq. 17
        else:  # straight: hold the binormal (Eq. 17 suspended)
            ref = b_prev if b_prev is not None else _orthogonal_hint(t, up)
            b = ref - float(ref @ t) * t
            bn = float(np.linalg.norm(b))
            b = b / bn if bn > 1e-9 else _orthogonal_hint(t, up)
        n = np.cross(b, t)  # Eq. 18
        out[i] = np.column_stack([t, n, b])
        t_prev, b_prev = t, b
    # phases before the first motion take the first valid frame
    bad = np.isnan(out[:, 0, 0])
    if np.all(bad):
        out[:] = np.eye(3)
    elif np.any(bad):
        first = int(np.flatnonzero(~bad)[0])
        out[bad] = out[first]
    return out


def _orthogonal_hint(t: np.ndarray, up: np.ndarray) -> np.ndarray:
    h = up if abs(float(up @ t)) < 0.99 else np.array([1.0, 0.0, 0.0])
    b = h - float(h @ t) * t
    return b / np.linalg.norm(b)


def to_path_frame(sigma: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Eq. 19: covariance in the path frame, ``R^T Sigma R`` for each phase (G,3,3)."""
    return np.einsum("gji,gjk,gkl->gil", rot, sigma, rot)


@dataclass(frozen=True)
class StiffnessBounds(Settings, table="stiffness"):
    """``[stiffness]``: gains of Eq. 20 as upper bounds (k / eps), floors, and the damping of the impedance."""

    k_max: float = setting(3000.0, unit="N/m", above=0.0, help="lateral stiffness upper bound k_o / eps_o")
    k_min: float = setting(50.0, unit="N/m", min=0.0, help="lateral stiffness floor (most compliant)")
    var_floor: float = setting(2.5e-7, unit="m^2", above=0.0, help="eps_o")
    kt_max: float = setting(3000.0, unit="N/m", above=0.0, help="tangential stiffness upper bound k_nu / eps_nu")
    kt_min: float = setting(50.0, unit="N/m", min=0.0, help="tangential stiffness floor")
    nu_var_floor: float = setting(1e-3, above=0.0, help="eps_nu (speed factor^2)")
    kr_max: float = setting(40.0, unit="N·m/rad", above=0.0, help="rotational stiffness upper bound")
    kr_min: float = setting(2.0, unit="N·m/rad", min=0.0, help="rotational stiffness floor")
    rot_var_floor: float = setting(1e-4, unit="rad^2", above=0.0, help="rotational variance floor")
    mass: float = setting(4.0, unit="kg", above=0.0, help="apparent mass of the impedance (damping and admittance)")
    inertia: float = setting(0.08, unit="kg·m²", above=0.0, help="apparent rotational inertia")
    damping_ratio: float = setting(1.0, above=0.0, help="xi of the damping 2 xi sqrt(m k)")

    def check(self, section: Section) -> None:
        """Every floor is at most its bound."""
        for lo, hi in (("k_min", "k_max"), ("kt_min", "kt_max"), ("kr_min", "kr_max")):
            if getattr(self, lo) > getattr(self, hi):
                raise section.error(lo, f"must be <= {hi} ({getattr(self, hi)}), got {getattr(self, lo)}")


def stiffness_path_frame(sigma_path: np.ndarray, sigma_nu: np.ndarray, bounds: StiffnessBounds) -> np.ndarray:
    """Eq. 20's diagonal ``K'`` (G, 3): tangential from the speed variance, lateral from Sigma'_yy, Sigma'_zz."""
    b = bounds
    kt = b.kt_max * b.nu_var_floor / (np.maximum(np.asarray(sigma_nu, dtype=float), 0.0) + b.nu_var_floor)
    syy = np.maximum(sigma_path[:, 1, 1], 0.0)
    szz = np.maximum(sigma_path[:, 2, 2], 0.0)
    kn = b.k_max * b.var_floor / (syy + b.var_floor)
    kb = b.k_max * b.var_floor / (szz + b.var_floor)
    return np.column_stack([np.clip(kt, b.kt_min, b.kt_max), np.clip(kn, b.k_min, b.k_max), np.clip(kb, b.k_min, b.k_max)])


def rotational_stiffness_frame(sigma_q_path: np.ndarray, bounds: StiffnessBounds) -> np.ndarray:
    """Rotational stiffness per axis of the angular Frenet-Serret frame (G, 3), from Eq. 21's covariance."""
    b = bounds
    diag = np.maximum(np.einsum("gii->gi", sigma_q_path), 0.0)
    return np.clip(b.kr_max * b.rot_var_floor / (diag + b.rot_var_floor), b.kr_min, b.kr_max)


def to_base(kdiag: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Eq. 20's ``K = R K' R^T`` for each phase (G, 3, 3)."""
    return np.einsum("gij,gj,gkj->gik", rot, kdiag, rot)


def damping_diag(kdiag: np.ndarray, mass: float, ratio: float) -> np.ndarray:
    """Damping per path axis ``2 xi sqrt(m k)`` (N s/m), matching the stiffness of Eq. 20."""
    return 2.0 * ratio * np.sqrt(mass * np.maximum(kdiag, 0.0))
