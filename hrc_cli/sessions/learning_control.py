"""Runtime glue of the learning cycles: the policy as a reference source and the control-loop hooks.

* :class:`PolicyReference` — the SCDMP reference (Eq. 1) of the current policy: the phase is
  integrated (``tau ds/dt = -alpha_x nu s``), the pose read from the policy tables at that phase
  (``p_l = p0 + p~``, Eq. 5; ``q_l = q~ * q0``, Eq. 8) and the velocity is ``dp_l/du * nu / tau``.
* :class:`LearningHooks` — ``speed_scaling`` (Eqs. 2-4: ``nu = nu_c(s) + nu_h`` from the measured
  wrench projected on the tangents), ``before_command`` (variable impedance: the admittance gets
  ``K(s)``, ``D(s)`` of Eq. 20 at the current phase) and ``after_step`` (collects the samples the
  learner needs and records ``/learning/state``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hrc_cli.config import Settings, setting
from hrc_cli.control.loop import Reference, StepContext
from hrc_cli.learn import hand
from hrc_cli.learn.learner import CycleSamples
from hrc_cli.learn.policy import PolicyTables
from hrc_cli.learn.speed import human_speed_factor, speed_factor
from hrc_cli.learn.stiffness import StiffnessBounds, damping_diag, to_base
from hrc_cli.motion import quaternion as Q

LEARNING_STATE_FIELDS = ("phase", "nu", "nu_c", "nu_h", "k_t", "k_n", "k_b", "stopping")


@dataclass(frozen=True)
class SpeedScaling(Settings, table="speed_scaling"):
    """``[speed_scaling]`` of seed 001 Eq. 4: gains, sigmoid slope and dead bands, ceiling of nu."""

    nu_p: float = setting(0.1, unit="1/N", min=0.0, max=100.0, help="translational gain")
    nu_o: float = setting(0.5, unit="1/(N·m)", min=0.0, max=1000.0, help="rotational gain")
    a: float = setting(2.0, key="sigmoid_a", unit="1/N", min=0.0, max=1000.0, help="slope of the sigmoid")
    force_deadband: float = setting(1.0, unit="N", min=0.0, max=100.0, help="sigmoid of |F| - deadband (0: the literal paper formula)")
    torque_deadband: float = setting(0.2, unit="N·m", min=0.0, max=100.0, help="torque dead band")
    nu_max: float = setting(3.0, min=0.1, max=20.0, help="ceiling of the speed factor")
    stop_hold: bool = setting(True, help="while the person stops the robot, hold it where it comes to rest "
                                         "(false: the paper, the learned impedance throughout)")
    hold_stiffness: float = setting(10000.0, unit="N/m", above=0.0, max=1e6,
                                    help="stop_hold: the stiffness of the hold on every axis (critically damped)")


HOLD_RELEASE_S = 0.3  # s, time constant of the return onto the path after a stop (``stop_hold``)
DITHER_FADE_S = 0.02  # s, time constant of the dither's fade when the person stops the robot


class PolicyReference:
    """Reference source over the policy tables; ``next(dt, nu)`` once per control period."""

    def __init__(self, tables: PolicyTables, tau: float, alpha_x: float) -> None:
        self.tab = tables
        self.tau = float(tau)
        self.alpha_x = float(alpha_x)
        self.g = int(tables.u.size)
        self.s = 1.0
        self.x = 0.0  # fractional grid index
        self._pos = tables.pos.tolist()
        self._quat = tables.quat.tolist()
        self._dpos = tables.dpos_du.tolist()
        self._rot = tables.rot_du.tolist()

    def _row(self) -> tuple[int, float]:
        i = min(int(self.x), self.g - 2)
        return i, self.x - i

    def _lerp(self, rows: list[list[float]], i: int, w: float) -> np.ndarray:
        a, b = rows[i], rows[i + 1]
        return np.array([a[k] + w * (b[k] - a[k]) for k in range(len(a))])

    def at(self, table: np.ndarray) -> np.ndarray:
        """Any per-grid table linearly interpolated at the current phase."""
        i, w = self._row()
        return table[i] * (1.0 - w) + table[i + 1] * w

    @property
    def done(self) -> bool:
        return self.x >= self.g - 1 - 1e-9

    def next(self, dt: float, nu: float) -> Reference:
        end = math.exp(-self.alpha_x)
        self.s = max(self.s * math.exp(-self.alpha_x * nu * dt / self.tau), end)
        u = min(-math.log(self.s) / self.alpha_x, 1.0)
        self.x = u * (self.g - 1)
        i, w = self._row()
        pos = self._lerp(self._pos, i, w)
        quat = Q.normalize(self._lerp(self._quat, i, w))
        done = self.done
        rate = 0.0 if done else nu / self.tau
        lin = self._lerp(self._dpos, i, w) * rate
        ang = self._lerp(self._rot, i, w) * rate
        return Reference(pos, quat, lin, ang, self.s, done)


class LearningHooks:
    """Speed scaling, variable stiffness and sample collection for one cycle."""

    def __init__(self, ref: PolicyReference, scaling: SpeedScaling, *, stop_fraction: float = 0.3,
                 recorder: Any | None = None, learn_speed: bool = True, bounds: StiffnessBounds | None = None,
                 dither: hand.Dither | None = None) -> None:
        self.ref = ref
        self.dither = dither
        self.sc = scaling
        self.rec = recorder
        self.stop_fraction = stop_fraction
        self.learn_speed = learn_speed
        tab = ref.tab
        self._k = tab.stiffness
        self._d = tab.damping
        self._kr = tab.rot_stiffness
        self._kd = tab.kdiag
        self._hold: tuple[np.ndarray, np.ndarray] | None = None
        self._anchor: np.ndarray | None = None
        self._offset: np.ndarray | None = None  # added to the command while held and while it fades
        self._dither_env = 0.0  # this period's dither envelope and direction (the reference's normal)
        self._dither_gate = 1.0  # 0 while the person stops the robot
        self._dither_dir = np.zeros(3)
        self._normals = np.ascontiguousarray(tab.frame[:, :, 1]) if dither is not None else np.zeros((0, 3))
        self._fitted: tuple[np.ndarray, hand.DitherFit] | None = None
        self._stopping = False  # the person stops the robot (before_command, this period)
        if scaling.stop_hold and bounds is not None:  # K, D stiff on every axis (critically damped)
            kd = np.full_like(tab.kdiag, scaling.hold_stiffness)
            self._hold = (to_base(kd, tab.frame), to_base(damping_diag(kd, bounds.mass, bounds.damping_ratio), tab.frame))
        self.rows: dict[str, list[Any]] = {k: [] for k in ("t", "pos", "quat", "nu", "nu_c", "nu_h", "phase", "gt_pos",
                                                           "gt_quat", "gt_intention", "force", "lin_vel", "k",
                                                           "dither_env", "dither_dir", "ref_pos")}
        self._nu_c = 1.0
        self._nu_h = 0.0

    # --- loop hooks ------------------------------------------------------------------------------

    def speed_scaling(self, ctx: StepContext) -> float:
        """Eqs. 2-4 at the current phase (before the reference advances)."""
        w = ctx.state.wrench
        tp = self.ref.at(self.ref.tab.tangent)
        tr = self.ref.at(self.ref.tab.rot_tangent)
        self._nu_c = float(self.ref.at(self.ref.tab.nu_c))
        self._nu_h = human_speed_factor(
            w[:3], w[3:], tp, tr, nu_p=self.sc.nu_p, nu_o=self.sc.nu_o, a=self.sc.a,
            force_deadband=self.sc.force_deadband, torque_deadband=self.sc.torque_deadband,
        )
        return speed_factor(self._nu_c, self._nu_h, self.sc.nu_max)

    def before_command(self, ctx: StepContext) -> None:
        """Variable impedance: K(s), D(s) (Eq. 20 and matching damping) into the loop's admittance.

        Ours (``[speed_scaling] stop_hold``): while the person stops the robot (the stop rule of the
        temporal learning, ``nu < stop_fraction nu_c`` with ``nu_h < 0``), the arm is held where it can
        come to rest under the acceleration limit, stiff on every axis (``hold_stiffness``, critically
        damped: a stop is a hold, speed is what ``nu`` is for); when the person lets go the hold fades
        back onto the path (``HOLD_RELEASE_S``). With the learned tangential stiffness (<= ``kt_max``)
        and the frozen phase's point as the target, a 20 N push swings the arm back by the overshoot
        plus ``F / k`` and it comes below 1 cm/s only after 0.3-0.4 s in later cycles."""
        stopping = self._stopping = ctx.nu < self.stop_fraction * self._nu_c and self._nu_h < 0.0
        adm = ctx.loop.admittance
        if adm is None:
            return
        k, d = self._k, self._d
        if self._hold is not None:
            if stopping:
                k, d = self._hold
                if self._anchor is None:  # onset: hold where the arm can come to rest, not at the frozen phase
                    self._anchor = self._rest_offset(ctx)
                self._offset = self._anchor
            elif self._offset is not None:
                self._anchor = None
                self._offset = self._offset * math.exp(-ctx.loop.period / HOLD_RELEASE_S)  # back onto the path
                if float(self._offset @ self._offset) < 1e-14:  # below 0.1 um: back on the path
                    self._offset = None
            if self._offset is not None and ctx.command_pos is not None:
                ctx.command_pos = ctx.command_pos + self._offset
        if self.dither is not None and ctx.command_pos is not None:
            # a stop stops the dither too (DITHER_FADE_S); it fades back in as the hold does
            tc = DITHER_FADE_S if stopping else HOLD_RELEASE_S
            self._dither_gate += ((0.0 if stopping else 1.0) - self._dither_gate) * (1.0 - math.exp(-ctx.loop.period / tc))
            self._dither_env = self.dither.envelope(self.ref.x / (self.ref.g - 1)) * self._dither_gate
            if self._dither_env > 0.0:  # outside the span the direction is not used (_dither_fit holds it)
                n = self.ref.at(self._normals)  # the reference's normal
                self._dither_dir = n / max(float(np.linalg.norm(n)), 1e-12)
                ctx.command_pos = ctx.command_pos + self._dither_dir * self.dither.offset(float(ctx.state.t), self._dither_env)
        adm.set_stiffness(self.ref.at(k), self.ref.at(d))
        adm.set_rot_stiffness(float(self.ref.at(self._kr)))

    def _rest_offset(self, ctx: StepContext) -> np.ndarray:
        """Along the path tangent: from the frozen reference point to where the arm, moving at ``v``,
        stops under the acceleration limit (``v |v| / 2 a_max`` ahead of it)."""
        tp = self.ref.at(self.ref.tab.tangent)
        tp = tp / max(float(np.linalg.norm(tp)), 1e-12)
        v = float(np.asarray(ctx.state.lin_vel, dtype=float) @ tp)
        ahead = float((np.asarray(ctx.state.pos, dtype=float) - ctx.command_pos) @ tp) if ctx.command_pos is not None else 0.0
        return tp * (ahead + v * abs(v) / (2.0 * ctx.loop.limits.max_tcp_accel))

    def after_step(self, ctx: StepContext) -> None:
        st = ctx.state
        r = self.rows
        r["t"].append(float(st.t))
        r["pos"].append(st.pos)
        r["quat"].append(st.quat)
        r["nu"].append(ctx.nu)
        r["nu_c"].append(self._nu_c)
        r["nu_h"].append(self._nu_h)
        r["phase"].append(self.ref.s)
        r["force"].append(st.wrench[:3])
        r["lin_vel"].append(st.lin_vel)
        kd = self.ref.at(self._kd)
        r["k"].append(kd)
        if self.dither is not None and ctx.reference is not None:
            r["dither_env"].append(self._dither_env)
            r["dither_dir"].append(self._dither_dir)
            r["ref_pos"].append(ctx.reference.pos)
        gt = ctx.ground_truth
        if gt is not None and "pos" in gt:
            r["gt_pos"].append(np.asarray(gt["pos"], dtype=float))
            r["gt_quat"].append(np.asarray(gt.get("quat", Q.IDENTITY), dtype=float))
            r["gt_intention"].append(float(gt.get("intention", float("nan"))))
        if self.rec is not None:
            self.rec.scalars("/learning/state", float(st.t), {
                "phase": self.ref.s, "nu": ctx.nu, "nu_c": self._nu_c, "nu_h": self._nu_h,
                "k_t": float(kd[0]), "k_n": float(kd[1]), "k_b": float(kd[2]), "stopping": float(self._stopping),
            })

    # --- results ---------------------------------------------------------------------------------

    def samples(self) -> CycleSamples:
        """What the learner takes from this cycle; with a dither, the positions and forces without its
        fitted parts (:func:`hrc_cli.learn.hand.analyse`): it is neither the person's path nor their variability."""
        r = self.rows
        pos = np.asarray(r["pos"])
        force = np.asarray(r["force"], dtype=float).reshape(-1, 3)
        fitted = self._dither_fit()
        if fitted is not None:
            e, dither = fitted
            pos, force = pos - dither.displacement[:, None] * e, force - dither.force[:, None] * e
        return CycleSamples(
            t=np.asarray(r["t"]), pos=pos, quat=np.asarray(r["quat"]), nu=np.asarray(r["nu"]),
            nu_c=np.asarray(r["nu_c"]), nu_h=np.asarray(r["nu_h"]), phase=np.asarray(r["phase"]), force=force,
        )

    def hand_impedance(self) -> tuple[float, float, float] | None:
        """The person's hand ``(K, D, M)`` from this cycle's dither (:func:`hrc_cli.learn.hand.analyse`); None
        without one or when it could not be measured."""
        fitted = self._dither_fit()
        return fitted[1].impedance if fitted is not None else None

    def _dither_fit(self) -> tuple[np.ndarray, hand.DitherFit] | None:
        """The dither's direction (n, 3) and its analysis on this cycle's displacement from the reference and
        force along it, once per cycle (the rows are complete when it is first asked); None without a dither."""
        if self._fitted is not None:
            return self._fitted
        r = self.rows
        if self.dither is None or not len(r["dither_env"]) == len(r["t"]) > 0:
            return None
        env = self.array("dither_env")
        on = np.flatnonzero(env > 0.0)
        if on.size == 0:
            return None
        e = self.array("dither_dir")
        e[: on[0]], e[on[-1] + 1:] = e[on[0]], e[on[-1]]  # outside the span: held (the fit high-passes it)
        disp = np.sum((self.array("pos") - self.array("ref_pos")) * e, axis=1)
        self._fitted = (e, hand.analyse(self.array("t"), disp, np.sum(self.array("force") * e, axis=1), env,
                                        self.dither.frequencies))
        return self._fitted

    def array(self, key: str) -> np.ndarray:
        return np.asarray(self.rows[key], dtype=float)


