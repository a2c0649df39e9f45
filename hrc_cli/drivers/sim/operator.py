"""The simulated operator: a person holding the handle, as a bounded spring-damper towards their plan.

``SimArm`` calls :meth:`OperatorModel.wrench` once per control period, at its start, with the handle's
pose and twist (base frame), and applies the returned force (N) and torque (N·m) at the handle over
the period's physics substeps (zero-order hold, like the sampled F/T reading). The operator is

    F0 = K (h + tremor - p) + D (h_dot + tremor_dot - v)
    F = F0 + motor_noise |F0| n(t),                        |F| <= max_force
    T = K_r rotvec(q_h q^-1) + D_r (w_h - w),              |T| <= max_torque

with ``h(tau)``, ``q_h(tau)`` the intended hand pose of their :class:`~hrc_cli.drivers.sim.plan.Plan`
on their *own clock* ``tau``. Tremor: three sinusoids per axis in the physiological 8-12 Hz band with
random phases, ``tremor_amp`` m RMS per axis (sub-millimetre). ``n(t)``: unit-variance noise per
axis, low-pass filtered (first order, 50 ms: muscle filters motor-unit firing), scaled by the force:
signal-dependent noise (Harris & Wolpert 1998; Jones, Hamilton & Wolpert 2002).

**Who leads.** The clock runs at the person's own pace (rate ``pace``, 1 by default) while the robot keeps up, so in teach mode (compliant
robot) the person follows their plan in time and drags the robot along. It is coupled to the
robot's progress ``s_r`` along the person's path (the robot's position projected onto it):

    d tau / dt = clip(pace + gamma * deadzone(s_r - s(tau), delta) / max(|s_dot(tau)|, v_min), 0, rate_max)

with ``s_r`` seen ``reaction_time`` late (the feedback delay of voluntary corrections) and ``pace``
the person's own speed (1: the plan's).

When the robot leads (servo mode) at a speed other than the preferred one, the intended point first
leads or lags by up to ``delta`` (``lead_tolerance``), then the person adapts their pace; in steady
state the tangential force is ~ ``K delta + (K / gamma) (v_preferred - v_robot)``: pushing when the
robot is slow, holding back when it is fast, and a "stop" in the plan pulls back on a robot that keeps
going until the person gives in. The intended point therefore never runs away from the robot.
Choices: the spring-damper acts at once (intrinsic muscle impedance), only the pace adaptation is
delayed (time constant ``1 / gamma`` after the delay); the intended pose and pace update every
``update_period`` (2 ms, held in between), the spring, damper, tremor and noise once per control
period (the arm's call).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from hrc_cli.config import Profile, Settings, setting
from hrc_cli.drivers.sim.person import OperatorModel
from hrc_cli.drivers.sim.plan import Plan
from hrc_cli.drivers.sim.scenarios import SCENARIOS, episode_rng, make_plan, scenario_kind
from hrc_cli.motion import quaternion as qt


@dataclass(frozen=True)
class OperatorParams(Settings, table="operator"):
    """``[operator]``: the simulated person's hand impedance, strength, tremor and pace adaptation."""

    stiffness: float = setting(500.0, unit="N/m", min=1.0, max=1e5, help="arm spring towards the intended hand position")
    damping: float = setting(40.0, unit="N·s/m", min=0.0, max=1e4, help="arm damping")
    rot_stiffness: float = setting(8.0, unit="N·m/rad", min=0.0, max=1e4, help="wrist spring towards the intended orientation")
    rot_damping: float = setting(0.6, unit="N·m·s/rad", min=0.0, max=1e3, help="wrist damping")
    max_force: float = setting(40.0, unit="N", min=0.1, max=500.0, help="the most the person pushes with")
    max_torque: float = setting(6.0, unit="N·m", min=0.01, max=100.0, help="the most torque the person applies")
    tremor_amp: float = setting(0.0003, unit="m", min=0.0, max=0.005, help="RMS per axis of the physiological tremor")
    tremor_band: tuple[float, float] = setting((8.0, 12.0), unit="Hz", above=0.0, ordered=True, help="tremor frequency band [low, high]")
    adapt_rate: float = setting(2.0, unit="1/s", min=0.0, max=100.0, help="gamma: how fast the person adapts their pace to a leading robot")
    lead_tolerance: float = setting(0.01, unit="m", min=0.0, max=0.5, help="delta: lead/lag accepted before adapting the pace")
    min_speed: float = setting(0.05, unit="m/s", min=1e-3, max=5.0, help="v_min of the pace adaptation")
    max_rate: float = setting(3.0, min=1.0, max=20.0, help="largest relative pace")
    update_period: float = setting(0.002, unit="s", min=0.0, max=0.1,
                                   help="how often the intended pose and pace are updated (spring and tremor act every call)")
    follow_stiffness: float = setting(100.0, unit="N/m", min=0.0, max=1e4, help="light touch while the robot replays (kind follow)")
    follow_time: float = setting(0.15, unit="s", min=1e-3, max=10.0, help="time constant of the following hand")
    follow_max_force: float = setting(5.0, unit="N", min=0.0, max=100.0, help="force cap of the following hand")
    reaction_time: float = setting(0.0, unit="s", min=0.0, max=1.0,
                                   help="feedback delay: the pace adaptation sees the object this late (the spring acts at once)")
    motor_noise: float = setting(0.0, min=0.0, max=0.5,
                                 help="signal-dependent force noise: SD per N of the person's force (low-pass, 50 ms)")
    pace: float = setting(1.0, min=0.1, max=5.0, help="the person's own speed relative to the plan (their clock's rate when unhindered)")


