"""SimArm: teach mode, servo tracking, F/T reading, stop/speed, faults, determinism (a few sim seconds each)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from hrc_cli.drivers import open_arm
from hrc_cli.drivers.base import Arm
from hrc_cli.drivers.sim import NullOperator, SimArm
from hrc_cli.drivers.sim.model import JOINT_NAMES
from hrc_cli.errors import DeviceError, InputError
from hrc_cli.io.profiles import load_profile


class ConstantWrench:
    """A test operator pushing with a fixed wrench (base frame) from ``t_on`` on."""

    def __init__(self, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), t_on: float = 0.0) -> None:
        self.force = np.asarray(force, dtype=float)
        self.torque = np.asarray(torque, dtype=float)
        self.t_on = t_on
        self.resets: list[int] = []

    def reset(self, episode: int) -> None:
        self.resets.append(episode)

    def wrench(self, t, pos, quat, lin_vel, ang_vel):
        if t < self.t_on:
            return np.zeros(3), np.zeros(3)
        return self.force, self.torque

    def ground_truth(self, t):
        return {"t_on": self.t_on}


class Broken(ConstantWrench):
    def __init__(self, value: float | None = None) -> None:
        super().__init__()
        self.value = value

    def wrench(self, t, pos, quat, lin_vel, ang_vel):
        if self.value is None:
            raise RuntimeError("person fell over")
        return np.full(3, self.value), np.zeros(3)


@pytest.fixture(scope="module")
def profile():
    return load_profile()


def _arm(profile, operator=None, task=None, seed=0) -> SimArm:
    arm = SimArm.from_profile(profile, task=task, seed=seed, operator=operator or NullOperator())
    arm.start()
    return arm


def _run(arm: Arm, seconds: float) -> None:
    for _ in range(round(seconds / arm.period)):
        arm.wait_period()


def test_is_an_arm_with_the_profile_rate(profile):
    arm = open_arm("sim", profile, seed=0, operator=NullOperator())
    assert isinstance(arm, SimArm) and isinstance(arm, Arm)
    assert arm.period == pytest.approx(0.002) and arm.n_sub == 2
    with pytest.raises(DeviceError):
        arm.state()
    arm.stop()  # safe before start
    with arm:
        s = arm.state()
        assert s.pos.shape == (3,) and s.quat.shape == (4,) and s.wrench.shape == (6,)
        assert s.t == 0.0
        arm.wait_period()
        assert arm.state().t == pytest.approx(0.002)
    arm.stop()  # and after close


def test_control_rate_must_divide_into_substeps(profile, tmp_path: Path):
    p = tmp_path / "rate.toml"
    p.write_text(f'extends = "{profile.path}"\n[robot]\ncontrol_rate_hz = 1000.0\n')
    arm = SimArm.from_profile(load_profile(p), operator=NullOperator())
    assert arm.period == pytest.approx(0.001) and arm.n_sub == 1
    p.write_text(f'extends = "{profile.path}"\n[robot]\ncontrol_rate_hz = 300.0\n')
    with pytest.raises(InputError, match="integer number"):
        SimArm.from_profile(load_profile(p), operator=NullOperator())


def test_teach_mode_holds_still_without_force(profile):
    arm = _arm(profile)
    arm.teach_mode(True)
    p0 = arm.state().pos
    _run(arm, 1.0)
    s = arm.state()
    assert np.linalg.norm(s.pos - p0) < 1e-5  # gravity compensated: no sag
    assert np.linalg.norm(s.lin_vel) < 1e-4
    assert arm.healthy() is None


@pytest.mark.parametrize("task", ["curtain-wall", "slots"])
def test_teach_mode_moves_with_a_push(profile, task):
    push = ConstantWrench(force=(0.0, 20.0, 0.0), t_on=0.1)
    arm = _arm(profile, push, task=task)
    arm.teach_mode(True)
    p0 = arm.state().pos
    _run(arm, 0.6)
    s = arm.state()
    dp = s.pos - p0
    assert dp[1] > 0.05  # moved several cm along the push
    assert abs(dp[0]) < 0.3 * dp[1] and abs(dp[2]) < 0.3 * dp[1]
    # back-drivable but damped: the speed approaches F / D at the TCP (D = 30 N·s/m), never runs away
    assert 0.3 < s.lin_vel[1] < 20.0 / 30.0 * 1.2
    # the sensor reads the push
    assert s.wrench[1] == pytest.approx(20.0, abs=0.3)
    assert arm.healthy() is None


def _min_jerk(p0, d, t, duration):
    u = min(max(t / duration, 0.0), 1.0)
    return p0 + (10 * u**3 - 15 * u**4 + 6 * u**5) * d


@pytest.mark.parametrize(("task", "delta"), [("curtain-wall", (0.0, 0.4, 0.15)), ("rod", (0.0, 0.0, 0.15)), ("slots", (0.2, 0.2, 0.0))])
def test_servo_tracks_a_min_jerk_line(profile, task, delta):
    arm = _arm(profile, task=task)
    s0 = arm.state()
    p0, q0 = s0.pos.copy(), s0.quat.copy()
    d = np.array(delta)
    duration = 1.5
    errors = []
    for k in range(round((duration + 0.2) / arm.period)):
        ref = _min_jerk(p0, d, k * arm.period, duration)
        s = arm.state()
        errors.append(np.linalg.norm(ref - s.pos))
        arm.servo_pose(ref, q0)
        arm.wait_period()
    rms = math.sqrt(float(np.mean(np.square(errors))))
    assert rms < 0.002  # the 2 mm; in practice ~0.2 mm
    assert np.linalg.norm(arm.state().pos - (p0 + d)) < 5e-4
    assert arm.healthy() is None


def _rz_times(angle: float, q: np.ndarray) -> np.ndarray:
    """``rz(angle) * q`` for xyzw quaternions (rotation about the base z axis)."""
    return _rot_times(np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]), q)


def _rot_times(r: np.ndarray, q: np.ndarray) -> np.ndarray:
    x1, y1, z1, w1 = r
    x2, y2, z2, w2 = q
    return np.array([
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    ])


def test_servo_follows_orientation(profile):
    arm = _arm(profile)
    s0 = arm.state()
    final = math.radians(20)
    errs = []
    for k in range(round(1.2 / arm.period)):
        u = min(k * arm.period / 1.0, 1.0)
        ref = _rz_times(final * (10 * u**3 - 15 * u**4 + 6 * u**5), s0.quat)
        arm.servo_pose(s0.pos, ref)
        arm.wait_period()
        s = arm.state()
        errs.append(2 * math.acos(min(1.0, abs(float(np.dot(s.quat, ref))))))
    s = arm.state()
    assert arm.healthy() is None
    assert max(errs) < math.radians(0.5)
    assert errs[-1] < math.radians(0.01)
    assert np.linalg.norm(s.pos - s0.pos) < 2e-4  # turned about the TCP (the handle)


def test_ft_reads_the_applied_wrench_within_noise(profile):
    force, torque = np.array([3.0, -12.0, 7.0]), np.array([0.4, -0.2, 0.3])
    op = ConstantWrench(force, torque, t_on=0.2)
    arm = _arm(profile, op, seed=5)
    # before contact: zeroed, the bias (drawn per run, ~2 N) is removed
    assert np.linalg.norm(arm.ft_bias[:3]) > 0.5
    # Torque is reported at the grip, 0.06 m from the sensor along base x: the force noise adds
    # r x noise there, so the torque sd is sqrt(0.002² + (0.06 · 0.05)²) about y and z.
    sd_t = np.array([0.002, math.hypot(0.002, 0.06 * 0.05), math.hypot(0.002, 0.06 * 0.05)])
    samples, applied = [], []
    for _ in range(round(1.2 / arm.period)):
        arm.wait_period()
        s = arm.state()
        if s.t < 0.15:
            assert np.all(np.abs(s.wrench[:3]) < 5 * 0.05) and np.all(np.abs(s.wrench[3:]) < 5 * sd_t)
        if s.t > 0.6:  # the stiff servo has settled against the push
            samples.append(s.wrench)
            applied.append(arm.ground_truth()["applied_wrench"])
    w, a = np.array(samples), np.array(applied)
    np.testing.assert_allclose(a, np.tile(np.concatenate([force, torque]), (len(a), 1)))
    err = w - a
    n = len(w)
    # mean within 4 standard errors of the noise (plus a tiny zeroing residual), spread ~ the noise sd
    assert np.all(np.abs(err[:, :3].mean(axis=0)) < 4 * 0.05 / math.sqrt(n) + 0.01)
    assert np.all(np.abs(err[:, 3:].mean(axis=0)) < 4 * sd_t / math.sqrt(n) + 1e-3)
    np.testing.assert_allclose(err[:, :3].std(axis=0), 0.05, rtol=0.25)
    np.testing.assert_allclose(err[:, 3:].std(axis=0), sd_t, rtol=0.25)
    assert "t_on" in arm.ground_truth()


def test_ft_handle_weight_is_compensated_at_any_orientation(profile):
    arm = _arm(profile, seed=2)
    s0 = arm.state()
    # -50° about x (at the curtain wall's home, seed 000's start, +50° would stretch the arm out of reach)
    tilt = np.array([math.sin(math.radians(-25)), 0.0, 0.0, math.cos(math.radians(-25))])
    for k in range(500):
        u = min(k / 400, 1.0)
        a = math.radians(-50) * (10 * u**3 - 15 * u**4 + 6 * u**5)
        arm.servo_pose(s0.pos, _rot_times(np.array([math.sin(a / 2), 0.0, 0.0, math.cos(a / 2)]), s0.quat))
        arm.wait_period()
    goal = _rot_times(tilt, s0.quat)
    assert arm.healthy() is None
    ws = []
    for _ in range(200):
        arm.servo_pose(s0.pos, goal)
        arm.wait_period()
        ws.append(arm.state().wrench)
    mean = np.mean(ws, axis=0)
    assert np.all(np.abs(mean[:3]) < 0.03)  # handle weight is 0.98 N: removed, not just zeroed at home
    assert np.all(np.abs(mean[3:]) < 2e-3)


def test_stop_decelerates_and_holds(profile):
    push = ConstantWrench(force=(0.0, 20.0, 0.0))
    arm = _arm(profile, push)
    arm.teach_mode(True)
    _run(arm, 0.4)
    v0 = np.linalg.norm(arm.state().lin_vel)
    assert v0 > 0.3
    arm.operator = NullOperator()
    arm.stop()
    assert arm.mode == "stop"
    _run(arm, v0 / 2.0 + 0.3)  # decel 2 m/s² in the profile
    s = arm.state()
    assert np.linalg.norm(s.lin_vel) < 1e-3
    p = s.pos
    _run(arm, 0.5)
    assert np.linalg.norm(arm.state().pos - p) < 1e-4
    assert arm.healthy() is None


def test_speed_mode_moves_at_the_commanded_twist(profile):
    arm = _arm(profile)
    arm.speed(np.array([0.0, 0.1, 0.05]), np.array([0.0, 0.0, 0.2]))
    _run(arm, 0.5)
    s = arm.state()
    np.testing.assert_allclose(s.lin_vel, [0.0, 0.1, 0.05], atol=3e-3)
    np.testing.assert_allclose(s.ang_vel, [0.0, 0.0, 0.2], atol=5e-3)


def test_rod_groove_walls_block_a_sideways_push(profile):
    push = ConstantWrench(force=(0.0, 20.0, 0.0))
    arm = _arm(profile, push, task="rod")
    arm.teach_mode(True)
    tool = arm.sm.site["tool"]
    y_start = float(arm.data.site_xpos[tool][1])
    _run(arm, 0.5)
    moved = float(arm.data.site_xpos[tool][1]) - y_start
    # the rod centre may only use its play (2 mm a side) plus contact softness; free, it would move ~0.3 m
    assert 0.0 < moved < 0.006
    assert arm.data.ncon > 0


def test_faults_are_reported_not_raised(profile):
    arm = _arm(profile, Broken(None))
    arm.wait_period()
    assert "operator model failed" in arm.healthy()
    t = arm.state().t
    arm.wait_period()  # time goes on, no exception
    assert arm.state().t > t
    arm.stop()
    arm = _arm(profile, Broken(float("nan")))
    arm.wait_period()
    assert arm.healthy() is not None
    arm.stop()
    arm.stop()
    arm.close()
    assert arm.healthy() == "simulation not started"


@pytest.mark.parametrize("limit", [3.2, 2.0])
def test_joint_speed_limit_is_a_fault(profile, tmp_path: Path, limit):
    """A 400 N push in teach mode drives a joint past ``[sim] max_joint_speed``: the fault names the
    joint, its speed above the limit and the profile's limit, and comes before any joint is faster
    than the limit by more than one period's acceleration."""
    p = tmp_path / "speed.toml"
    p.write_text(f'extends = "{profile.path}"\n[sim]\nmax_joint_speed = {limit}\n')
    arm = _arm(load_profile(p), ConstantWrench(force=(0.0, 400.0, 0.0)))
    arm.teach_mode(True)
    fastest = []
    for _ in range(2000):
        arm.wait_period()
        fastest.append(float(np.max(np.abs(arm.data.qvel[:6]))))
        if arm.healthy():
            break
    fault = arm.healthy()
    m = re.fullmatch(r"joint (\w+) speed (\d+\.\d+) rad/s exceeds (\d+\.\d+) rad/s", fault or "")
    assert m is not None, fault
    assert m.group(1) in JOINT_NAMES and float(m.group(3)) == pytest.approx(limit)
    assert float(m.group(2)) > limit and float(m.group(2)) == pytest.approx(fastest[-1], abs=0.006)
    assert max(fastest[:-1]) <= limit  # no period before the fault had a joint over the limit


