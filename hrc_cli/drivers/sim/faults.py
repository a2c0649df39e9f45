"""The simulated arm's fault monitor: what a UR controller would stop on, checked once per period.

:meth:`FaultMonitor.check` reads the joint state after the period's physics and names the first fault:
non-finite physics, a joint faster than ``[sim] max_joint_speed``, a joint at its range limit, a joint
torque saturated for over 0.1 s, or MuJoCo's bad-acceleration warning (looked at every 50 periods).
``SimArm`` latches the message and reports it through ``healthy()``.
"""

from __future__ import annotations

import math

import mujoco

from hrc_cli.drivers.sim.model import JOINT_NAMES, TORQUE_LIMIT

_SAT = tuple(0.999 * t for t in TORQUE_LIMIT)  # a torque at 99.9 % of the limit counts as saturated
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
_RANGE_MARGIN = 1e-3  # rad inside the joint range
_SATURATED_FOR = 0.1  # s
_WARNING_EVERY = 50  # periods


class FaultMonitor:
    """The fault checks of one arm (joint ranges of ``model``, ``max_joint_speed`` rad/s, ``period`` s)."""

    def __init__(self, model: mujoco.MjModel, *, period: float, max_joint_speed: float) -> None:
        self._nu = int(model.nu)
        limits = [tuple(r) for r in model.jnt_range[: self._nu].tolist()]
        self._bounds = [(lo + _RANGE_MARGIN, hi - _RANGE_MARGIN, sat) for (lo, hi), sat in zip(limits, _SAT, strict=True)]
        self._period = period
        self.max_joint_speed = max_joint_speed
        self._checks = 0
        self._saturated_steps = 0
        self._d: mujoco.MjData | None = None  # the data whose views below check reads
        self._views: tuple = ()

    def check(self, d: mujoco.MjData) -> str | None:
        """The fault after this period's physics, or None; scalar arithmetic, once per period."""
        if d is not self._d:  # persistent views of d's arrays (a property read costs as much as the tolist)
            self._d, self._views = d, (d.qvel, d.qpos, d.actuator_force)
        qv_, q_, af_ = self._views
        qv, q, af = qv_.tolist(), q_.tolist(), af_.tolist()
        if not (math.isfinite(sum(qv)) and math.isfinite(sum(q))):
            return "physics diverged (NaN in the joint state)"
        vmax = self.max_joint_speed
        saturated = False
        for j, (lo, hi, sat) in enumerate(self._bounds):
            v, x, f = qv[j], q[j], af[j]
            if v > vmax or v < -vmax:
                return f"joint {JOINT_NAMES[j]} speed {abs(v):.2f} rad/s exceeds {vmax:.2f} rad/s"
            if x < lo or x > hi:
                return f"joint {JOINT_NAMES[j]} at its limit ({x:.3f} rad)"
            if f >= sat or f <= -sat:
                saturated = True
        fault = None
        if saturated:
            self._saturated_steps += 1
            if self._saturated_steps * self._period > _SATURATED_FOR:
                j = max(range(self._nu), key=lambda k: abs(af[k]) / TORQUE_LIMIT[k])
                fault = f"joint {JOINT_NAMES[j]} torque at its limit for over 0.1 s"
        else:
            self._saturated_steps = 0
        self._checks += 1
        if self._checks % _WARNING_EVERY == 0 and d.warning[_BADQACC].number > 0:
            fault = "physics unstable (MuJoCo reported a bad acceleration)"
        return fault
