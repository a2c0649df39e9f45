"""Safety limits of the control loop: watchdog on the inputs, force/tracking limits, command clamping,
and the checks of a whole reference before any motion (workspace box, speed, acceleration, reach).

The per-period parts are scalar Python on 3-vectors (measured in bench/: numpy on tiny vectors costs
more than the whole physics step). Limits come from the profile's ``[safety]`` table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hrc_cli.drivers.base import Arm, ArmState, SafetyLimits
from hrc_cli.errors import InputError
from hrc_cli.motion import quaternion as qt
from hrc_cli.motion.trajectory import Trajectory

#: m, a commanded coordinate beyond this is absurd (a fault), not a far target: finite but huge values
#: would overflow the limiter's velocity to inf and then to NaN
MAX_COMMAND_M = 1000.0


class CommandFault(Exception):
    """A command the limiter refuses to pass on (NaN or infinite pose): the loop stops the arm."""


def _finite(values: list[float]) -> bool:
    return math.isfinite(sum(values))  # NaN and +-inf propagate through a sum (no overflow at these scales)


class Watchdog:
    """Checks each state before it is used; returns a one-line reason to stop, or None.

    Stale data: the state's timestamp did not advance for ``stale_periods`` consecutive periods, or
    the wrench did not change at all (a real F/T sensor's noise changes every sample) for
    ``max(stale_periods, wrench_stale_s / period)`` periods — a sensor slower than the loop (a
    100 Hz FT 300 on a 500 Hz loop repeats each frame 5 times) sets ``wrench_stale_s`` rather than
    loosening the state check — or the state is older than ``watchdog_s`` on the loop's own clock
    (first state time + periods done).
    """

    def __init__(self, limits: SafetyLimits, period: float) -> None:
        self.limits = limits
        self.period = period
        self._last_t: float | None = None
        self._last_w: list[float] | None = None
        self._same_t = 0
        self._same_w = 0
        self._t0: float | None = None
        self._wrench_periods = max(limits.stale_periods, math.ceil(limits.wrench_stale_s / period - 1e-9))

    def check(self, state: ArmState, periods_done: int) -> str | None:
        return self.check_floats(float(state.t), state.pos.tolist(), state.quat.tolist(), state.lin_vel.tolist(),
                                 state.ang_vel.tolist(), state.wrench.tolist(), periods_done)

    def check_floats(self, t: float, pos: list[float], quat: list[float], lin_vel: list[float], ang_vel: list[float],
                     w: list[float], periods_done: int) -> str | None:
        """:meth:`check` on the state's fields as float lists (the loop converts them once a period,
        for this check and the recording); ``w`` is kept, to compare with the next one."""
        lim = self.limits
        # NaN and +-inf propagate through a sum (no overflow at these scales): one check per group
        if not math.isfinite(sum(pos) + sum(quat) + sum(w) + t):
            return "invalid state: NaN or infinite value in pose, twist or wrench"
        if not math.isfinite(sum(lin_vel) + sum(ang_vel)):
            return "invalid state: NaN or infinite value in the twist"
        if self._t0 is None:
            self._t0 = t
        if self._last_t is not None:
            self._same_t = self._same_t + 1 if t <= self._last_t else 0
        self._same_w = self._same_w + 1 if w == self._last_w else 0
        self._last_t, self._last_w = t, w
        if self._same_t >= lim.stale_periods:
            return f"stale state: no new sample for {self._same_t} periods ({self._same_t * self.period * 1e3:.0f} ms)"
        if self._same_w >= self._wrench_periods:
            return f"stale wrench: the F/T reading did not change for {self._same_w} periods"
        age = self._t0 + periods_done * self.period - t
        if age > lim.watchdog_s + 1e-9:
            return f"stale state: {age * 1e3:.1f} ms old (watchdog {lim.watchdog_s * 1e3:.1f} ms)"
        fx, fy, fz, tx, ty, tz = w
        f = math.sqrt(fx * fx + fy * fy + fz * fz)
        if f > lim.max_force:
            return f"force limit: |F| = {f:.1f} N > max_force {lim.max_force:.1f} N"
        tq = math.sqrt(tx * tx + ty * ty + tz * tz)
        if tq > lim.max_torque:
            return f"torque limit: |T| = {tq:.1f} N·m > max_torque {lim.max_torque:.1f} N·m"
        return None

    def tracking(self, error: float) -> str | None:
        if error > self.limits.max_tracking_error:
            return f"tracking error {error * 1e3:.1f} mm > max_tracking_error {self.limits.max_tracking_error * 1e3:.1f} mm"
        return None


class CommandLimiter:
    """Clamps the commanded TCP motion per period: speed, acceleration, angular speed.

    The clamped command ``p`` follows the wanted one ``p*`` with velocity ``v* + c``: ``v*`` the
    wanted command's own velocity and ``c`` a correction towards it of at most ``sqrt(2 a |e|)``
    (``e`` what is left of ``p* - p`` after feeding ``v*`` forward), so a jump is approached at the acceleration limit and braked in time, without
    overshoot; a smooth, feasible command passes unchanged. Then ``|v| <= max_tcp_speed`` and
    ``|v - v_prev| <= max_tcp_accel * dt``. A NaN or infinite pose, or a zero quaternion, raises
    :class:`CommandFault` (nothing is passed on; the loop stops the arm).
    """

    def __init__(self, limits: SafetyLimits, period: float) -> None:
        self.limits = limits
        self.period = period
        self._p: list[float] | None = None
        self._v = [0.0, 0.0, 0.0]
        self._want: list[float] | None = None
        self._q: list[float] | None = None
        self.clamped = 0

    def reset(self, pos: np.ndarray, quat: np.ndarray) -> None:
        self._p = [float(v) for v in pos]
        self._want = list(self._p)
        self._q = [float(v) for v in quat]
        self._v = [0.0, 0.0, 0.0]

    def __call__(self, pos: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wx, wy, wz = pos.tolist() if isinstance(pos, np.ndarray) else (float(v) for v in pos)
        qin = quat.tolist() if isinstance(quat, np.ndarray) else [float(x) for x in quat]
        qa, qb, qc, qd = qin
        qn = qa * qa + qb * qb + qc * qc + qd * qd
        if not (abs(wx) + abs(wy) + abs(wz) <= MAX_COMMAND_M and math.isfinite(qn) and qn > 1e-12):  # False for NaN
            raise CommandFault(f"invalid command: NaN, infinite or zero value in the commanded pose ({wx}, {wy}, {wz}; {qin})")
        if self._p is None or self._q is None or self._want is None:
            self.reset(pos, quat)
            return np.asarray(pos, dtype=float), np.asarray(quat, dtype=float)
        dt, lim = self.period, self.limits
        px, py, pz = self._p
        ox, oy, oz = self._want
        vx, vy, vz = (wx - ox) / dt, (wy - oy) / dt, (wz - oz) / dt  # the wanted command's velocity
        ex, ey, ez = ox - px, oy - py, oz - pz  # error left after feeding it forward
        en = math.sqrt(ex * ex + ey * ey + ez * ez)
        clamped = False
        if en > 1e-12:
            cap = min(en / dt, math.sqrt(2.0 * lim.max_tcp_accel * en)) / en
            vx, vy, vz = vx + ex * cap, vy + ey * cap, vz + ez * cap
        sp = math.sqrt(vx * vx + vy * vy + vz * vz)
        if sp > lim.max_tcp_speed:
            f = lim.max_tcp_speed / sp
            vx, vy, vz = vx * f, vy * f, vz * f
            clamped = True
        ux, uy, uz = self._v
        dx, dy, dz = vx - ux, vy - uy, vz - uz
        a = math.sqrt(dx * dx + dy * dy + dz * dz) / dt
        if a > lim.max_tcp_accel * (1.0 + 1e-9):
            f = lim.max_tcp_accel / a
            vx, vy, vz = ux + dx * f, uy + dy * f, uz + dz * f
            clamped = True
        p = [px + vx * dt, py + vy * dt, pz + vz * dt]
        q = self._limit_rotation(qin)
        if q is None:
            q = qin
        else:
            clamped = True
        self._p, self._v, self._q, self._want = p, [vx, vy, vz], q, [wx, wy, wz]
        if clamped:
            self.clamped += 1
        return np.array(p), np.array(q)

    def _limit_rotation(self, q: list[float]) -> list[float] | None:
        q0 = self._q
        assert q0 is not None
        dot = q0[0] * q[0] + q0[1] * q[1] + q0[2] * q[2] + q0[3] * q[3]
        if dot < 0.0:
            q, dot = [-x for x in q], -dot
        angle = 2.0 * math.acos(min(1.0, dot))
        max_angle = self.limits.max_tcp_ang_speed * self.period
        if angle <= max_angle or angle < 1e-12:
            return None
        f = max_angle / angle  # slerp fraction from q0 towards q
        th = angle / 2.0
        s = math.sin(th)
        a, b = math.sin((1.0 - f) * th) / s, math.sin(f * th) / s
        out = [a * x + b * y for x, y in zip(q0, q, strict=True)]
        n = math.sqrt(sum(x * x for x in out))
        return [x / n for x in out]


# --- the whole reference, before any motion ---------------------------------------------------------


@dataclass(frozen=True)
class ReferencePeaks:
    """Largest TCP speed (m/s), acceleration (m/s^2) and angular speed (rad/s) along a sampled reference."""

    speed: float
    accel: float
    ang_speed: float


def reference_peaks(traj: Trajectory) -> ReferencePeaks:
    """Peaks by finite differences of the samples (central inside, one-sided at the ends)."""
    t, pos = np.asarray(traj.t, dtype=float), np.asarray(traj.pos, dtype=float)
    if t.size < 3:
        return ReferencePeaks(0.0, 0.0, 0.0)
    vel = np.gradient(pos, t, axis=0)
    acc = np.gradient(vel, t, axis=0)
    q = qt.make_continuous(traj.orientations)
    ang = np.linalg.norm(qt.rotvec_between(q[:-1], q[1:]), axis=-1) / np.diff(t)
    return ReferencePeaks(
        float(np.linalg.norm(vel, axis=1).max()), float(np.linalg.norm(acc, axis=1).max()), float(ang.max())
    )


def retime_factor(peaks: ReferencePeaks, limits: SafetyLimits, margin: float = 0.9) -> float:
    """The factor ``k >= 1`` to stretch the duration by so every peak is within ``margin`` of its limit
    (the rest is left for the servo's tracking: the measured TCP overshoots its command slightly).

    Slowing a DMP down by ``k`` (``tau -> k tau``) follows the same path with speeds ``/k`` and
    accelerations ``/k^2`` (seed 000 Eqs. 4-8: time enters only through ``t / tau``).
    """
    return max(
        1.0,
        peaks.speed / (margin * limits.max_tcp_speed),
        peaks.ang_speed / (margin * limits.max_tcp_ang_speed),
        math.sqrt(peaks.accel / (margin * limits.max_tcp_accel)),
    )


def over_limits(peaks: ReferencePeaks, limits: SafetyLimits) -> list[str]:
    """One phrase per ``[safety]`` limit the reference exceeds (empty when it is within all)."""
    out = []
    if peaks.speed > limits.max_tcp_speed:
        out.append(f"peak speed {peaks.speed:.3g} m/s > max_tcp_speed {limits.max_tcp_speed:g} m/s")
    if peaks.accel > limits.max_tcp_accel:
        out.append(f"peak acceleration {peaks.accel:.3g} m/s^2 > max_tcp_accel {limits.max_tcp_accel:g} m/s^2")
    if peaks.ang_speed > limits.max_tcp_ang_speed:
        out.append(f"peak angular speed {peaks.ang_speed:.3g} rad/s > max_tcp_ang_speed {limits.max_tcp_ang_speed:g} rad/s")
    return out


def check_workspace(traj: Trajectory, limits: SafetyLimits, what: str = "the reference") -> None:
    """InputError at the first sample outside the ``[safety]`` workspace box (or not finite)."""
    pos = np.asarray(traj.pos, dtype=float)
    lo, hi = np.asarray(limits.workspace_min), np.asarray(limits.workspace_max)
    inside = np.all((pos >= lo) & (pos <= hi), axis=1)  # False for NaN
    if inside.all():
        return
    k = int(np.flatnonzero(~inside)[0])
    p = ", ".join(f"{x:.4g}" for x in pos[k])
    raise InputError(
        f"{what} leaves the [safety] workspace box at t = {float(traj.t[k]):.3f} s: ({p}) m is outside "
        f"{list(limits.workspace_min)} .. {list(limits.workspace_max)} m; nothing was moved"
    )


def check_reachable(arm: Arm, traj: Trajectory, every_s: float = 0.05, what: str = "the reference") -> bool:
    """Ask the arm's ``reachable`` hook about the poses every ``every_s`` s and the last one, in order;
    InputError at the first unreachable one. Returns False when the arm cannot tell (no hook)."""
    t, pos, quat = np.asarray(traj.t), np.asarray(traj.pos), traj.orientations
    idx, last = [], -math.inf
    for k in range(t.size):
        if t[k] - last >= every_s - 1e-12 or k == t.size - 1:
            idx.append(k)
            last = t[k]
    for k in idx:
        ok = arm.reachable(pos[k], quat[k])
        if ok is None:
            return False
        if not ok:
            p = ", ".join(f"{x:.4g}" for x in pos[k])
            raise InputError(f"{what} is out of the arm's reach at t = {float(t[k]):.3f} s: ({p}) m; nothing was moved")
    return True