def test_servo_rejects_a_bad_pose(profile):
    arm = _arm(profile)
    with pytest.raises(InputError):
        arm.servo_pose(np.array([0.5, float("nan"), 0.3]), np.array([1.0, 0, 0, 0]))
    with pytest.raises(InputError):
        arm.servo_pose(np.array([0.5, 0.0, 0.3]), np.zeros(4))


def _record(profile, seed, seconds=0.6):
    arm = SimArm.from_profile(profile, seed=seed)  # the profile's own operator
    arm.start()
    arm.begin_episode(0)
    arm.teach_mode(True)
    rows = []
    for _ in range(round(seconds / arm.period)):
        arm.wait_period()
        s = arm.state()
        rows.append(np.concatenate([[s.t], s.pos, s.quat, s.lin_vel, s.ang_vel, s.wrench, arm.ground_truth()["applied_wrench"]]))
    return np.array(rows)


def test_same_seed_is_bit_identical(profile):
    a = _record(profile, 7)
    b = _record(profile, 7)
    c = _record(profile, 8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, 14:20], c[:, 14:20])  # different noise and operator


def test_begin_episode_resets_operator_and_goes_home(profile):
    op = ConstantWrench(force=(0.0, 20.0, 0.0))
    arm = _arm(profile, op)
    home = arm.state().pos
    arm.teach_mode(True)
    _run(arm, 0.3)
    assert np.linalg.norm(arm.state().pos - home) > 0.02
    arm.begin_episode(3)
    assert op.resets == [3]
    assert np.linalg.norm(arm.state().pos - home) < 1e-9
    assert np.linalg.norm(arm.state().lin_vel) == 0.0
    assert arm.mode == "teach"  # the person takes the handle again
    arm.stop()
    _run(arm, 0.1)
    arm.begin_episode(4)
    assert arm.mode == "servo" and op.resets == [3, 4]


