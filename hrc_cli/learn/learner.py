"""One learning step after a cycle: align, then update offsets, speed profile and covariances.

Order, as in seed 001 Sec. II-III: align the measured cycle to the reference grid (Eq. 22 or a
baseline), then on every grid phase

* spatial (Eqs. 5-7, 8-10):   ``p~ += zeta_p (p_m - p_l)``, ``q~ = exp(zeta_o omega / 2) * q~``
* covariances (Eqs. 13, 21):  ``Sigma = (1 - zeta)(Sigma + zeta d d^T)``, with ``d`` the measured
  deviation (``variance_rule = "paper"``) or the person's intended one estimated from it and the
  F/T force (``"force"``; its slow part with ``variance_force_cutoff``,
  :func:`~hrc_cli.learn.stiffness.quasi_static_force`) or the robot's impedance force (``"stiffness"``),
  :func:`~hrc_cli.learn.stiffness.hand_deviation`
* temporal (Eqs. 11-12, 14):  ``nu_c += zeta_nu (nu_l - nu_{l-1} + nu_h)`` and ``Sigma_nu``,
  suspended on the phases where the operator was stopping the robot (``temporal_rule``: the paper's
  rule or our gated one, :func:`temporal_step`),

and re-encode every signal with the RBFs of the phase (Eq. 3). Pure numpy: no devices, no files.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hrc_cli.config import Settings, setting
from hrc_cli.learn import ALIGNERS
from hrc_cli.learn.align import augment, chord_tangents, dtw_align, phase_align, project, sample_at
from hrc_cli.learn.metrics import normalised_path_length
from hrc_cli.learn.policy import Policy, PolicyTables, sym_to_vec
from hrc_cli.learn.spatial import offset_update, quat_offset_update
from hrc_cli.learn.speed import speed_variance_update, stop_mask, temporal_update
from hrc_cli.learn.stiffness import covariance_update, hand_deviation, quasi_static_force
from hrc_cli.motion import quaternion as Q


@dataclass(frozen=True)
class LearningRates(Settings, table="learning"):
    """``[learning]``: learning rates (Eqs. 6, 9, 11), stop detection, Eq. 22's orientation weight,
    the chord over which the projection's reference tangents are taken and its ``max_gap`` guard."""

    zeta_p: float = setting(0.5, min=0.0, max=1.0, help="positional learning rate (Eqs. 6, 13)")
    zeta_o: float = setting(0.5, min=0.0, max=1.0, help="orientational learning rate (Eqs. 9, 21)")
    zeta_nu: float = setting(0.5, min=0.0, max=1.0, help="speed learning rate (Eqs. 11, 14)")
    stop_fraction: float = setting(0.3, min=0.0, max=1.0,
                                   help="nu < stop_fraction * nu_c with nu_h < 0: the operator is stopping the robot")
    stop_margin: float = setting(0.3, unit="s", min=0.0, max=5.0, help="temporal learning is suspended this long around a stop")
    rot_weight: float = setting(0.0, unit="m/rad", min=0.0, max=10.0, help="weight of the orientation term of Eq. 22 in the projection")
    ridge: float = setting(1e-6, min=0.0, max=1.0, help="relative regularisation of the learned RBF weights")
    tangent_chord: float = setting(0.01, unit="m", min=0.0, max=1.0, help="the projection takes reference tangents over at least this chord")
    max_gap: float = setting(0.05, key="max_align_gap", unit="m", min=1e-4, max=10.0,
                             help="a projected point farther than this from its reference point is not used")
    temporal: str = setting("gated", key="temporal_rule", choices=("paper", "gated"),
                            help="paper: Eq. 11 as written; gated: Eq. 11 where nu sets the speed, the demonstrated timing where the path is at rest")
    gate_fraction: float = setting(0.25, key="temporal_gate_fraction", above=0.0, max=1.0,
                                   help="gated: full rate where the nominal speed is at least this share of its peak")
    variance: str = setting("force", key="variance_rule", choices=("paper", "force", "stiffness"),
                            help="paper: Eq. 13 on the measured deviation d; force: on the person's intended deviation "
                                 "d + F / variance_hand_stiffness across the path (F: the F/T force); stiffness: the same with "
                                 "the robot's impedance force K_r d for F")
    hand_stiffness: float = setting(800.0, key="variance_hand_stiffness", unit="N/m", above=0.0, max=1e6,
                                    help="force, stiffness: the hand stiffness the estimate assumes (the stiff end of the population) when "
                                         "variance_hand_estimate is fixed, or until the dither has measured one")
    hand_estimate: str = setting("dither", key="variance_hand_estimate", choices=("fixed", "dither"),
                                 help="force, stiffness: K_h is variance_hand_stiffness (fixed), or the person's own, measured "
                                      "with a small dither across the middle of the path (dither; learn/hand.py)")
    dither_amplitude: float = setting(0.001, unit="m", min=0.0, max=0.005,
                                      help="dither: the amplitude of each of its two sinusoids (3 and 5 Hz) across the path, "
                                           "over 25-75 % of it; 0: no dither (as fixed)")
    force_cutoff: float = setting(2.0, key="variance_force_cutoff", unit="Hz", min=0.0, max=100.0,
                                  help="force: the F/T force's low-pass before the estimate (median of 5 samples, then zero-phase "
                                       "Butterworth; removes tremor, noise, stale samples; below the 8-12 Hz tremor: a choice); 0: the raw reading")

    @property
    def dithers(self) -> bool:
        """Whether the cycles dither the command to measure the person's hand (:mod:`hrc_cli.learn.hand`)."""
        return self.hand_estimate == "dither" and self.variance != "paper" and self.dither_amplitude > 0.0


