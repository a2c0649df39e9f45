"""The common control loop on a fake arm: watchdog, limits, Ctrl+C, hooks, admittance, clamping."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_cli.control.admittance import Admittance
from hrc_cli.control.loop import ControlLoop, Reference, TrajectoryReference, min_jerk_move
from hrc_cli.control.safety import CommandLimiter, SafetyLimits
from hrc_cli.drivers.base import Arm, ArmState
from hrc_cli.io.recording import RecordingWriter, read_recording
from hrc_cli.motion.trajectory import Trajectory

DOWN = np.array([1.0, 0.0, 0.0, 0.0])


class FakeArm(Arm):
    """A kinematic arm: servo_pose is reached in one period; the wrench is scripted; faults injectable."""

    name = "fake"

    def __init__(self, period: float = 0.002, wrench=None) -> None:
        self._period = period
        self.t = 0.0
        self.pos = np.array([0.4, 0.0, 0.3])
        self.quat = DOWN.copy()
        self.cmd: tuple[np.ndarray, np.ndarray] | None = None
        self.wrench_fn = wrench or (lambda t, k: np.r_[0.01 * np.sin(k), 0.02 * np.cos(k), 0.0, 0.0, 0.0, 0.0])
        self.freeze_after: int | None = None
        self.interrupt_after: int | None = None
        self.k = 0
        self.stops = 0
        self.teach: bool | None = None
        self.commands: list[np.ndarray] = []
        self.max_step: float | None = None  # m per period the arm can move (None: reaches any command)

    @property
    def period(self) -> float:
        return self._period

    def start(self) -> None:
        pass

    def state(self) -> ArmState:
        return ArmState(self.t, self.pos.copy(), self.quat.copy(), np.zeros(3), np.zeros(3),
                        np.asarray(self.wrench_fn(self.t, self.k), dtype=float))

    def teach_mode(self, enabled: bool) -> None:
        self.teach = enabled

    def servo_pose(self, pos, quat) -> None:
        self.cmd = (np.asarray(pos, float), np.asarray(quat, float))
        self.commands.append(np.asarray(pos, float).copy())

    def speed(self, lin_vel, ang_vel) -> None:
        raise NotImplementedError

    def wait_period(self) -> None:
        self.k += 1
        if self.interrupt_after is not None and self.k >= self.interrupt_after:
            raise KeyboardInterrupt
        if self.freeze_after is not None and self.k >= self.freeze_after:
            return  # stale: time and state stop updating
        self.t += self._period
        if self.cmd is not None:
            step = self.cmd[0] - self.pos
            n = float(np.linalg.norm(step))
            if self.max_step is not None and n > self.max_step:
                step *= self.max_step / n
            self.pos, self.quat = self.pos + step, self.cmd[1].copy()

    def stop(self) -> None:
        self.stops += 1

    def close(self) -> None:
        pass


class Line:
    """A reference source moving along +x at 0.1 m/s on its own clock (scaled by nu)."""

    def __init__(self, start: np.ndarray, duration: float = 1.0) -> None:
        self.start, self.u, self.duration = start, 0.0, duration

    def next(self, dt: float, nu: float) -> Reference:
        self.u = min(self.u + nu * dt, self.duration)
        pos = self.start + np.array([0.1 * self.u, 0.0, 0.0])
        return Reference(pos, DOWN, np.array([0.1 * nu, 0.0, 0.0]), np.zeros(3), self.u / self.duration,
                         self.u >= self.duration)


LIMITS = SafetyLimits(stale_periods=3)


def test_servo_run_tracks_and_reports_statistics():
    arm = FakeArm()
    loop = ControlLoop(arm, SafetyLimits(max_tcp_accel=100.0), mode="servo")  # Line starts at full speed
    res = loop.run(Line(arm.pos.copy()), settle=0.1)
    assert res.finished and res.stop_reason is None and not res.interrupted
    assert res.samples == pytest.approx(1.1 / 0.002, abs=3)
    assert arm.teach is False
    # the error is measured against the reference commanded one period earlier, which the fake reaches
    assert res.tracking()["max_m"] < 1e-12 and len(res.errors) == res.samples - 1
    st = res.step_stats()
    assert 0 < st["p50_us"] <= st["p99_us"] <= st["max_us"]
    np.testing.assert_allclose(res.final_pos, [0.5, 0.0, 0.3], atol=1e-9)


def test_watchdog_stops_on_stale_state_within_three_periods():
    arm = FakeArm()
    arm.freeze_after = 100
    res = ControlLoop(arm, LIMITS, mode="servo").run(Line(arm.pos.copy(), 5.0))
    assert res.stop_reason is not None and "stale state" in res.stop_reason
    # samples 0..99 are fresh; sample 100 is the first repeat; stopped before using the 3rd repeat
    assert 100 < res.samples <= 100 + 3
    assert arm.stops == 1


def test_watchdog_stops_on_a_frozen_wrench_and_on_nan():
    arm = FakeArm(wrench=lambda t, k: np.r_[1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    res = ControlLoop(arm, LIMITS, mode="servo").run(Line(arm.pos.copy(), 5.0))
    assert "stale wrench" in res.stop_reason and res.samples <= 3 and arm.stops == 1
    arm = FakeArm(wrench=lambda t, k: np.r_[np.nan if k == 20 else 0.01 * k, 0.0, 0.0, 0.0, 0.0, 0.0])
    res = ControlLoop(arm, LIMITS, mode="servo").run(Line(arm.pos.copy(), 5.0))
    assert "NaN" in res.stop_reason and res.samples == 20


def test_force_limit_stops_the_arm_and_keeps_the_recording(tmp_path):
    arm = FakeArm(wrench=lambda t, k: np.r_[0.01 * k + (100.0 if k >= 50 else 0.0), 0.0, 0.0, 0.0, 0.0, 0.0])
    path = tmp_path / "f.mcap"
    with RecordingWriter(path) as rec:
        res = ControlLoop(arm, LIMITS, mode="servo", recorder=rec).run(Line(arm.pos.copy(), 5.0))
    assert "force limit" in res.stop_reason and res.samples == 50 and arm.stops == 1
    recd = read_recording(path)
    assert not recd.recovered and len(recd.stream("/tcp/pose")) == 50


def test_torque_and_tracking_limits():
    arm = FakeArm(wrench=lambda t, k: np.r_[0.01 * k, 0.0, 0.0, 0.0, 0.0, 20.0 if k >= 5 else 0.0])
    res = ControlLoop(arm, LIMITS, mode="servo").run(Line(arm.pos.copy(), 5.0))
    assert "torque limit" in res.stop_reason

    class Jump(Line):
        def next(self, dt, nu):
            r = super().next(dt, nu)
            if self.u > 0.1:
                r.pos = r.pos + np.array([0.0, 0.2, 0.0])
            return r

    arm = FakeArm()
    arm.max_step = 0.001  # a slow arm that cannot follow the jump
    loose = SafetyLimits(max_tcp_speed=100.0, max_tcp_accel=1e6, max_tracking_error=0.05)
    res = ControlLoop(arm, loose, mode="servo").run(Jump(arm.pos.copy(), 5.0))
    assert "tracking error" in res.stop_reason and arm.stops == 1


def test_ctrl_c_stops_the_arm_and_keeps_the_file(tmp_path):
    arm = FakeArm()
    arm.interrupt_after = 200
    path = tmp_path / "i.mcap"
    with RecordingWriter(path) as rec:
        res = ControlLoop(arm, LIMITS, mode="teach", recorder=rec).run(duration=10.0)
    assert res.interrupted and res.stop_reason is None and arm.stops == 1
    assert arm.teach is True and arm.commands == []  # teach mode commands nothing
    recd = read_recording(path)
    assert not recd.recovered and len(recd.stream("/tcp/wrench")) == 200
    assert "/reference/pose" not in recd.streams


def test_speed_scaling_hook_and_before_command_hook():
    arm = FakeArm()
    seen: list[float] = []

    def nu(ctx):
        return 0.0 if ctx.k < 100 else 1.0  # hold still for 100 periods, then go

    def shift(ctx):
        seen.append(ctx.nu)
        ctx.command_pos = ctx.command_pos + np.array([0.0, 0.0, 0.001])

    res = ControlLoop(arm, LIMITS, mode="servo", speed_scaling=nu, before_command=[shift]).run(Line(arm.pos.copy()), settle=0.0)
    assert res.finished
    assert res.samples == pytest.approx(100 + 500, abs=2)
    assert seen[:100] == [0.0] * 100
    assert arm.commands[99][0] == pytest.approx(0.4) and arm.commands[99][2] == pytest.approx(0.301, abs=1e-6)


def test_command_limiter_clamps_speed_and_acceleration():
    lim = SafetyLimits(max_tcp_speed=0.5, max_tcp_accel=2.0, max_tcp_ang_speed=1.0)
    c = CommandLimiter(lim, 0.002)
    c.reset(np.zeros(3), DOWN)
    p_prev = np.zeros(3)
    speeds = []
    for _ in range(500):
        p, q = c(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        speeds.append(np.linalg.norm(p - p_prev) / 0.002)
        p_prev = p
    speeds = np.array(speeds)
    assert speeds.max() <= 0.5 + 1e-9
    assert np.abs(np.diff(speeds)).max() / 0.002 <= 2.0 + 1e-6
    assert speeds.max() == pytest.approx(0.5)
    for _ in range(1500):
        p, q = c(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        assert p[0] <= 1.001  # braked in time: no overshoot beyond 1 mm
    np.testing.assert_allclose(p, [1.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(np.abs(q), [0.0, 0.0, 0.0, 1.0], atol=1e-9)  # turned at <= 1 rad/s
    # a smooth, feasible command passes unchanged
    c.reset(np.zeros(3), DOWN)
    t = np.arange(0.0, 3.0, 0.002)
    u = t / 3.0
    path = 0.3 * (10 * u**3 - 15 * u**4 + 6 * u**5)
    out = np.array([c(np.array([x, 0.0, 0.0]), DOWN)[0][0] for x in path])
    assert np.abs(out - path).max() < 1e-12


def test_admittance_settles_at_force_over_stiffness_and_takes_a_matrix():
    adm = Admittance(stiffness=1000.0, mass=4.0, deadband=0.0)
    for _ in range(5000):
        dx, _ = adm.step(0.002, np.array([20.0, 0.0, -10.0]), np.zeros(3))
    np.testing.assert_allclose(dx, [0.02, 0.0, -0.01], atol=1e-6)
    adm.set_stiffness(np.diag([200.0, 5000.0, 5000.0]))  # compliant along x only (e.g. a path tangent)
    adm.reset()
    for _ in range(5000):
        dx, _ = adm.step(0.002, np.array([10.0, 10.0, 0.0]), np.zeros(3))
    np.testing.assert_allclose(dx, [0.05, 0.002, 0.0], atol=1e-6)
    small = Admittance(stiffness=1000.0, deadband=1.0)
    for _ in range(100):
        dx, _ = small.step(0.002, np.array([0.5, 0.0, 0.0]), np.zeros(3))
    assert not dx.any()


def test_admittance_in_the_loop_yields_to_a_push():
    arm = FakeArm(wrench=lambda t, k: np.r_[0.0, 15.0 + 1e-3 * np.sin(k), 0.0, 0.0, 0.0, 0.0])
    loop = ControlLoop(arm, LIMITS, mode="servo", admittance=Admittance(stiffness=500.0, deadband=0.0))
    res = loop.run(Line(arm.pos.copy(), 2.0), settle=1.0)
    assert res.stop_reason is None
    assert arm.pos[1] == pytest.approx(15.0 / 500.0, rel=0.02)
    assert loop.stiffness == pytest.approx(500.0)


def test_trajectory_reference_and_min_jerk_move():
    move = min_jerk_move(np.zeros(3), DOWN, np.array([0.1, 0.0, 0.0]), DOWN, speed=0.1, dt=0.002)
    np.testing.assert_allclose(move.pos[0], np.zeros(3), atol=1e-15)
    np.testing.assert_allclose(move.pos[-1], [0.1, 0.0, 0.0], atol=1e-12)
    v = np.linalg.norm(np.diff(move.pos, axis=0), axis=1) / 0.002
    assert v.max() == pytest.approx(0.1, rel=0.02)  # peak 1.875 * distance / duration
    ref = TrajectoryReference(Trajectory(move.t, move.pos, move.quat))
    outs = [ref.next(0.002, 1.0) for _ in range(move.t.size + 5)]
    assert outs[-1].done and np.allclose(outs[-1].pos, [0.1, 0.0, 0.0])
    with pytest.raises(ValueError):
        ControlLoop(FakeArm(), LIMITS, mode="servo").run(None)


def test_an_exception_in_a_hook_stops_the_arm_and_propagates():
    arm = FakeArm()

    def broken(ctx):
        if ctx.k == 10:
            raise RuntimeError("hook bug")

    with pytest.raises(RuntimeError, match="hook bug"):
        ControlLoop(arm, LIMITS, mode="servo", after_step=[broken]).run(Line(arm.pos.copy()))
    assert arm.stops == 1


def test_wrench_staleness_is_time_based_for_sensors_slower_than_the_loop():
    """A 100 Hz sensor on a 500 Hz loop repeats each reading 5 periods: wrench_stale_s tolerates it,
    while the state's own staleness limit stays at stale_periods."""
    import numpy as np

    from hrc_cli.control.safety import SafetyLimits, Watchdog
    from hrc_cli.drivers.base import ArmState

    period = 0.002
    dog = Watchdog(SafetyLimits(stale_periods=3, wrench_stale_s=0.016), period)
    z3, q = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
    for k in range(40):
        w = np.full(6, 0.1 * (k // 5))  # a new reading every 5 periods
        assert dog.check(ArmState(k * period, z3, q, z3, z3, w), k) is None
    frozen = np.full(6, 0.5)
    reasons = [dog.check(ArmState((40 + k) * period, z3, q, z3, z3, frozen), 40 + k) for k in range(10)]
    first = next(i for i, r in enumerate(reasons) if r is not None)
    assert first == 8 and "stale wrench" in reasons[first]
    strict = Watchdog(SafetyLimits(stale_periods=3), period)
    out = [strict.check(ArmState(k * period, z3, q, z3, z3, np.full(6, 0.1 * (k // 5))), k) for k in range(6)]
    assert out[3] is not None and "stale wrench" in out[3]