@dataclass(frozen=True)
class PushParams(Settings, table="push"):
    """``[push]``: in every learning cycle the person stops the object and pushes against its motion
    (seed 001 Sec. II: the operator stops the robot by pushing against the direction of motion)."""

    at: float = setting(0.0, unit="s", min=0.0, max=600.0, help="time after the cycle's start when the push begins (0: no push)")
    force: float = setting(20.0, unit="N", min=0.0, max=200.0, help="the push against the direction of motion")
    duration: float = setting(1.0, unit="s", above=0.0, max=60.0, help="how long the person pushes")
    rise: float = setting(0.05, unit="s", above=0.0, max=5.0, help="the push's force rises linearly over this time")
    from_cycle: int = setting(1, min=0, help="the first cycle with a push (cycle 0 is the demonstration)")


class PushingOperator:
    """An operator that, ``at`` s into each cycle from ``from_cycle`` on, holds the hand where it is (the
    arm impedance of ``[operator]``: ``stiffness``, ``damping``) and pushes ``force`` N against the
    direction the object moved, for ``duration`` s; then goes on with the base operator's plan from where
    it paused (the base's clock is held). ``log`` records each cycle's push window (sim time, s)."""

    def __init__(self, base: OperatorModel, push: PushParams, arm: OperatorParams) -> None:
        self.base, self.push, self.arm = base, push, arm
        self.episode = -1
        self.log: dict[int, tuple[float, float]] = {}
        self._t0: float | None = None
        self._dir: np.ndarray | None = None
        self._hold = np.zeros(3)

    def reset(self, episode: int) -> None:
        self.base.reset(episode)
        self.episode, self._t0, self._dir = int(episode), None, None

    def _active(self) -> bool:
        return self.push.at > 0.0 and self.episode >= self.push.from_cycle

    def _paused(self, t: float) -> float:
        """How long the base operator's clock has been held at time ``t``."""
        if self._t0 is None or not self._active():
            return 0.0
        return float(np.clip(t - self._t0 - self.push.at, 0.0, self.push.duration))

    def wrench(self, t: float, pos: np.ndarray, quat: np.ndarray, lin_vel: np.ndarray,
               ang_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._t0 is None:
            self._t0 = float(t)
        rel = float(t) - self._t0 - self.push.at
        if not self._active() or not 0.0 <= rel < self.push.duration:
            return self.base.wrench(float(t) - self._paused(t), pos, quat, lin_vel, ang_vel)
        v = np.asarray(lin_vel, dtype=float)
        if self._dir is None:  # the push starts: against the motion of this moment, holding this place
            self._dir = v / max(float(np.linalg.norm(v)), 1e-9)
            self._hold = np.asarray(pos, dtype=float).copy()
            self.log[self.episode] = (float(t), float(t) + self.push.duration)
        ramp = min(rel / self.push.rise, 1.0)
        f = self.arm.stiffness * (self._hold - np.asarray(pos, dtype=float)) - self.arm.damping * v
        return f - ramp * self.push.force * self._dir, np.zeros(3)

    def ground_truth(self, t: float) -> dict[str, np.ndarray | float]:
        return self.base.ground_truth(float(t) - self._paused(t))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.base, name)