def test_the_first_reading_after_going_home_is_at_rest(profile):
    # The joint servo's old target (the pose before the reset) once stayed in d.ctrl, so the first
    # reading at home saw the arm accelerating back: |F| 6.8 N with nobody at the handle.
    arm = _arm(profile)
    p0, q0 = arm.state().pos.copy(), arm.state().quat.copy()
    for k in range(300):
        arm.servo_pose(p0 + np.array([0.0, 0.1, 0.05]) * (k / 300), q0)
        arm.wait_period()
    arm.begin_episode(1)
    first = np.linalg.norm(arm.state().wrench[:3])
    arm.wait_period()
    assert first < 0.5 and np.linalg.norm(arm.state().wrench[:3]) < 0.5  # noise 0.05 N per axis


def test_impedance_push_deflects_by_force_over_stiffness(profile):
    # Hooke: a 20 N push against 1000 N/m moves the tool ~20 mm (a MuJoCo mj_step1/2 loop measured 21.6 mm).
    push = ConstantWrench(force=(0.0, 0.0, -20.0), t_on=0.3)
    arm = _arm(profile, push)
    s0 = arm.state()
    k = np.array([1000.0, 1000.0, 1000.0, 50.0, 50.0, 50.0])
    for _ in range(round(0.3 / arm.period)):
        arm.impedance(s0.pos, s0.quat, stiffness=k)
        arm.wait_period()
    assert np.linalg.norm(arm.state().pos - s0.pos) < 1e-4  # holds its pose unloaded
    _run(arm, 1.5)
    s = arm.state()
    assert arm.mode == "impedance" and arm.healthy() is None
    dz = s.pos[2] - s0.pos[2]
    assert dz == pytest.approx(-0.020, rel=0.05)
    assert np.linalg.norm(s.pos[:2] - s0.pos[:2]) < 1e-3
    assert np.linalg.norm(s.lin_vel) < 3e-3  # settled
    # softer spring, twice the deflection
    arm.impedance(s0.pos, s0.quat, stiffness=np.array([500.0, 500.0, 500.0, 50.0, 50.0, 50.0]))
    _run(arm, 1.5)
    assert arm.state().pos[2] - s0.pos[2] == pytest.approx(-0.040, rel=0.05)
    with pytest.raises(InputError):
        arm.impedance(s0.pos, s0.quat, stiffness=np.full(6, -1.0))