class CompliantDemo:
    """Cycle 0 on a position-controlled arm: compliant in translation, holding the orientation.

    The paper's robot starts "compliant in all degrees of freedom". A long rod gripped at one end
    turns a few degrees under the operator's lateral force (``r x F`` with r ~ 1 m) when the
    orientation is compliant too, and a rod a few degrees off does not go back into a 4 mm groove; so
    we make the demonstration compliant in translation only: a pure damping admittance
    ``v = deadband(F) / D`` (``[learning] demo_damping``, N s/m) while the orientation is held at the
    start. The command is kept within ``leash`` (m) of the measured position: pushed into a contact
    (the rod on the groove floor) a free admittance would otherwise run away, and against a wall the
    stiff joint servo pushes with its stiffness times that distance. With 3 mm, the wrist reached its
    28 N·m limit 0.34 s into the demonstration (seed 0, the grooves' 4 ms contact) while the person
    pushed with under 3 N; with 0.5 mm the demonstrations run through. ``reference`` is a
    :class:`ReferenceSource` for the loop; ``before_command`` sets the command.
    """

    def __init__(self, start_pos: np.ndarray, start_quat: np.ndarray, damping: float, deadband: float = 1.0,
                 leash: float = 0.0005) -> None:
        self.leash = float(leash)
        self.pos = np.asarray(start_pos, dtype=float).copy()
        self.quat = np.asarray(start_quat, dtype=float).copy()
        self.d = float(damping)
        self.deadband = float(deadband)
        self.vel = np.zeros(3)
        self.k = 0

    def next(self, dt: float, nu: float) -> Reference:
        return Reference(self.pos.copy(), self.quat.copy(), self.vel.copy(), np.zeros(3), float("nan"), False)

    def before_command(self, ctx: StepContext) -> None:
        self.k += 1
        f = np.asarray(ctx.state.wrench[:3], dtype=float)
        if self.k <= 10:  # the first readings after start-up are not the operator's (sensor zeroing)
            f = np.zeros(3)
        n = float(np.linalg.norm(f))
        f = f * ((n - self.deadband) / n) if n > self.deadband else np.zeros(3)
        self.vel = f / self.d
        self.pos = self.pos + ctx.loop.period * self.vel
        lead = self.pos - ctx.state.pos
        ln = float(np.linalg.norm(lead))
        if ln > self.leash:  # in contact (rod on the groove floor) the command must not run away
            self.pos = ctx.state.pos + lead * (self.leash / ln)
        ctx.command_pos = self.pos.copy()
        ctx.command_quat = self.quat.copy()
