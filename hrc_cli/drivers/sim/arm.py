"""``SimArm``: the MuJoCo arm behind the common :class:`~hrc_cli.drivers.base.Arm` interface, the mode machine.

One control period is ``n_sub`` physics substeps (``[robot] control_rate_hz`` and ``[sim] timestep``).
Each substep runs ``mj_step1`` → (servo targets; the ramp between commands) → ``mj_step2``; the
operator's wrench goes into ``xfrc_applied`` of the handle body once per period, from the state at
its start, and is held over its substeps (zero-order hold, like the sampled F/T reading). The data
is always left *after* ``mj_step1`` of the next step, so :meth:`state` reads kinematics consistent
with ``data.time`` (a plain ``mj_step`` leaves sites one step behind).

``SimArm`` keeps the mode (like a UR e-Series seen through RTDE: **servo** ``servo_pose``, **speed**
``speed``, **stop**, **teach** ``teach_mode``, and the sim extra **impedance**), steps the physics,
couples the person at the handle (:mod:`~hrc_cli.drivers.sim.person`) and composes one part per job:

- :class:`~hrc_cli.drivers.sim.servo.CartesianServo` (``servo.py``): the command and control law of
  each mode (damped least-squares IK step with feed-forward and the ramp between commands; teach
  damping; impedance). Gravity (arm, tool, handle) is compensated by body ``gravcomp``, i.e. exactly,
  as the UR controller does with a configured payload; in teach mode a Cartesian damping
  (``[sim] teach_damping_lin`` N·s/m, ``teach_damping_ang`` N·m·s/rad) plus the joints' own damping
  make it back-drivable and calm: a constant push ``F`` settles at a TCP speed of about ``F / D``.
- :class:`~hrc_cli.drivers.sim.ft_model.FtModel` (``ft_model.py``): the wrench in :class:`ArmState`,
  what the F/T sensor between handle and object reads, with a per-run bias and Gaussian noise
  (``[ft]``), zeroed at start, the handle's own weight removed, rotated to the base frame and moved
  to the grip point. It equals the operator's applied wrench within the noise, plus the handle's
  inertial force ``m_handle * a`` (0.1 kg by default: ≤ 0.05 N at 0.5 m/s²).
- :class:`~hrc_cli.drivers.sim.faults.FaultMonitor` (``faults.py``): the faults :meth:`healthy` reports.
- :func:`~hrc_cli.drivers.pacing.sleep_until`: the wall-clock pacing with ``realtime``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from hrc_cli.config import Profile, Settings, setting
from hrc_cli.drivers.base import (
    Arm,
    ArmState,
    RobotModel,
    RobotParams,
    SensorHealth,
    WrenchSample,
    WrenchSensor,
)
from hrc_cli.drivers.pacing import sleep_until
from hrc_cli.drivers.sim.faults import FaultMonitor
from hrc_cli.drivers.sim.ft_model import FtModel, FtParams
from hrc_cli.drivers.sim.kinematics import solve_ik
from hrc_cli.drivers.sim.model import JOINT_NAMES, SimModel, load_model
from hrc_cli.drivers.sim.person import NullOperator, OperatorModel
from hrc_cli.drivers.sim.servo import IMPEDANCE, SERVO, SPEED, STOP, TEACH, CartesianServo
from hrc_cli.errors import DeviceError, InputError


@dataclass(frozen=True)
class ControlParams(Settings, table="sim"):
    """``[sim]`` controller keys of ``SimArm``."""

    servo_omega: float = setting(200.0, unit="rad/s", min=1.0, max=1000.0,
                                 help="joint servo bandwidth (kp = M_ii w^2, kv = 2 zeta M_ii w)")
    servo_zeta: float = setting(1.0, min=0.1, max=5.0, help="joint servo damping ratio")
    ik_damping: float = setting(0.01, min=0.0, help="damped least-squares lambda of the pose-to-joint step")
    teach_damping_lin: float = setting(30.0, unit="N·s/m", min=0.0, help="Cartesian damping at the TCP in teach mode")
    teach_damping_ang: float = setting(3.0, unit="N·m·s/rad", min=0.0, help="rotational damping in teach mode")
    stop_decel_lin: float = setting(2.0, unit="m/s^2", min=0.01, help="deceleration of stop()")
    stop_decel_ang: float = setting(4.0, unit="rad/s^2", min=0.01, help="angular deceleration of stop()")
    max_joint_speed: float = setting(3.2, unit="rad/s", min=0.1, help="above this the driver reports a fault (UR5e: 180 deg/s)")
    reset_on_episode: bool = setting(True, help="begin_episode() puts the arm back at the task's home pose")
    impedance_stiffness: tuple[float, ...] = setting((1000.0, 1000.0, 1000.0, 50.0, 50.0, 50.0), unit="N/m, N·m/rad",
                                                     min=0.0, help="SimArm.impedance() default stiffness")
    impedance_damping: tuple[float, ...] = setting((200.0, 200.0, 200.0, 8.0, 8.0, 8.0), unit="N·s/m, N·m·s/rad",
                                                   min=0.0, help="SimArm.impedance() default damping")


class SimArm(Arm):
    """The simulated UR5e-like arm with its task tool, F/T sensor and (optionally) an operator."""

    name = "sim"
    #: ControlLoop freezes the heap for the garbage collector during a run (see ``ControlLoop.run``)
    freeze_heap = True

    def __init__(
        self,
        sim_model: SimModel,
        *,
        period: float,
        seed: int = 0,
        realtime: bool = False,
        operator: OperatorModel | None = None,
        ft: FtParams | None = None,
        control: ControlParams | None = None,
        payload_gravity: bool = False,
        view: bool = False,
    ) -> None:
        dt = float(sim_model.model.opt.timestep)
        n_sub = round(period / dt)
        if n_sub < 1 or abs(n_sub * dt - period) > 1e-9:
            raise InputError(
                f"control period {period * 1e3:.4g} ms is not an integer number of {dt * 1e3:.4g} ms physics steps",
                hint="choose [sim] timestep dividing 1 / [robot] control_rate_hz",
            )
        self.sm = sim_model
        self.model = sim_model.model
        self._period = n_sub * dt
        self.n_sub = n_sub
        self.seed = int(seed)
        self.realtime = bool(realtime)
        self.operator: OperatorModel = operator if operator is not None else NullOperator()
        self.ft = ft or FtParams()
        self.ctl = c = control or ControlParams()
        self.data: mujoco.MjData | None = None
        self.task = sim_model.task
        self.tcp_site = sim_model.site[sim_model.task.tcp]
        self.handle_site = sim_model.site["handle"]
        self.ft_site = sim_model.site["ft"]
        self.handle_body = sim_model.handle_body
        self.handle_mass = float(self.model.body_mass[self.handle_body])
        # the parts (docstring above); their per-period methods are bound once here
        self.servo = CartesianServo(
            sim_model, period=self._period, n_sub=n_sub, servo_omega=c.servo_omega, servo_zeta=c.servo_zeta,
            ik_damping=c.ik_damping, teach_damping_lin=c.teach_damping_lin, teach_damping_ang=c.teach_damping_ang,
            stop_decel_lin=c.stop_decel_lin, stop_decel_ang=c.stop_decel_ang,
            impedance_stiffness=c.impedance_stiffness, impedance_damping=c.impedance_damping,
        )
        self.ft_model = FtModel(sim_model, self.ft, seed=self.seed, raw=payload_gravity)
        self.faults = FaultMonitor(self.model, period=self._period, max_joint_speed=c.max_joint_speed)
        self._control = self.servo.control
        self._set_target = self.servo.set_target
        self._set_gains = self.servo.set_gains
        self._tcp_quat = self.servo.tcp_quat
        self._measure = self.ft_model.measure
        self._check = self.faults.check
        self._wrench = self.ft_model.wrench  # the same array: the model writes each reading into it
        self._mode = STOP
        self._fault: str | None = None
        self._applied = np.zeros(6)
        self._step = 0
        self._state: ArmState | None = None
        self._state_step = -1
        self._hquat4 = np.zeros(4)
        self._hvel6 = np.zeros(6)
        self._xfrc_h = np.zeros(6)
        self._hpos = np.zeros(3)
        self._hmat = np.zeros(9)
        self._tpos = np.zeros(3)  # persistent view of the TCP site's position (set in start)
        self._ctrl = np.zeros(0)  # persistent view of d.ctrl (set in start)
        self._vel6 = np.zeros(6)
        self._op_seen: object = None
        self._op_fast: Any = None
        self._op_turns = True
        self._op_null = True
        self._wall0 = 0.0
        self._t0 = 0.0
        self._lag = 0.0
        self._ik_seed: np.ndarray | None = None
        self._ik_data: mujoco.MjData | None = None
        self._view_on = bool(view)  # --view: MuJoCo's passive viewer, opened by start() (viewer.py)
        self._view: Any = None

    # --- construction ---------------------------------------------------------------------------

    @classmethod
    def from_profile(
        cls,
        profile: Profile,
        *,
        seed: int = 0,
        task: str | None = None,
        realtime: bool = False,
        operator: OperatorModel | None = None,
        payload_gravity: bool | None = None,
        view: bool = False,
    ) -> SimArm:
        """Build from ``[robot] control_rate_hz``, ``[sim]``, ``[ft]`` and ``[task]``.

        ``payload_gravity`` (default: whether the profile has a ``[payload]`` table): the F/T reading
        keeps the handle's gravity, as a real sensor does, for ``hrc devices calibrate --payload`` and
        the loop's payload compensation (see :meth:`FtModel.measure`). ``view``: open MuJoCo's passive viewer
        when the arm starts (``--view``, :mod:`hrc_cli.drivers.sim.viewer`).

        Without ``operator``, one is built by ``hrc_cli.drivers.sim.operator.operator_from_profile``
        when that module exists, else nobody holds the handle.
        """
        rate = RobotParams.from_profile(profile).control_rate_hz
        sm = load_model(profile, task)
        if operator is None:
            try:
                from hrc_cli.drivers.sim import operator as op_module
            except ImportError:
                op_module = None
            if op_module is not None and hasattr(op_module, "operator_from_profile"):
                operator = op_module.operator_from_profile(profile, seed=seed, task=sm.task.name)
        return cls(
            sm,
            period=1.0 / rate,
            seed=seed,
            realtime=realtime,
            operator=operator,
            ft=FtParams.from_profile(profile),
            control=ControlParams.from_profile(profile),
            payload_gravity=bool(profile.section("payload").data) if payload_gravity is None else payload_gravity,
            view=view,
        )

    # --- Arm interface --------------------------------------------------------------------------

    @property
    def period(self) -> float:
        return self._period

    @property
    def started(self) -> bool:
        return self.data is not None

    def start(self) -> None:
        """Build the data at the home configuration, draw the F/T bias, zero the sensor, hold."""
        m = self.model
        self.data = mujoco.MjData(m)
        d = self.data
        d.qpos[:] = self.sm.home_q
        mujoco.mj_forward(m, d)
        self._xfrc_h = d.xfrc_applied[self.handle_body]
        self._hpos = d.site_xpos[self.handle_site]
        self._hmat = d.site_xmat[self.handle_site]
        self._tpos = d.site_xpos[self.tcp_site]
        self._ctrl = d.ctrl  # persistent view (the servo ramp writes it every substep)
        self._step = 0
        self._state = None
        self.servo.start(d)
        self.ft_model.start(d)
        self._hold_here()
        mujoco.mj_step1(m, d)
        self._measure(d)
        if self._view_on:  # before the clock starts: opening the window takes a while
            from hrc_cli.drivers.sim.viewer import PassiveView

            if self._view is not None:  # started again: the window follows the new data
                self._view.close()
            self._view = PassiveView(m, d)
        self._t0 = float(d.time)
        self._wall0 = time.perf_counter()

    def state(self) -> ArmState:
        """The latest sample (cached within a period: calling it twice costs nothing)."""
        d = self.data
        if d is None:
            d = self._need()  # raises
        step = self._step
        if self._state_step == step and self._state is not None:
            return self._state
        v6 = self._vel6
        mujoco.mj_objectVelocity(self.model, d, _SITE, self.tcp_site, v6, 0)
        w, x, y, z = self._tcp_quat(step)
        wx, wy, wz, vx, vy, vz = v6.tolist()
        # positional (t, pos, quat, lin_vel, ang_vel, wrench): keywords cost a parse per period
        st = ArmState(d.time, self._tpos.copy(), np.array((x, y, z, w)), np.array((vx, vy, vz)), np.array((wx, wy, wz)),
                      self._wrench.copy())
        self._state, self._state_step = st, step
        return st

    def teach_mode(self, enabled: bool) -> None:
        self._need()
        if enabled:
            self._mode = TEACH
            self._set_gains(False)
        else:
            self._hold_here()

    def servo_pose(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Servo to the pose (its velocity, the change since the last command, is fed forward)."""
        d = self._need()
        self._set_target(d.time, pos, quat, self._mode == SERVO)
        if self._mode != SERVO:
            self._mode = SERVO
            self._set_gains(True)

    def speed(self, lin_vel: np.ndarray, ang_vel: np.ndarray) -> None:
        self._need()
        lin = np.asarray(lin_vel, dtype=float).reshape(3)
        ang = np.asarray(ang_vel, dtype=float).reshape(3)
        if not (np.all(np.isfinite(lin)) and np.all(np.isfinite(ang))):
            raise InputError("speed: the commanded twist must be finite")
        if self._mode not in (SPEED,):
            self._hold_here()
        self._mode = SPEED
        self.servo.set_twist(lin, ang)

    def impedance(
        self,
        pos: np.ndarray,
        quat: np.ndarray,
        stiffness: np.ndarray | None = None,
        damping: np.ndarray | None = None,
    ) -> None:
        """Sim extra (not in :class:`Arm`): Cartesian impedance about the pose, at the TCP.

        ``w = K e - D v`` with ``e = [p* - p; rotvec(q* conj(q))]`` and the TCP twist ``v``, applied
        as joint torques ``J^T w`` (gravity compensated, joint servo off), like a torque-controlled
        arm (the Panda of seeds 001/002). ``stiffness``/``damping``: 6 values (N/m ×3, N·m/rad ×3;
        N·s/m ×3, N·m·s/rad ×3), or None to keep the current ones (``[sim] impedance_stiffness``,
        ``impedance_damping`` at first). A static push ``F`` deflects the TCP by ``F / K``.
        """
        d = self._need()
        self._set_target(d.time, pos, quat, self._mode == IMPEDANCE)
        self.servo.set_impedance(stiffness, damping)
        if self._mode != IMPEDANCE:
            self._mode = IMPEDANCE
            self._set_gains(False)

    def wait_period(self) -> None:
        m, d = self.model, self._need()
        if self._fault is not None:
            # Physics diverged or a fault latched: keep time going so the loop sees the fault
            # through healthy(), but never step a broken state.
            d.time += self._period
            self._step += 1
            return
        ramp = self._control(d, self._mode, self._step)  # the substeps' targets when they ramp, else None
        self._push_operator()  # once per period, held over its substeps
        mujoco.mj_step2(m, d)
        for k in range(1, self.n_sub):
            mujoco.mj_step1(m, d)
            if ramp is not None:
                self._ctrl[:] = ramp[k]
            mujoco.mj_step2(m, d)
        if self._fault is None:
            self._applied[:] = self._xfrc_h
        mujoco.mj_step1(m, d)
        self._step += 1
        self._measure(d)
        fault = self._check(d)
        if fault is not None:
            self._fault = fault
        if self._view is not None:
            self._view.sync()
        if self.realtime:
            self._pace()

    def _push_operator(self) -> None:
        """The operator's wrench at the handle, from the kinematics at the start of the period, into
        ``xfrc_applied``; a failing or non-finite operator is a fault (zero wrench), never a crash."""
        op = self.operator
        if op is not self._op_seen:  # a new person at the handle (or nobody): nothing of the last one stays
            self._op_seen = op
            self._op_fast = _fast_wrench(op)
            self._op_turns = self._op_fast is None or getattr(op, "uses_orientation", True)
            self._op_null = isinstance(op, NullOperator)
            self._xfrc_h[:] = 0.0
        if self._op_null:
            return
        m, d = self.model, self.data
        fast = self._op_fast
        turns = self._op_turns  # False: the operator ignores the handle's orientation (fast path only)
        xfrc, vel6, quat4 = self._xfrc_h, self._hvel6, self._hquat4
        if turns:
            mujoco.mju_mat2Quat(quat4, self._hmat)
        mujoco.mj_objectVelocity(m, d, _SITE, self.handle_site, vel6, 0)
        try:
            if fast is not None:  # the operator's float path: no arrays
                out = fast(d.time, self._hpos.tolist(), quat4.tolist() if turns else _ID_WXYZ, vel6.tolist())
                ok = math.isfinite(out[0] + out[1] + out[2] + out[3] + out[4] + out[5])
                xfrc[:] = out if ok else 0.0
            else:
                w, x, y, z = quat4.tolist()
                v = vel6.tolist()
                f, tau = op.wrench(d.time, self._hpos.copy(), np.array((x, y, z, w)), np.array(v[3:]), np.array(v[:3]))
                xfrc[:3] = f
                xfrc[3:] = tau
                a0, a1, a2, a3, a4, a5 = xfrc.tolist()
                ok = math.isfinite(a0 + a1 + a2 + a3 + a4 + a5)
                if not ok:
                    xfrc[:] = 0.0
            if not ok:
                self._fault = "operator model returned a non-finite wrench"
        except Exception as exc:  # any operator failure is a fault, not a crash
            xfrc[:] = 0.0
            self._fault = f"operator model failed: {type(exc).__name__}: {exc}"

    def stop(self) -> None:
        if self.data is None:
            return
        self._set_gains(True)
        if self._fault is not None:
            self._mode = STOP
            self.servo.set_twist(np.zeros(3), np.zeros(3))
            return
        self.servo.brake(self._step)
        self._mode = STOP

    def close(self) -> None:
        self.data = None
        if self._view is not None:
            self._view.close()
            self._view = None

    # --- optional hooks -------------------------------------------------------------------------

    def begin_episode(self, index: int) -> None:
        """Reset the operator for repetition ``index``; with ``[sim] reset_on_episode`` go home too."""
        if self.data is not None and self.ctl.reset_on_episode:
            self.reset_to_home()
        self.operator.reset(int(index))

    def ground_truth(self) -> dict[str, np.ndarray | float]:
        d = self._need()
        out: dict[str, np.ndarray | float] = dict(self.operator.ground_truth(float(d.time)))
        out["applied_wrench"] = self._applied.copy()
        return out

    def robot_model(self) -> RobotModel:
        """The URDF of this model's arm and tool, its fixed frames and its joint transforms (``urdf.py``)."""
        from hrc_cli.drivers.sim import urdf

        return RobotModel(joint_names=JOINT_NAMES, urdf=urdf.urdf(self.task), static=tuple(urdf.static_transforms(self.task)),
                          links=urdf.joint_transforms)

    def joints(self) -> tuple[list[float], list[float]]:
        d = self._need()
        return d.qpos[:6].tolist(), d.qvel[:6].tolist()

    def healthy(self, now: float | None = None) -> str | None:
        if self.data is None:
            return "simulation not started"
        if self._fault is not None:
            return self._fault
        if self.realtime and self._lag > 0.05:
            return f"simulation {self._lag * 1e3:.0f} ms behind real time"
        return None

    def reachable(self, pos: np.ndarray, quat: np.ndarray) -> bool:
        """Damped least-squares IK of the TCP site to the pose within the joint ranges
        (:func:`~hrc_cli.drivers.sim.kinematics.solve_ik`), seeded with the last reachable answer
        (else the current or home joints), so a path asked in order converges in a few iterations."""
        seed = self._ik_seed
        if seed is None:
            seed = self.data.qpos.copy() if self.data is not None else np.asarray(self.sm.home_q, dtype=float)
        if self._ik_data is None:
            self._ik_data = mujoco.MjData(self.model)  # scratch: the simulation's own data is never touched
        q, err = solve_ik(self.model, self.tcp_site, np.asarray(pos, dtype=float), np.asarray(quat, dtype=float), seed,
                          tol=1e-10, data=self._ik_data)
        if err < _REACH_TOL:
            self._ik_seed = q
            return True
        return False

    # --- sim-only extras ------------------------------------------------------------------------

    @property
    def mode(self) -> str:
        return self._mode

    def reset_to_home(self) -> None:
        """Put the arm back at the home configuration at rest (time goes on).

        Teach mode stays on (the person takes the handle again); any other mode holds the home pose.
        """
        m, d = self.model, self._need()
        teaching = self._mode == TEACH
        d.qpos[:] = self.sm.home_q
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.xfrc_applied[:] = 0.0
        d.qfrc_applied[:] = 0.0
        d.ctrl[:] = d.qpos[: m.nu]  # the joint servo's target at rest: the old target would pull the arm back
        mujoco.mj_forward(m, d)
        self.servo.kinematics_changed()  # new kinematics within the same step
        self._hold_here()
        if teaching:
            self._mode = TEACH
            self._set_gains(False)
        self._step += 1
        self._measure(d)

    def zero_ft(self, samples: int | None = None) -> np.ndarray:
        """Zero the F/T sensor like a user: average ``samples`` readings now and subtract them.

        The expected reading of the unloaded handle (its weight at the current orientation) is
        kept, so the result is the bias estimate (sensor frame, force then torque).
        """
        return self.ft_model.zero(self._need(), samples)

    @property
    def ft_bias(self) -> np.ndarray:
        """The sensor's true bias of this run (sensor frame) — only the simulation knows it."""
        return self.ft_model.bias.copy()

    @property
    def _raw(self) -> bool:
        """Whether the F/T reading keeps the handle's gravity (``payload_gravity``)."""
        return self.ft_model.raw

    def wrench_sensor(self) -> SimWrenchSensor:
        """The handle's F/T sensor seen as a :class:`WrenchSensor` (what a real driver would hand out)."""
        return SimWrenchSensor(self)

    def info(self) -> dict[str, Any]:
        """Model facts for reports: task, TCP site, timestep, substeps, gains."""
        return {
            "task": self.task.name,
            "tcp": self.task.tcp,
            "timestep": float(self.model.opt.timestep),
            "substeps": self.n_sub,
            "kp": self.servo.kp.tolist(),
            "kv": self.servo.kv.tolist(),
        }

    # --- internals ------------------------------------------------------------------------------

    def _need(self) -> mujoco.MjData:
        if self.data is None:
            raise DeviceError("the simulated arm is not started", hint="call start() or use it as a context manager")
        return self.data

    def _hold_here(self) -> None:
        """Servo mode, holding the TCP's current pose at rest."""
        self._need()
        self.servo.hold(self._step)
        self._mode = SERVO
        self._set_gains(True)

    def _pace(self) -> None:
        """Hold the period to the wall clock; a lag over 50 ms is reported by :meth:`healthy`."""
        d = self._need()
        self._lag = max(0.0, sleep_until(self._wall0 + (float(d.time) - self._t0)))