@pytest.mark.parametrize("rate", [125.0, 1000.0])
def test_servo_tracks_at_other_control_rates(profile, tmp_path: Path, rate):
    p = tmp_path / "rate.toml"
    p.write_text(f'extends = "{profile.path}"\n[robot]\ncontrol_rate_hz = {rate}\n')
    arm = SimArm.from_profile(load_profile(p), operator=NullOperator())
    arm.start()
    s0 = arm.state()
    d = np.array([0.0, 0.4, 0.15])
    errors = []
    for k in range(round(1.7 / arm.period)):
        ref = _min_jerk(s0.pos, d, k * arm.period, 1.5)
        errors.append(np.linalg.norm(ref - arm.state().pos))
        arm.servo_pose(ref, s0.quat)
        arm.wait_period()
    assert math.sqrt(float(np.mean(np.square(errors)))) < 0.002
    assert arm.healthy() is None


def test_servo_is_stiff_against_a_push(profile):
    arm = _arm(profile, ConstantWrench(force=(0.0, 0.0, -20.0), t_on=0.1))
    p0 = arm.state().pos
    _run(arm, 1.0)
    # 20 N on the handle, 0.46 m from the flange: a position-controlled arm gives way < 1 mm
    assert np.linalg.norm(arm.state().pos - p0) < 0.001
    assert arm.state().wrench[2] == pytest.approx(-20.0, abs=0.3)