class _Tremor:
    """Three sinusoids per axis, frequencies uniform in the band, ``amp`` m RMS per axis.

    Tabulated every ``dt`` over ``span`` s (position and velocity, linear interpolation) and repeated
    after that, so a call costs a few list look-ups instead of 18 trigonometric functions.
    """

    def __init__(self, amp: float, band: tuple[float, float], rng: np.random.Generator, span: float = 64.0,
                 dt: float = 0.001) -> None:
        a = amp * math.sqrt(2.0 / 3.0)
        freqs = rng.uniform(band[0], band[1], size=(3, 3))
        phases = rng.uniform(0.0, 2.0 * math.pi, size=(3, 3))
        t = np.arange(0.0, span + dt / 2, dt)
        w = 2.0 * np.pi * freqs  # (axis, term)
        arg = w[None, :, :] * t[:, None, None] + phases[None, :, :]
        self.dt = dt
        self.n = t.size - 1
        # flat [x0, y0, z0, x1, ...] lists: one object each for the garbage collector, not one per row
        self.pos = (a * np.sin(arg)).sum(axis=2).ravel().tolist()
        self.vel = (a * w[None] * np.cos(arg)).sum(axis=2).ravel().tolist()

    def at(self, t: float) -> tuple[list[float], list[float]]:
        f = (t / self.dt) % self.n
        i = int(f)
        w = f - i
        a0, a1, a2, b0, b1, b2 = self.pos[3 * i : 3 * i + 6]
        c0, c1, c2, d0, d1, d2 = self.vel[3 * i : 3 * i + 6]
        return (
            [a0 + w * (b0 - a0), a1 + w * (b1 - a1), a2 + w * (b2 - a2)],
            [c0 + w * (d0 - c0), c1 + w * (d1 - c1), c2 + w * (d2 - c2)],
        )


class _MotorNoise:
    """Unit-variance noise per axis, first-order low-pass (time constant ``tau`` s), tabulated every
    ``dt`` over ``span`` s and repeated: ``at(t)`` is three list look-ups."""

    def __init__(self, rng: np.random.Generator, tau: float = 0.05, span: float = 64.0, dt: float = 0.001) -> None:
        from scipy.signal import lfilter

        a = math.exp(-dt / tau)
        white = rng.normal(0.0, 1.0, size=(int(span / dt), 3))
        # x_i = a x_{i-1} + sqrt(1 - a^2) w_i, started at x_0 = w_0: unit variance throughout
        out = lfilter([math.sqrt(1.0 - a * a)], [1.0, -a], white, axis=0, zi=a * white[:1])[0]
        self.dt, self.n = dt, white.shape[0]
        self.table = out.ravel().tolist()

    def at(self, t: float) -> tuple[float, float, float]:
        k = 3 * (int(t / self.dt) % self.n)
        x, y, z = self.table[k : k + 3]
        return x, y, z


def _flat(a: np.ndarray) -> list[float]:
    """A table (N, k) as one flat list of floats ``[a00, a01, ..., a10, ...]``: fast to build (the plan is
    re-anchored when the hand takes the handle) and one object for the garbage collector, not N rows."""
    return a.ravel().tolist()