class SimWrenchSensor(WrenchSensor):
    """The simulated F/T sensor as a :class:`WrenchSensor`: one sample per control period.

    It reads the arm's measured wrench (bias removed, base frame, at the grip); ``zero`` re-zeroes
    the simulated sensor like a user would (whatever the person applies right now is zeroed out).
    """

    def __init__(self, arm: SimArm) -> None:
        self.arm = arm
        self._health = SensorHealth()

    def start(self) -> None:
        if not self.arm.started:
            self.arm.start()
        self._health.connected = True

    def latest(self) -> WrenchSample | None:
        if not self.arm.started:
            return None
        s = self.arm.state()
        h = self._health
        h.samples = self.arm._step + 1
        h.last_t = s.t
        return WrenchSample(t=s.t, wrench=s.wrench, seq=self.arm._step)

    def zero(self, duration_s: float = 0.2) -> np.ndarray:
        n = max(1, round(duration_s / self.arm.period))
        return self.arm.zero_ft(n)

    @property
    def health(self) -> SensorHealth:
        self._health.error = self.arm.healthy()
        return self._health

    def close(self) -> None:
        self._health.connected = False


_ID_WXYZ = [1.0, 0.0, 0.0, 0.0]
_SITE = int(mujoco.mjtObj.mjOBJ_SITE)
_REACH_TOL = 1e-4  # m / rad, pose error of a converged IK (reachable)


def _fast_wrench(op: object) -> Any:
    """The operator's ``wrench_fast(t, pos, quat_wxyz, vel6) -> 6 floats`` when it is the same model as
    its ``wrench`` (defined by the same class: a subclass that overrides only ``wrench`` keeps it), else None."""
    fast = getattr(op, "wrench_fast", None)
    if fast is None:
        return None
    for cls in type(op).__mro__:
        if "wrench" in cls.__dict__ or "wrench_fast" in cls.__dict__:
            return fast if "wrench" in cls.__dict__ and "wrench_fast" in cls.__dict__ else None
    return None