def test_wrench_sensor_view_and_rezero(profile):
    push = ConstantWrench(force=(0.0, 5.0, 0.0), t_on=0.05)
    arm = _arm(profile, push)
    sensor = arm.wrench_sensor()
    with sensor:
        first = sensor.latest()
        assert first is not None and first.wrench.shape == (6,)
        _run(arm, 0.3)
        sample = sensor.latest()
        assert sample.t == pytest.approx(0.3) and sample.seq > first.seq
        assert sample.wrench[1] == pytest.approx(5.0, abs=0.3)
        assert sensor.health.connected and sensor.health.error is None
        sensor.zero(0.1)  # a user zeroing while pushing: the push disappears from the reading
        arm.wait_period()
        assert abs(sensor.latest().wrench[1]) < 0.3
    assert not sensor.health.connected


def test_realtime_paces_to_the_wall_clock(profile):
    import time

    arm = SimArm.from_profile(profile, operator=NullOperator(), realtime=True)
    arm.start()
    t0 = time.perf_counter()
    _run(arm, 0.1)
    assert time.perf_counter() - t0 >= 0.099  # never faster than real time
    assert arm.state().t == pytest.approx(0.1)


def _servo_line(arm: SimArm, a: np.ndarray, b: np.ndarray, quat: np.ndarray, duration: float) -> None:
    for k in range(round((duration + 0.3) / arm.period)):
        arm.servo_pose(_min_jerk(a, b - a, k * arm.period, duration), quat)
        arm.wait_period()
        if arm.healthy():
            return


@pytest.mark.parametrize("offset", [0.0, 0.01])
def test_part_goes_into_a_slot_only_when_aligned(profile, offset):
    arm = _arm(profile, task="slots")
    s0 = arm.state()
    goal = arm.task.v("slots")[0] + np.array([offset, 0.0, 0.0])
    above = goal + np.array([0.0, 0.0, 0.06])
    _servo_line(arm, s0.pos, above, s0.quat, 1.0)
    _servo_line(arm, above, goal, s0.quat, 0.8)
    z = float(arm.data.site_xpos[arm.sm.site["tool"]][2])
    top = goal[2] + arm.task.f("slot_depth")
    if offset == 0.0:
        assert z == pytest.approx(goal[2], abs=1e-3)  # seated (4 mm play, 2 mm a side)
        assert arm.healthy() is None
    else:
        assert z > top - 2e-3  # blocked by the pocket wall, 1 cm off
        assert arm.data.ncon > 0
        assert "torque" in (arm.healthy() or "")  # pushing into a wall: a protective stop
