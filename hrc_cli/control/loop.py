"""The one control loop every driver runs (sim now, UR over RTDE later): read, check, refer, comply, clamp, command, record.

Per period::

    state = arm.state()                      # pose, twist, wrench at the handle (minus the payload, payload.py)
    stop if arm.healthy() or the watchdog says so (stale, NaN, |F| > max_force, tracking error)
    nu  = speed_scaling(ctx)                 # hook: 1.0, or nu_c + nu_h (seed 001 Eq. 4), or Eq. 9 of seed 000
    ref = reference.next(dt, nu)             # e.g. a DMP stepper (phase integrated, never closed form)
    before_command(ctx)                      # hook: set admittance stiffness K(s), change goal, switch DMP
    cmd = ref + admittance(F)                # optional compliance displacement (admittance.py)
    arm.servo_pose(clamp(cmd))               # speed / acceleration / angular speed limits
    record pose, twist, wrench, reference, /control/state, ground truth
    after_step(ctx)                          # hook: intention estimators, extra topics
    arm.wait_period()                        # the sim advances its physics here

It knows only :mod:`hrc_cli.drivers.base` types. Step time is measured from the state read to just
before ``wait_period`` (so the physics advance of the sim is excluded; recording is included).
The step time of the previous period goes to ``/control/timing`` only with ``record_timing=True``:
it is wall-clock time, and recordings are otherwise bit-identical for the same profile and seed.
Ctrl+C, SIGTERM and SIGHUP (under :func:`hrc_cli.signals.guard`) are polled once a period,
never raised inside a command or a recording write: the loop stops the arm and ends the run
normally (``result.interrupted``), so the caller closes the recording and the file is kept; a
safety stop also ends the run normally with ``result.stop_reason``.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from hrc_cli import signals
from hrc_cli.control.admittance import Admittance
from hrc_cli.control.payload import Payload
from hrc_cli.control.safety import CommandFault, CommandLimiter, SafetyLimits, Watchdog
from hrc_cli.drivers.base import Arm, ArmState
from hrc_cli.drivers.pacing import sleep_until
from hrc_cli.errors import DeviceError
from hrc_cli.io.robot_topics import RobotTopics
from hrc_cli.motion import quaternion as qt
from hrc_cli.motion.trajectory import Trajectory

CONTROL_STATE_FIELDS = ("phase", "nu", "stiffness", "tracking_error")


@dataclass
class Reference:
    """One reference sample: pose (m, xyzw), twist (m/s, rad/s), phase, and whether the motion ended."""

    pos: np.ndarray
    quat: np.ndarray
    lin_vel: np.ndarray
    ang_vel: np.ndarray
    phase: float = float("nan")
    done: bool = False


class ReferenceSource(Protocol):
    """Anything that yields the next reference each period, its speed scaled by ``nu``."""

    def next(self, dt: float, nu: float) -> Reference: ...


class StepperReference:
    """A DMP stepper (``CartesianDMP.stepper(...)``) as a reference source: ``step(dt, nu)`` per period."""

    def __init__(self, stepper: Any) -> None:
        self.stepper = stepper

    def next(self, dt: float, nu: float) -> Reference:
        s = self.stepper.step(dt, nu)
        return Reference(
            np.asarray(s.pos, dtype=float), np.asarray(s.quat, dtype=float), np.asarray(s.lin_vel, dtype=float),
            np.asarray(s.ang_vel, dtype=float), float(s.phase), bool(s.done),
        )


class TrajectoryReference:
    """Plays a sampled trajectory on its own clock ``u += nu * dt`` (linear interpolation, held at the end)."""

    def __init__(self, traj: Trajectory) -> None:
        if len(traj) < 2:
            raise ValueError("a reference trajectory needs at least two samples")
        self.t = traj.t - traj.t[0]
        self.pos = traj.pos
        self.quat = qt.make_continuous(traj.orientations)
        self.vel = np.gradient(self.pos, self.t, axis=0)
        self.u = 0.0

    def next(self, dt: float, nu: float) -> Reference:
        self.u = min(self.u + nu * dt, float(self.t[-1]))
        i = int(min(np.searchsorted(self.t, self.u, side="right") - 1, self.t.size - 2))
        w = (self.u - self.t[i]) / max(self.t[i + 1] - self.t[i], 1e-12)
        pos = self.pos[i] + w * (self.pos[i + 1] - self.pos[i])
        q = qt.normalize(self.quat[i] + w * (self.quat[i + 1] - self.quat[i]))
        ang = qt.rotvec_between(self.quat[i], self.quat[i + 1]) / max(self.t[i + 1] - self.t[i], 1e-12)
        done = self.u >= self.t[-1]
        vel = np.zeros(3) if done else self.vel[i] * nu
        return Reference(pos, q, vel, np.zeros(3) if done else ang * nu, self.u / max(self.t[-1], 1e-12), done)


def min_jerk_move(
    start_pos: np.ndarray, start_quat: np.ndarray, goal_pos: np.ndarray, goal_quat: np.ndarray,
    *, speed: float = 0.1, min_duration: float = 0.5, dt: float = 0.002,
) -> Trajectory:
    """A minimum-jerk point-to-point move (position and orientation), e.g. to a skill's start pose."""
    dist = float(np.linalg.norm(np.asarray(goal_pos) - np.asarray(start_pos)))
    ang = float(qt.angle_between(start_quat, goal_quat))
    duration = max(min_duration, 1.875 * dist / max(speed, 1e-6), 1.875 * ang / 0.5)
    t = np.arange(0.0, duration + dt / 2, dt)
    u = t / duration
    s = u**3 * (10 - 15 * u + 6 * u**2)
    pos = np.asarray(start_pos) + s[:, None] * (np.asarray(goal_pos) - np.asarray(start_pos))
    rv = qt.rotvec_between(start_quat, goal_quat)
    quat = qt.mul(qt.exp(0.5 * s[:, None] * rv), np.broadcast_to(start_quat, (t.size, 4)))
    return Trajectory(t, pos, quat, meta={"kind": "min-jerk move"})