@dataclass
class CycleSamples:
    """What one cycle measured, per control period: time (s), pose, speed factors, commanded phase and,
    when known, the F/T force of the person (N, base frame; the ``force`` variance rule needs it)."""

    t: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    nu: np.ndarray
    nu_c: np.ndarray
    nu_h: np.ndarray
    phase: np.ndarray
    force: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.t).size
        for name in ("pos", "quat", "nu", "nu_c", "nu_h", "phase", "force"):
            if getattr(self, name) is not None and np.asarray(getattr(self, name)).shape[0] != n:
                raise ValueError(f"cycle samples: {name} has a different length than t")
        if n < 4:
            raise ValueError("a cycle needs at least 4 samples")


def align_projection(tab: PolicyTables, cyc: CycleSamples, z: LearningRates) -> np.ndarray:
    """Eq. 22 with chord tangents, the ``max_gap`` guard and, when ``rot_weight`` > 0, its orientation term."""
    pos = np.asarray(cyc.pos, dtype=float)
    if z.rot_weight > 0.0:
        quat = Q.make_continuous(np.asarray(cyc.quat, dtype=float))
        q_ref0 = tab.quat[0]
        r_ref = Q.rotvec_between(np.broadcast_to(q_ref0, tab.quat.shape), tab.quat)
        r_meas = Q.rotvec_between(np.broadcast_to(q_ref0, quat.shape), quat)
        ref_t = np.hstack([chord_tangents(tab.pos, z.tangent_chord), z.rot_weight * tab.rot_tangent])
        ref_t /= np.maximum(np.linalg.norm(ref_t, axis=1, keepdims=True), 1e-12)
        return project(augment(tab.pos, r_ref, z.rot_weight), augment(pos, r_meas, z.rot_weight), ref_t, max_gap=z.max_gap)
    return project(tab.pos, pos, chord_tangents(tab.pos, z.tangent_chord), max_gap=z.max_gap)


def align_dtw(tab: PolicyTables, cyc: CycleSamples, z: LearningRates) -> np.ndarray:
    """Dynamic time warping of the positions (``dtaidistance``)."""
    return dtw_align(tab.pos, np.asarray(cyc.pos, dtype=float))


def align_phase(tab: PolicyTables, cyc: CycleSamples, z: LearningRates) -> np.ndarray:
    """Same-phase pairing: the sample at which the commanded phase reached each grid phase."""
    return phase_align(tab.phase, cyc.phase)