def _floats(v: np.ndarray | list[float] | tuple[float, ...]) -> list[float]:
    """A 3- or 4-vector as a list of Python floats (``ndarray.tolist`` is the fast way)."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]


def _wxyz(q: np.ndarray | list[float] | tuple[float, ...]) -> list[float]:
    """An ``(x, y, z, w)`` quaternion as a ``[w, x, y, z]`` list (MuJoCo's order)."""
    x, y, z, w = _floats(q)
    return [w, x, y, z]


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _clamp_norm(x: float, y: float, z: float, limit: float) -> tuple[float, float, float]:
    n = math.sqrt(x * x + y * y + z * z)
    if n > limit:
        f = limit / n
        return x * f, y * f, z * f
    return x, y, z


class PlannedOperator:
    """A person following a :class:`Plan` (rebuilt per repetition from the scenario and the seed)."""

    def __init__(self, profile: Profile, params: OperatorParams, *, seed: int = 0, kind: str | None = None) -> None:
        self.profile = profile
        self.p = params
        self.seed = int(seed)
        self.kind = kind
        # [scenario] anchor: "absolute" plan in base coordinates; "start": moved to the handle's first pose
        self.anchor_mode = profile.section("scenario").str("anchor", "absolute", choices=("absolute", "start"))
        self.episode = -1
        self.plan: Plan | None = None
        self.reset(0)

    # --- OperatorModel -----------------------------------------------------------------------------

    def reset(self, episode: int) -> None:
        plan = make_plan(self.profile, seed=self.seed, episode=episode, task=self.kind)
        if plan is None:
            raise ValueError("PlannedOperator needs a scenario with a plan")
        self.episode = int(episode)
        self.plan = plan
        rng = episode_rng(self.seed, episode + 1_000_003)
        self._tremor = _Tremor(self.p.tremor_amp, self.p.tremor_band, rng)
        self._noise = _MotorNoise(rng) if self.p.motor_noise > 0.0 else None
        self._seen: deque[tuple[float, float, float, float]] = deque()  # (t, robot position) for the delay
        self._tab = {
            "s": plan.s.tolist(),
            "p": _flat(plan.pos),  # flat tables: row i of a (N, k) table is [k i, k i + k)
            "v": _flat(plan.vel),
            "q": _flat(plan.quat),
            "w": _flat(plan.ang_vel),
            "c": plan.intention.tolist(),
        }
        self._sdot = np.gradient(plan.s, plan.dt).tolist()
        self._path = _flat(plan.path_pos)
        self._n = plan.s.size
        # the plan's grid and extent as floats, read every period (Plan's properties recompute them)
        self._dt, self._ds, self._length, self._duration = float(plan.dt), float(plan.ds), plan.length, plan.duration
        self._tau = 0.0
        self._iw = (0, 0.0)  # _index() at the last _intend
        self._rate = 1.0
        self._t_last: float | None = None
        self._cur_rate = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # intended velocities times the clock rate
        p = self.p
        self._gains = (p.stiffness, p.damping, p.rot_stiffness, p.rot_damping, p.max_force, p.max_torque,
                       p.update_period - 1e-9)
        self._j = 0  # index of the robot's projection on the path
        self._force = (0.0, 0.0, 0.0)
        self._torque = (0.0, 0.0, 0.0)
        self._progress_robot = 0.0
        self._anchored = self.anchor_mode == "absolute"

    def anchor(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Move the whole plan rigidly so that it starts at this pose (``[scenario] anchor = "start"``).

        Positions shift by ``pos - p_0``; orientations turn by ``quat * conj(q_0)`` (base frame) about
        the start point, so the person makes the paper's motion from wherever the handle is.
        """
        assert self.plan is not None
        plan = self.plan
        rot = qt.mul(qt.normalize(quat), qt.conj(plan.quat[0]))
        rmat = _quat_matrix(rot)
        p0 = plan.pos[0]
        plan.pos = (plan.pos - p0) @ rmat.T + np.asarray(pos, dtype=float)
        plan.vel = plan.vel @ rmat.T
        plan.ang_vel = plan.ang_vel @ rmat.T
        plan.path_pos = (plan.path_pos - p0) @ rmat.T + np.asarray(pos, dtype=float)
        plan.quat = qt.make_continuous(qt.mul(np.broadcast_to(rot, plan.quat.shape), plan.quat))
        self._tab.update(p=_flat(plan.pos), v=_flat(plan.vel), q=_flat(plan.quat), w=_flat(plan.ang_vel))
        self._path = _flat(plan.path_pos)
        self._anchored = True

    def wrench(
        self, t: float, pos: np.ndarray, quat: np.ndarray, lin_vel: np.ndarray, ang_vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        f = self.wrench_fast(float(t), _floats(pos), _wxyz(quat), [*_floats(ang_vel), *_floats(lin_vel)])
        return np.array(f[:3]), np.array(f[3:])

    def wrench_fast(
        self, t: float, pos: list[float], quat_wxyz: list[float], vel6: list[float]
    ) -> tuple[float, float, float, float, float, float]:
        """:meth:`wrench` on plain floats, what ``SimArm`` calls every control period (same arithmetic, no arrays).

        ``pos`` (m), ``quat_wxyz`` (MuJoCo order), ``vel6`` = angular then linear velocity (MuJoCo's
        ``mj_objectVelocity`` order); returns force (N) then torque (N·m).
        """
        px, py, pz = pos
        if not self._anchored:
            qw, qx, qy, qz = quat_wxyz
            self.anchor(np.array(pos), np.array((qx, qy, qz, qw)))
        if self._t_last is None:
            self._t_last = t
            self._intend()
        k, d, kr, dr, max_f, max_t, upd = self._gains
        if t - self._t_last >= upd:  # the person's pace and intended pose update at this rate
            self._advance_clock(t, t - self._t_last, px, py, pz)
            self._t_last = t
            self._intend()
        hp, _hv, qh, _wh = self._cur
        hv, wh = self._cur_rate
        # tremor (see _Tremor.at), inlined
        tr = self._tremor
        f = (t / tr.dt) % tr.n
        i = int(f)
        w = f - i
        a0, a1, a2, b0, b1, b2 = tr.pos[3 * i : 3 * i + 6]
        c0, c1, c2, e0, e1, e2 = tr.vel[3 * i : 3 * i + 6]
        wx, wy, wz, vx, vy, vz = vel6
        fx = k * (hp[0] + (a0 + w * (b0 - a0)) - px) + d * (hv[0] + (c0 + w * (e0 - c0)) - vx)
        fy = k * (hp[1] + (a1 + w * (b1 - a1)) - py) + d * (hv[1] + (c1 + w * (e1 - c1)) - vy)
        fz = k * (hp[2] + (a2 + w * (b2 - a2)) - pz) + d * (hv[2] + (c2 + w * (e2 - c2)) - vz)
        n = math.sqrt(fx * fx + fy * fy + fz * fz)
        if self._noise is not None:  # signal-dependent noise: SD motor_noise |F0| per axis
            g = self.p.motor_noise * n
            nx, ny, nz = self._noise.at(t)
            fx, fy, fz = fx + g * nx, fy + g * ny, fz + g * nz
            n = math.sqrt(fx * fx + fy * fy + fz * fz)
        if n > max_f:
            s = max_f / n
            fx, fy, fz = fx * s, fy * s, fz * s
        # T: rotation vector of q_h conj(q) (base frame), then the damper on the angular velocity
        ax, ay, az, aw = qh
        bw, bx, by, bz = quat_wxyz
        bx, by, bz = -bx, -by, -bz
        x = aw * bx + ax * bw + ay * bz - az * by
        y = aw * by - ax * bz + ay * bw + az * bx
        z = aw * bz + ax * by - ay * bx + az * bw
        q4 = aw * bw - ax * bx - ay * by - az * bz
        if q4 < 0.0:
            x, y, z, q4 = -x, -y, -z, -q4
        n = math.sqrt(x * x + y * y + z * z)
        s = 2.0 if n < 1e-12 else 2.0 * math.atan2(n, q4) / n
        tx = kr * (x * s) + dr * (wh[0] - wx)
        ty = kr * (y * s) + dr * (wh[1] - wy)
        tz = kr * (z * s) + dr * (wh[2] - wz)
        n = math.sqrt(tx * tx + ty * ty + tz * tz)
        if n > max_t:
            s = max_t / n
            tx, ty, tz = tx * s, ty * s, tz * s
        self._force = (fx, fy, fz)
        self._torque = (tx, ty, tz)
        return fx, fy, fz, tx, ty, tz

    def ground_truth(self, t: float) -> dict[str, np.ndarray | float]:
        """At the operator's current clock: intended pose (no tremor), velocity, intention, progress, wrench.

        Empty until the first :meth:`wrench` call when the plan is anchored to the handle's first pose
        (where the plan lies is not known before the hand touches the handle).
        """
        if not self._anchored or self._t_last is None:
            return {}
        i, w = self._iw  # the clock's table index of the last update (the clock moves only there)
        hp, _hv, qh, _wh = self._cur  # the intended pose of the last update (what the spring pulls to)
        hv, wh = self._cur_rate
        rate = self._rate
        inv_len = 1.0 / max(self._length, 1e-12)
        return {
            "pos": np.array(hp),
            "quat": np.array(qh),
            "lin_vel": np.array(hv),
            "ang_vel": np.array(wh),
            "intention": float(self._tab["c"][i + 1 if w > 0.5 else i]),
            "progress": self._lerp1("s", i, w) * inv_len,
            "robot_progress": self._progress_robot * inv_len,
            "clock": self._tau,
            "rate": rate,
            "done": float(self._tau >= self._duration),
            "force": np.array(self._force),
            "torque": np.array(self._torque),
        }

    # --- extras ------------------------------------------------------------------------------------

    def initial_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the hand (and so the handle) starts: the plan's first pose (m, xyzw)."""
        assert self.plan is not None
        return self.plan.start_pose

    @property
    def duration(self) -> float:
        """Length of the plan on the operator's clock (s)."""
        assert self.plan is not None
        return self.plan.duration

    @property
    def done(self) -> bool:
        assert self.plan is not None
        return self._tau >= self.plan.duration

    # --- internals ---------------------------------------------------------------------------------

    def _intend(self) -> None:
        """The intended pose of the current clock (linear interpolation of the plan's 1 ms table; the
        quaternion normalized), and its velocities times the clock rate."""
        self._iw = i, w = self._index()
        tab = self._tab
        k = 3 * i
        a0, a1, a2, b0, b1, b2 = tab["p"][k : k + 6]
        hp = [a0 + w * (b0 - a0), a1 + w * (b1 - a1), a2 + w * (b2 - a2)]
        a0, a1, a2, b0, b1, b2 = tab["v"][k : k + 6]
        hv = [a0 + w * (b0 - a0), a1 + w * (b1 - a1), a2 + w * (b2 - a2)]
        a0, a1, a2, a3, b0, b1, b2, b3 = tab["q"][4 * i : 4 * i + 8]
        q0, q1, q2, q3 = a0 + w * (b0 - a0), a1 + w * (b1 - a1), a2 + w * (b2 - a2), a3 + w * (b3 - a3)
        n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        qh = [q0 / n, q1 / n, q2 / n, q3 / n]
        a0, a1, a2, b0, b1, b2 = tab["w"][k : k + 6]
        wh = [a0 + w * (b0 - a0), a1 + w * (b1 - a1), a2 + w * (b2 - a2)]
        self._cur = (hp, hv, qh, wh)
        rate = self._rate
        self._cur_rate = ((hv[0] * rate, hv[1] * rate, hv[2] * rate), (wh[0] * rate, wh[1] * rate, wh[2] * rate))

    def _index(self) -> tuple[int, float]:
        f = self._tau / self._dt
        i = int(f)
        if i >= self._n - 1:
            return self._n - 2, 1.0
        return i, f - i

    def _lerp1(self, key: str, i: int, w: float) -> float:
        tab = self._tab[key]
        return tab[i] + w * (tab[i + 1] - tab[i])

    def _project(self, px: float, py: float, pz: float) -> float:
        """Robot progress along the path (m): local search from the last index, then onto the segment."""
        path = self._path  # flat: point j is path[3 j : 3 j + 3]
        m = len(path) // 3
        j = self._j
        k = 3 * j
        best = (path[k] - px) ** 2 + (path[k + 1] - py) ** 2 + (path[k + 2] - pz) ** 2
        moved = False
        while j + 1 < m:
            k = 3 * j + 3
            nxt = (path[k] - px) ** 2 + (path[k + 1] - py) ** 2 + (path[k + 2] - pz) ** 2
            if nxt > best:
                break
            j, best, moved = j + 1, nxt, True
        while not moved and j > 0:
            k = 3 * j - 3
            prv = (path[k] - px) ** 2 + (path[k + 1] - py) ** 2 + (path[k + 2] - pz) ** 2
            if prv >= best:
                break
            j, best = j - 1, prv
        self._j = j
        k = 3 * j
        a0, a1, a2 = path[k : k + 3]
        b0, b1, b2 = path[k + 3 : k + 6] if j + 1 < m else (a0, a1, a2)
        c0, c1, c2 = path[k - 3 : k] if j > 0 else (a0, a1, a2)
        tx, ty, tz = b0 - c0, b1 - c1, b2 - c2
        tn = math.sqrt(tx * tx + ty * ty + tz * tz)
        ds = self._ds
        if tn < 1e-12:
            return j * ds
        along = ((px - a0) * tx + (py - a1) * ty + (pz - a2) * tz) / tn
        along = max(-ds, min(ds, along))
        return min(max(j * ds + along, 0.0), self._length)

    def _advance_clock(self, t: float, dt: float, px: float, py: float, pz: float) -> None:
        p = self.p
        if p.reaction_time > 0.0:  # the person acts on where the object was reaction_time ago
            seen = self._seen
            seen.append((t, px, py, pz))
            while len(seen) > 1 and seen[1][0] <= t - p.reaction_time:
                seen.popleft()
            _, px, py, pz = seen[0]
        s_r = self._project(px, py, pz)
        self._progress_robot = s_r
        i, w = self._index()
        tab = self._tab["s"]
        err = s_r - (tab[i] + w * (tab[i + 1] - tab[i]))
        delta = p.lead_tolerance
        if err > delta:
            err -= delta
        elif err < -delta:
            err += delta
        else:
            err = 0.0
        sdot = self._sdot
        sd = sdot[i] + w * (sdot[i + 1] - sdot[i])
        rate = p.pace + p.adapt_rate * err / max(abs(sd), p.min_speed)
        self._rate = min(max(rate, 0.0), p.max_rate)
        self._tau += self._rate * dt


class FollowingOperator:
    """A light touch: the hand rests on the handle and follows it with a lag (robot leads, no plan).

    h_dot = (p - h) / follow_time;  F = K_f (h + tremor - p) + D (h_dot + tremor_dot - v), |F| <= follow_max_force.
    """

    #: no torque, so the handle's orientation is not needed (``SimArm`` skips computing it)
    uses_orientation = False

    def __init__(self, params: OperatorParams, *, seed: int = 0) -> None:
        self.p = params
        self.seed = int(seed)
        self.reset(0)

    def reset(self, episode: int) -> None:
        self.episode = int(episode)
        self._tremor = _Tremor(self.p.tremor_amp, self.p.tremor_band, episode_rng(self.seed, episode + 1_000_003))
        self._h: list[float] | None = None
        self._hv = [0.0, 0.0, 0.0]
        self._t_last: float | None = None
        self._force = (0.0, 0.0, 0.0)

    def wrench(
        self, t: float, pos: np.ndarray, quat: np.ndarray, lin_vel: np.ndarray, ang_vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        f = self.wrench_fast(float(t), _floats(pos), _wxyz(quat), [*_floats(ang_vel), *_floats(lin_vel)])
        return np.array(f[:3]), np.zeros(3)

    def wrench_fast(
        self, t: float, pos: list[float], quat_wxyz: list[float], vel6: list[float]
    ) -> tuple[float, float, float, float, float, float]:
        """:meth:`wrench` on plain floats (see :meth:`PlannedOperator.wrench_fast`); the torque is zero."""
        p = self.p
        px, py, pz = pos
        h = self._h
        if h is None or self._t_last is None:
            h = self._h = [px, py, pz]
            self._t_last = t
        dt = t - self._t_last
        if dt > 0.0:
            a = min(dt / p.follow_time, 1.0)
            nx, ny, nz = h[0] + a * (px - h[0]), h[1] + a * (py - h[1]), h[2] + a * (pz - h[2])
            self._hv = [(nx - h[0]) / dt, (ny - h[1]) / dt, (nz - h[2]) / dt]
            h = self._h = [nx, ny, nz]
            self._t_last = t
        tr = self._tremor  # tremor (see _Tremor.at), inlined
        f = (t / tr.dt) % tr.n
        i = int(f)
        w = f - i
        a0, a1, a2, b0, b1, b2 = tr.pos[3 * i : 3 * i + 6]
        c0, c1, c2, e0, e1, e2 = tr.vel[3 * i : 3 * i + 6]
        vx, vy, vz = vel6[3], vel6[4], vel6[5]
        k, d, hv = p.follow_stiffness, p.damping * 0.25, self._hv
        fx = k * (h[0] + (a0 + w * (b0 - a0)) - px) + d * (hv[0] + (c0 + w * (e0 - c0)) - vx)
        fy = k * (h[1] + (a1 + w * (b1 - a1)) - py) + d * (hv[1] + (c1 + w * (e1 - c1)) - vy)
        fz = k * (h[2] + (a2 + w * (b2 - a2)) - pz) + d * (hv[2] + (c2 + w * (e2 - c2)) - vz)
        n = math.sqrt(fx * fx + fy * fy + fz * fz)
        lim = p.follow_max_force
        if n > lim:
            s = lim / n
            fx, fy, fz = fx * s, fy * s, fz * s
        self._force = (fx, fy, fz)
        return fx, fy, fz, 0.0, 0.0, 0.0

    def ground_truth(self, t: float) -> dict[str, np.ndarray | float]:
        """Only the applied wrench and the hand's lag point (``hand_pos``): a passive hand has no plan,
        so no intended pose or intention is reported (nothing to score against)."""
        return {
            "hand_pos": np.array(self._h or (0.0, 0.0, 0.0)),
            "done": 0.0,
            "force": np.array(self._force),
            "torque": np.zeros(3),
        }

    def initial_pose(self) -> None:
        """No plan, no preferred start: the arm keeps its own."""
        return None


def operator_from_profile(
    profile: Profile, *, seed: int = 0, task: str | None = None, kind: str | None = None
) -> OperatorModel:
    """The operator of the profile's scenario.

    ``kind`` (or a ``task`` that names a scenario kind) overrides ``[scenario] kind``; ``kind="follow"``
    gives the light-touch :class:`FollowingOperator` used while the robot replays a skill.
    """
    kind = scenario_kind(profile, kind if kind is not None else task)
    params = OperatorParams.from_profile(profile)
    if kind == "follow":
        return FollowingOperator(params, seed=seed)
    factory = SCENARIOS.get(kind).operator  # the kind's own person, else the planned spring-damper one
    op = factory(profile, seed=seed, task=task) if factory is not None else PlannedOperator(
        profile, params, seed=seed, kind=kind)
    push = PushParams.from_profile(profile)
    return PushingOperator(op, push, params) if push.at > 0.0 else op