@dataclass
class StepContext:
    """What the hooks see (and may change) in one period."""

    loop: ControlLoop
    k: int
    state: ArmState
    ground_truth: dict[str, Any] | None = None
    reference: Reference | None = None
    nu: float = 1.0
    command_pos: np.ndarray | None = None
    command_quat: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> float:
        return float(self.state.t)


Hook = Callable[[StepContext], None]


@dataclass
class LoopResult:
    """One run of the loop: samples, times, why it ended, step-time and tracking statistics."""

    samples: int = 0
    t_start: float = float("nan")
    t_end: float = float("nan")
    wall_s: float = 0.0
    stop_reason: str | None = None
    interrupted: bool = False
    finished: bool = False
    step_ns: list[int] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)
    clamped: int = 0
    final_pos: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Arm time covered (s)."""
        return 0.0 if self.samples == 0 else float(self.t_end - self.t_start)

    @property
    def realtime_factor(self) -> float:
        return self.duration / self.wall_s if self.wall_s > 0 else float("nan")

    def step_stats(self) -> dict[str, float]:
        """Per-step time of the loop (µs): p50, p99, max (physics advance excluded)."""
        if not self.step_ns:
            return {"p50_us": float("nan"), "p99_us": float("nan"), "max_us": float("nan")}
        a = np.asarray(self.step_ns, dtype=float) / 1e3
        return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)), "max_us": float(a.max())}

    def tracking(self) -> dict[str, float]:
        """|measured - commanded| (m) over the run (the reference plus any admittance displacement): RMS and max (servo mode only)."""
        if not self.errors:
            return {"rms_m": float("nan"), "max_m": float("nan")}
        e = np.asarray(self.errors)
        return {"rms_m": float(np.sqrt(np.mean(e * e))), "max_m": float(e.max())}


class ControlLoop:
    """The control loop with hooks; ``run`` may be called several times (e.g. approach, then the skill).

    mode ``teach``: the arm is compliant, nothing is commanded, everything is recorded.
    mode ``servo``: the arm tracks ``reference`` (+ admittance displacement), clamped by ``[safety]``.
    """

    def __init__(
        self,
        arm: Arm,
        limits: SafetyLimits,
        *,
        mode: str = "servo",
        admittance: Admittance | None = None,
        recorder: Any | None = None,
        realtime: bool = False,
        speed_scaling: Callable[[StepContext], float] | None = None,
        before_command: list[Hook] | None = None,
        after_step: list[Hook] | None = None,
        record_ground_truth: bool = True,
        record_timing: bool = False,
        payload: Payload | None = None,
    ) -> None:
        if mode not in ("teach", "servo"):
            raise ValueError(f"mode must be 'teach' or 'servo', got {mode!r}")
        self.arm = arm
        self.limits = limits
        self.mode = mode
        self.admittance = admittance
        self.recorder = recorder
        self.realtime = realtime
        self.speed_scaling = speed_scaling
        self.before_command = list(before_command or [])
        self.after_step = list(after_step or [])
        self.record_ground_truth = record_ground_truth
        self.record_timing = record_timing
        self.payload = payload  # its gravity and the sensor bias are removed from every state's wrench
        self.period = float(arm.period)
        self.watchdog = Watchdog(limits, self.period)
        self.limiter = CommandLimiter(limits, self.period)
        self.periods = 0  # periods done on this loop (the watchdog's clock)
        self._started = False
        self._last_ref: Reference | None = None
        self._last_cmd: Any = None  # the last commanded position (reference + admittance displacement)
        self._last_step_us = 0.0
        self.stiffness = admittance.stiffness_scalar if admittance is not None else float("nan")
        self._frame_rec: Any = None  # the recorder the cached frame writers belong to
        self._frames: dict[tuple[bool, ...], Any] = {}
        self._topics_rec: Any = None  # the recorder _robot_topics writes to
        self._robot_topics: RobotTopics | None = None

    def _start(self) -> None:
        if self._started:
            return
        self.arm.teach_mode(self.mode == "teach")
        st = self.arm.state()
        self.limiter.reset(st.pos, st.quat)
        self._started = True

    def run(
        self,
        reference: ReferenceSource | None = None,
        *,
        duration: float | None = None,
        settle: float = 0.0,
        stop_when: Callable[[StepContext], bool] | None = None,
        progress: Callable[[float], None] | None = None,
    ) -> LoopResult:
        """Run until ``duration`` (s of arm time), the reference is done (+ ``settle`` s), ``stop_when``,
        a safety stop or Ctrl+C. ``progress(seconds_done)`` is called about every 0.1 s of arm time.

        For an arm whose ``freeze_heap`` attribute is true (the simulation), the heap that exists when
        the run starts is frozen for the garbage collector meanwhile (:func:`frozen_heap`): a full
        collection would otherwise walk the ~10^5 objects of the loaded libraries and the operator's
        tables, 40-100 ms on a busy 2-core host, i.e. a third of a 5 s teach at 20x. Real drivers
        keep the collector as it is (with ur_rtde's threads, a frozen heap delayed the closing
        ``stopScript`` in the fake-controller tests)."""
        freeze = bool(getattr(self.arm, "freeze_heap", False))
        with frozen_heap() if freeze else contextlib.nullcontext(), signals.deferred():
            return self._run(reference, duration=duration, settle=settle, stop_when=stop_when, progress=progress)

    def _run(
        self,
        reference: ReferenceSource | None,
        *,
        duration: float | None,
        settle: float,
        stop_when: Callable[[StepContext], bool] | None,
        progress: Callable[[float], None] | None,
    ) -> LoopResult:
        if self.mode == "servo" and reference is None:
            raise ValueError("servo mode needs a reference source")
        res = LoopResult()
        self._start()
        arm, rec, period = self.arm, self.recorder, self.period
        wall0 = time.perf_counter()
        next_progress = 0.1
        done_at: float | None = None
        try:
            while True:
                if signals.take() is not None:  # an ending signal arrived (during wait_period, mostly)
                    res.interrupted = True
                    break
                t0 = time.perf_counter_ns()
                state = arm.state()
                if self.payload is not None:
                    state = state._replace(wrench=self.payload.compensate(state.wrench, state.quat))
                t = float(state.t)
                reason = arm.healthy(None)
                if reason is None:  # the state as float lists, once: the watchdog's checks, tracking, recording
                    flat = (_flat(state.pos), _flat(state.quat), _flat(state.lin_vel), _flat(state.ang_vel),
                            _flat(state.wrench))
                    reason = self.watchdog.check_floats(t, *flat, self.periods)
                ctx = StepContext(self, self.periods, state)
                if res.samples == 0:
                    res.t_start = t
                if reason is None and self.mode == "servo" and self._last_cmd is not None:
                    lx, ly, lz = _flat(self._last_cmd)
                    sx, sy, sz = flat[0]
                    err = math.sqrt((lx - sx) ** 2 + (ly - sy) ** 2 + (lz - sz) ** 2)
                    res.errors.append(err)
                    ctx.extra["tracking_error"] = err
                    reason = self.watchdog.tracking(err)
                if reason is not None:
                    res.stop_reason = reason
                    break
                gt = arm.ground_truth() if self.record_ground_truth else None
                ctx.ground_truth = gt
                if reference is not None:
                    ctx.nu = float(self.speed_scaling(ctx)) if self.speed_scaling is not None else 1.0
                    ctx.reference = reference.next(period, ctx.nu)
                    ctx.command_pos, ctx.command_quat = ctx.reference.pos, ctx.reference.quat
                for hook in self.before_command:
                    hook(ctx)
                if self.mode == "servo":
                    try:
                        self._command(ctx)
                    except DeviceError as exc:  # a refused command ends the run like any fault; the arm says why
                        raise CommandFault(arm.healthy(None) or str(exc)) from None
                if rec is not None:
                    self._record(ctx, gt, flat)
                for hook in self.after_step:
                    hook(ctx)
                res.samples += 1
                res.t_end = t
                res.final_pos = state.pos
                self._last_ref = ctx.reference
                self._last_cmd = ctx.command_pos
                elapsed = t - res.t_start
                if progress is not None and elapsed >= next_progress:
                    progress(elapsed)
                    next_progress += 0.1
                if ctx.reference is not None and ctx.reference.done and done_at is None:
                    done_at = t
                    res.finished = True
                stop = (
                    (duration is not None and elapsed >= duration - 1e-9)
                    or (done_at is not None and t - done_at >= settle - 1e-9)
                    or (stop_when is not None and stop_when(ctx))
                )
                step = time.perf_counter_ns() - t0
                res.step_ns.append(step)
                self._last_step_us = step / 1e3
                if stop:
                    break
                arm.wait_period()
                self.periods += 1
                if self.realtime:
                    sleep_until(wall0 + (res.samples) * period)
        except KeyboardInterrupt:
            res.interrupted = True
        except CommandFault as exc:  # NaN / inf / absurd or refused command: the arm stops (finally)
            res.stop_reason = str(exc)
        except BaseException:
            _safe_stop(arm)  # any other failure (device error, a hook's bug): stop the arm, then re-raise
            raise
        finally:
            res.wall_s = time.perf_counter() - wall0
            res.clamped = self.limiter.clamped
            if res.stop_reason is not None or res.interrupted:
                _safe_stop(arm)
        return res

    def _command(self, ctx: StepContext) -> None:
        ref = ctx.reference
        assert ref is not None
        pos, quat = ctx.command_pos, ctx.command_quat
        assert pos is not None and quat is not None
        if self.admittance is not None:
            w = ctx.state.wrench
            dx, dr = self.admittance.step(self.period, w[:3], w[3:])
            pos = pos + dx
            if dr.any():
                quat = qt.mul(qt.exp(0.5 * dr), quat)
            self.stiffness = self.admittance.stiffness_scalar
        pos, quat = self.limiter(pos, quat)
        ctx.command_pos, ctx.command_quat = pos, quat
        self.arm.servo_pose(pos, quat)

    def _record(self, ctx: StepContext, gt: dict[str, Any] | None, flat: tuple[list[float], ...]) -> None:
        """This period's topics as one frame (``RecordingWriter.frame``: same bytes as one call per
        topic, in this order): pose, twist, wrench, reference, /control/state, [timing], ground truth.
        ``flat``: the state's pos, quat, lin_vel, ang_vel, wrench as float lists."""
        rec, s = self.recorder, ctx.state
        ref = ctx.reference
        pos, quat, lin, ang, wrench = flat
        groups = [pos + quat, lin + ang, wrench]
        if ref is not None:
            groups.append(_cat(ref.pos, ref.quat))
        groups.append((
            ref.phase if ref is not None else _NAN, ctx.nu, self.stiffness, ctx.extra.get("tracking_error", _NAN),
        ))
        if self.record_timing:  # wall-clock: makes the file differ from run to run, hence opt-in
            groups.append((self._last_step_us,))
        has_wrench = has_pose = has_intention = False
        if gt is not None:
            applied = gt.get("applied_wrench")  # what the physics applied (SimArm), else the operator's own
            if applied is not None:
                groups.append(_flat(applied))
                has_wrench = True
            elif "force" in gt:
                groups.append(_cat(gt["force"], gt.get("torque", _ZERO3)))
                has_wrench = True
            if "pos" in gt:
                groups.append(_cat(gt["pos"], gt.get("quat", qt.IDENTITY)))
                has_pose = True
            if "intention" in gt:
                groups.append((float(gt["intention"]), float(gt.get("progress", _NAN))))
                has_intention = True
        key = (ref is not None, self.record_timing, has_wrench, has_pose, has_intention)
        if rec is not self._frame_rec:
            self._frame_rec, self._frames = rec, {}
        frame = self._frames.get(key)
        if frame is None:
            frame = self._frames[key] = self._frame_writer(rec, key)
        if frame is None:  # a recorder without frames: one call per topic
            self._record_one_by_one(rec, float(s.t), key, groups)
        else:
            frame.write(float(s.t), groups)
        if rec is not self._topics_rec:  # /tf, /joint_states, the robot description (decimated)
            self._topics_rec, self._robot_topics = rec, RobotTopics.for_arm(rec, self.arm)
        if self._robot_topics is not None:
            self._robot_topics.publish(s, gt)

    @staticmethod
    def _frame_writer(rec: Any, key: tuple[bool, ...]) -> Any:
        make = getattr(rec, "frame", None)
        return None if make is None else make(_frame_topics(key))

    @staticmethod
    def _record_one_by_one(rec: Any, t: float, key: tuple[bool, ...], groups: list) -> None:
        for (topic, kind, *names), v in zip(_frame_topics(key), groups, strict=True):
            if kind == "pose":
                rec.pose(topic, t, v[:3], v[3:])
            elif kind == "scalars":
                rec.scalars(topic, t, dict(zip(names[0], v, strict=True)))
            else:
                getattr(rec, kind)(topic, t, v[:3], v[3:])