def align_cycle(tab: PolicyTables, cyc: CycleSamples, method: str, rates: LearningRates) -> np.ndarray:
    """Fractional measured index (grid,) of each grid phase by ``method`` (:data:`ALIGNERS`), as the
    learning step uses it. ``bench/bench_align.py`` times this function."""
    return ALIGNERS.get(method)(tab, cyc, rates)


@dataclass(frozen=True)
class Alignment:
    """One method's alignment of a cycle: the fractional measured index of each grid phase, seed 001
    Fig. 4's distance measure (mm) of that pairing, and the time :func:`align_cycle` took (ms)."""

    kappa: np.ndarray
    distance_mm: float
    ms: float


def align_all(tab: PolicyTables, cyc: CycleSamples, rates: LearningRates, nodes: int = 100) -> dict[str, Alignment]:
    """Every alignment method on one cycle's data. The distance measure is the cumulative distance (mm)
    between the reference and the measured point each method pairs with it, at ``nodes`` points equally
    spaced in the reference's arc length; it needs no ground truth (Sec. III: similarity measures
    "minimize the cumulative distance between nodes of compared trajectories")."""
    u = normalised_path_length(tab.pos)
    keep = np.concatenate([[True], np.diff(u) > 0])
    grid = np.linspace(0.0, 1.0, nodes)
    ref = np.column_stack([np.interp(grid, u[keep], tab.pos[keep, d]) for d in range(3)])
    out: dict[str, Alignment] = {}
    for method in ALIGNERS:
        t0 = time.perf_counter()
        kappa = align_cycle(tab, cyc, method, rates)
        ms = 1000.0 * (time.perf_counter() - t0)
        at_nodes = np.interp(grid, u[keep], kappa[keep])
        dist = float(1000.0 * np.linalg.norm(sample_at(cyc.pos, at_nodes) - ref, axis=1).sum())
        out[method] = Alignment(kappa, dist, ms)
    return out


def speed_gate(tab: PolicyTables, rates: LearningRates) -> np.ndarray:
    """``g(s) = min(1, v0(s) / (gate_fraction * max v0))`` with ``v0 = |dp/du|``: how much authority ``nu``
    has over the path speed on each grid phase (0 at rest, 1 where the rule is the paper's)."""
    v0 = np.linalg.norm(tab.dpos_du, axis=1)
    ref = rates.gate_fraction * float(v0.max())
    return np.clip(v0 / ref, 0.0, 1.0) if ref > 0.0 else np.ones(v0.size)


def temporal_step(tab: PolicyTables, nu_m: np.ndarray, nu_prev: np.ndarray | None, nuh_m: np.ndarray,
                  rates: LearningRates, suspended: np.ndarray) -> np.ndarray:
    """The learned speed profile after this cycle. ``paper``: Eqs. 11-12 as written. ``gated`` (ours):
    ``nu_c + g (Eq. 11 step) - zeta_nu (1 - g)(nu_c - 1)`` with ``g`` from :func:`speed_gate`.

    Near the path's ends the nominal speed goes to 0 (the motion starts and ends at rest): the person's
    force there (``nu_h``) cannot be reduced by a larger ``nu_c``, and Eq. 11, an integrator of
    ``nu_h``, winds ``nu_c`` up cycle after cycle towards ``nu_max``. The gated rule keeps the
    demonstrated timing where ``nu`` has no authority: at equilibrium ``nu_c - 1 = g / (1 - g) delta``,
    bounded, and it is the paper's rule wherever ``g = 1``."""
    eq11 = temporal_update(tab.nu_c, nu_m, nu_prev, nuh_m, rates.zeta_nu, suspended)
    if rates.temporal == "paper":
        return eq11
    g = speed_gate(tab, rates)
    new = tab.nu_c + g * (eq11 - tab.nu_c) - rates.zeta_nu * (1.0 - g) * (tab.nu_c - 1.0)
    return np.where(suspended, tab.nu_c, new)


def learn_cycle(policy: Policy, cyc: CycleSamples, method: str, rates: LearningRates,
                kappa: np.ndarray | None = None) -> tuple[Policy, dict[str, Any]]:
    """Update ``policy`` from one cycle; returns the new policy and per-grid diagnostics. ``kappa``: this
    cycle's :func:`align_cycle` by ``method`` when already computed."""
    tab = policy.tables()
    s = tab.phase
    b = policy.basis
    z = rates
    pos = np.asarray(cyc.pos, dtype=float)
    quat = Q.make_continuous(np.asarray(cyc.quat, dtype=float))
    if kappa is None:
        kappa = align_cycle(tab, cyc, method, rates)
    p_m = sample_at(pos, kappa)
    q_m = Q.normalize(sample_at(quat, kappa))
    q_m = np.where(np.sum(q_m * tab.quat, axis=1, keepdims=True) < 0, -q_m, q_m)
    nu_m = sample_at(cyc.nu, kappa)
    nuh_m = sample_at(cyc.nu_h, kappa)
    stopped = stop_mask(cyc.t, cyc.nu, cyc.nu_c, cyc.nu_h, stop_fraction=z.stop_fraction, margin_s=z.stop_margin)
    # a grid phase is suspended when any masked sample lies between its aligned index and the next one's
    st_idx = np.flatnonzero(stopped)
    lo = np.floor(kappa).astype(int)
    hi = np.ceil(np.concatenate([kappa[1:], kappa[-1:]])).astype(int)
    if st_idx.size:
        a = np.searchsorted(st_idx, lo, side="left")
        c = np.searchsorted(st_idx, hi, side="right")
        suspended = c > a
    else:
        suspended = np.zeros(s.size, dtype=bool)

    # spatial (Eqs. 6-7, 9-10): offsets relative to the demonstrated path
    p_tilde_old, q_tilde_old = policy.offsets()
    p_tilde, dp = offset_update(p_tilde_old, tab.pos, p_m, z.zeta_p)
    q_tilde, omega = quat_offset_update(q_tilde_old, tab.quat, q_m, z.zeta_o)
    # covariances (Eqs. 13, 21) and temporal learning (Eqs. 11-12, 14)
    d_var = dp
    if z.variance == "force":
        if cyc.force is None:
            raise ValueError("the force variance rule needs the cycle's measured force")
        force = quasi_static_force(cyc.t, cyc.force, z.force_cutoff)
        d_var = hand_deviation(dp, sample_at(force, kappa), tab.tangent, z.hand_stiffness)
    elif z.variance == "stiffness":
        d_var = hand_deviation(dp, np.einsum("gij,gj->gi", tab.stiffness, dp), tab.tangent, z.hand_stiffness)
    sig_p = covariance_update(tab.sigma_p, d_var, z.zeta_p)
    sig_q = covariance_update(tab.sigma_q, omega, z.zeta_o)
    nu_c_new = temporal_step(tab, nu_m, policy.nu_prev, nuh_m, z, suspended)
    sig_nu = speed_variance_update(tab.sigma_nu, nuh_m, z.zeta_nu, suspended)
    nu_prev = np.where(suspended, tab.nu_c if policy.nu_prev is None else policy.nu_prev, nu_m)

    ridge = z.ridge
    new = replace(
        policy,
        w_pos=b.fit(s, p_tilde, ridge),
        w_rot=b.fit(s, Q.log(np.where(q_tilde[:, 3:4] < 0, -q_tilde, q_tilde)), ridge),
        w_nu=b.fit(s, nu_c_new - 1.0, ridge),
        w_sigma_p=b.fit(s, sym_to_vec(sig_p), ridge),
        w_sigma_nu=b.fit(s, sig_nu, ridge),
        w_sigma_q=b.fit(s, sym_to_vec(sig_q), ridge),
        nu_prev=nu_prev,
        cycles=policy.cycles + 1,
        history=list(policy.history),
    )
    diag = {
        "kappa": kappa, "p_m": p_m, "dp": dp, "d_var": d_var, "omega": omega, "nu_m": nu_m, "nu_h": nuh_m,
        "suspended": suspended, "stopped_samples": stopped, "reference": tab.pos,
    }
    return new, diag