_NAN = float("nan")
_ZERO3 = (0.0, 0.0, 0.0)
_ND = np.ndarray


def _flat(a: Any) -> list[float]:
    return a.tolist() if type(a) is _ND else [float(x) for x in a]


def _cat(a: Any, b: Any) -> list[float]:
    return (a.tolist() if type(a) is _ND else [float(x) for x in a]) + (b.tolist() if type(b) is _ND else [float(x) for x in b])


def _frame_topics(key: tuple[bool, ...]) -> list[tuple]:
    """The topics ``ControlLoop._record`` writes for ``key`` = (reference, timing, operator wrench,
    intended pose, intention), in the order they are written."""
    has_ref, timing, has_wrench, has_pose, has_intention = key
    topics: list[tuple] = [("/tcp/pose", "pose"), ("/tcp/twist", "twist"), ("/tcp/wrench", "wrench")]
    if has_ref:
        topics.append(("/reference/pose", "pose"))
    topics.append(("/control/state", "scalars", CONTROL_STATE_FIELDS))
    if timing:
        topics.append(("/control/timing", "scalars", ("step_us",)))
    if has_wrench:
        topics.append(("/operator/wrench", "wrench"))
    if has_pose:
        topics.append(("/operator/intended_pose", "pose"))
    if has_intention:
        topics.append(("/operator/intention", "scalars", ("intention", "progress")))
    return topics


_FREEZES = 0  # nesting depth of frozen_heap (a loop run from another loop's hook)


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """``gc.freeze()`` for the duration (nestable), then ``gc.unfreeze()``: the objects alive at the start
    move to the collector's permanent generation, so the collections during the block only walk what
    the block allocates. Nothing is leaked: unfrozen objects go back to the oldest generation."""
    global _FREEZES
    if _FREEZES == 0:
        gc.freeze()
    _FREEZES += 1
    try:
        yield
    finally:
        _FREEZES -= 1
        if _FREEZES == 0:
            gc.unfreeze()


def _safe_stop(arm: Arm) -> None:
    with contextlib.suppress(Exception):  # the arm may already be gone (lost connection)
        arm.stop()
