"""UrArm against the fake UR controller in a subprocess (wire level): state, servoL, teach mode, faults."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fakes.ur_fixture import CB3, ESERIES, start_fake, unused_loopback

from hrc_cli.control.loop import ControlLoop, TrajectoryReference, min_jerk_move
from hrc_cli.control.safety import SafetyLimits
from hrc_cli.drivers import open_arm
from hrc_cli.drivers.ur import UrArm
from hrc_cli.errors import DeviceError
from hrc_cli.io.profiles import load_profile
from hrc_cli.motion import quaternion as qt

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def profile(tmp_path: Path):
    """ur5e with watchdogs loose enough for a loaded 2-core CI host (the fake is Python)."""
    p = tmp_path / "ci.toml"
    p.write_text('extends = "ur5e"\n[safety]\nwatchdog_s = 1.0\nstale_periods = 60\n[ur]\nstale_after_s = 0.5\ncall_timeout_s = 0.5\nwatchdog_hz = 2.0\nrealtime_priority = 0\n')
    return load_profile(p)


def fake_args(*args: str, version: str = CB3):
    """Parametrize the ``fake`` fixture: command-line options of the fake controller."""
    return pytest.mark.parametrize("fake", [(args, version)], indirect=True, ids=[" ".join(args) or version])


@pytest.fixture
def fake(tmp_path: Path, request):
    args, version = getattr(request, "param", ((), CB3))
    f = start_fake(tmp_path, *args, version=version)
    yield f
    f.stop()


def test_state_rate_and_clean_close(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    assert isinstance(arm, UrArm)
    arm.start()
    try:
        assert arm.period == pytest.approx(1 / 125)  # CB3 controller version -> 125 Hz
        st = arm.state()
        np.testing.assert_allclose(st.pos, [0.4, -0.1, 0.3])
        np.testing.assert_allclose(abs(np.dot(st.quat, qt.from_rotvec(np.array([0.0, np.pi, 0.0])))), 1.0, atol=1e-12)
        assert arm.healthy() is None
        assert arm.robot_status()["robot_mode_name"] == "RUNNING"
        arm.servo_pose(st.pos + np.array([0.001, 0, 0]), st.quat)
        arm.wait_period()
    finally:
        arm.close()
    names = fake.names_once_logged("STOP_SCRIPT")
    assert names[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]
    assert "ZERO_FT_SENSOR" in names  # the built-in sensor is zeroed when no --ft is given


@fake_args(version=ESERIES)
def test_eseries_runs_servol_at_500hz(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    with arm:
        assert arm.period == pytest.approx(0.002)
        st = arm.state()
        for k in range(50):
            arm.servo_pose(st.pos + np.array([0.0002 * k, 0, 0]), st.quat)
            arm.wait_period()
    servo = fake.commands("SERVOL")
    assert len(servo) == 50
    d = np.array(servo[-1]["doubles"])
    assert d[8] == pytest.approx(0.002) and d[9] == pytest.approx(0.1) and d[10] == pytest.approx(300.0)
    t = np.array([r["t"] for r in servo])
    assert 0.05 < t[-1] - t[0] < 1.0  # paced by waitPeriod, not a burst (loose: loaded host)


def test_replay_loop_sends_the_reference_as_servol_targets(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    limits = SafetyLimits.from_profile(profile)
    with arm:
        st = arm.state()
        goal = st.pos + np.array([0.05, -0.03, 0.02])
        goal_q = qt.mul(qt.exp(0.5 * np.array([0.0, 0.0, 0.2])), st.quat)
        traj = min_jerk_move(st.pos, st.quat, goal, goal_q, speed=0.2, min_duration=0.4, dt=arm.period)
        loop = ControlLoop(arm, limits, mode="servo")
        res = loop.run(TrajectoryReference(traj), settle=0.0)
    assert res.stop_reason is None and res.finished, res.stop_reason
    # the same reference replayed offline, one period at a time
    ref = TrajectoryReference(traj)
    expected = [ref.next(arm.period, 1.0) for _ in range(res.samples)]
    servo = fake.commands("SERVOL")
    assert len(servo) == res.samples
    got = np.array([r["doubles"][:6] for r in servo])
    np.testing.assert_allclose(got[:, :3], [e.pos for e in expected], atol=1e-9)
    got_q = qt.from_rotvec(got[:, 3:6])
    dots = np.abs(np.sum(got_q * np.array([e.quat for e in expected]), axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)
    np.testing.assert_allclose(got[-1, :3], goal, atol=1e-6)
    assert fake.names_once_logged("STOP_SCRIPT")[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]


def test_servol_targets_are_clamped_to_safety_limits(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    with arm:
        st = arm.state()
        for _ in range(5):
            arm.servo_pose(st.pos + np.array([0.5, 0.0, 0.0]), st.quat)  # a 0.5 m jump
            arm.wait_period()
        assert arm.clamped == 5
    x = np.array([r["doubles"][0] for r in fake.commands("SERVOL")]) - 0.4
    steps = np.diff(np.concatenate([[0.0], x]))
    limits = SafetyLimits.from_profile(profile)
    dt = 1 / 125
    assert np.all(steps <= limits.max_tcp_speed * dt + 1e-12)
    assert np.all(np.abs(np.diff(np.concatenate([[0.0], steps / dt]))) <= limits.max_tcp_accel * dt + 1e-9)


def test_teach_mode_records_the_guided_motion(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    limits = SafetyLimits.from_profile(profile)
    forces = []
    with arm:
        loop = ControlLoop(arm, limits, mode="teach", after_step=[lambda ctx: forces.append(ctx.state.wrench[:3])])
        res = loop.run(None, duration=1.8)
        st = arm.state()
    assert res.stop_reason is None, res.stop_reason
    # no --ft: the wrench is the robot's own TCP force (the fake's hand pushes 8 N along the motion)
    assert np.max(np.linalg.norm(forces, axis=1)) == pytest.approx(8.0, abs=0.5)
    names = fake.names_once_logged("STOP_SCRIPT")
    assert "TEACH_MODE" in names and "SERVOL" not in names
    assert names[-2:] == ["END_TEACH_MODE", "STOP_SCRIPT"]
    np.testing.assert_allclose(st.pos, [0.6, 0.0, 0.25], atol=2e-3)  # the fake's hand moved it 0.2, 0.1, -0.05


def test_speed_command_is_clamped_and_stopped(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    with arm:
        arm.speed(np.array([2.0, 0.0, 0.0]), np.zeros(3))
        arm.wait_period()
    speedl = fake.commands("SPEEDL")
    assert speedl[0]["doubles"][0] == pytest.approx(SafetyLimits.from_profile(profile).max_tcp_speed)
    assert fake.names_once_logged("STOP_SCRIPT")[-2:] == ["SPEED_STOP", "STOP_SCRIPT"]


def test_nothing_listening_fails_fast_with_one_clear_line(profile):
    host = unused_loopback()
    arm = open_arm("ur", profile, host=host)
    t0 = time.monotonic()
    with pytest.raises(DeviceError) as err:
        arm.start()
    assert time.monotonic() - t0 < 1.0
    msg = str(err.value)
    assert host in msg and "connection refused" in msg and "\n" not in msg


@fake_args("--silent")
def test_accepts_but_never_answers_probe_times_out(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    t0 = time.monotonic()
    with pytest.raises(DeviceError) as err:
        arm.start()
    elapsed = time.monotonic() - t0
    assert elapsed <= 2.0
    assert "did not answer the RTDE handshake" in str(err.value)


@fake_args("--die-after-servo", "60")
def test_controller_dies_mid_run_watchdog_stops_within_three_periods(fake, profile, tmp_path):
    from hrc_cli.io.recording import RecordingWriter, read_recording

    arm = open_arm("ur", profile, host=fake.host)
    limits = SafetyLimits.from_profile(profile)
    path = tmp_path / "died.mcap"
    with RecordingWriter(path, metadata={"profile": "ci"}) as rec, arm:
        st = arm.state()
        traj = min_jerk_move(st.pos, st.quat, st.pos + np.array([0.1, 0, 0]), st.quat, speed=0.05, min_duration=2.0, dt=arm.period)
        loop = ControlLoop(arm, limits, mode="servo", recorder=rec)
        t0 = time.monotonic()
        res = loop.run(TrajectoryReference(traj))
        assert time.monotonic() - t0 < 5.0
    assert res.stop_reason is not None and "connection lost" in res.stop_reason, res.stop_reason
    assert fake.proc.wait(timeout=5) == 3
    last = fake.event("last_packet")
    assert last is not None
    recd = read_recording(path)
    t = recd.stream("/tcp/pose").t
    assert len(t) == res.samples >= 59
    # everything up to the death is kept, and at most 3 periods ran on stale data
    assert t[-1] >= last["t"] - 3 * arm.period - 1e-6
    assert int(np.sum(t >= t[-1] - 1e-9)) <= 3


@fake_args("--freeze-after-servo", "40")
def test_frozen_stream_is_stale_and_stops(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    limits = SafetyLimits.from_profile(profile)
    with arm:
        st = arm.state()
        traj = min_jerk_move(st.pos, st.quat, st.pos + np.array([0.1, 0, 0]), st.quat, speed=0.05, min_duration=2.0, dt=arm.period)
        res = ControlLoop(arm, limits, mode="servo").run(TrajectoryReference(traj))
    assert res.stop_reason is not None and "stale" in res.stop_reason, res.stop_reason
    assert 40 <= res.samples < 40 + 1.0 / arm.period


def test_keyboard_interrupt_stops_motion_then_script(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    limits = SafetyLimits.from_profile(profile)

    def ctrl_c(ctx):
        if ctx.k == 20:
            raise KeyboardInterrupt

    with arm:
        st = arm.state()
        traj = min_jerk_move(st.pos, st.quat, st.pos + np.array([0.05, 0, 0]), st.quat, speed=0.05, min_duration=1.0, dt=arm.period)
        res = ControlLoop(arm, limits, mode="servo", after_step=[ctrl_c]).run(TrajectoryReference(traj))
    assert res.interrupted
    names = fake.names_once_logged("STOP_SCRIPT")
    assert names.count("SERVOL") == 21
    assert names[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]


def test_missing_ur_rtde_fails_at_once_with_install_hint(monkeypatch, profile):
    monkeypatch.setitem(sys.modules, "rtde_receive", None)
    with pytest.raises(DeviceError) as err:
        open_arm("ur", profile, host="127.0.0.1")
    assert "pip install -e '" in str(err.value) and "[ur]'" in str(err.value)


def test_missing_host_is_input_error(profile):
    from hrc_cli.errors import InputError

    with pytest.raises(InputError):
        open_arm("ur", load_profile("default"))


def test_force_above_max_force_stops_teach_and_ends_freedrive(fake, tmp_path):
    p = tmp_path / "weak.toml"
    p.write_text('extends = "ur5e"\n[safety]\nmax_force = 5.0\nwatchdog_s = 1.0\nstale_periods = 60\n[ur]\nstale_after_s = 0.5\nwatchdog_hz = 2.0\nrealtime_priority = 0\n')
    profile = load_profile(p)
    arm = open_arm("ur", profile, host=fake.host)
    with arm:
        res = ControlLoop(arm, SafetyLimits.from_profile(profile), mode="teach").run(None, duration=3.0)
    assert res.stop_reason is not None and "force limit" in res.stop_reason
    assert res.duration < 1.5
    assert fake.names_once_logged("STOP_SCRIPT")[-2:] == ["END_TEACH_MODE", "STOP_SCRIPT"]


@fake_args("--protective-stop-after-servo", "30")
def test_protective_stop_ends_the_run_without_hanging(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    limits = SafetyLimits.from_profile(profile)
    t0 = time.monotonic()
    with arm:
        st = arm.state()
        traj = min_jerk_move(st.pos, st.quat, st.pos + np.array([0.1, 0, 0]), st.quat, speed=0.05, min_duration=2.0, dt=arm.period)
        res = ControlLoop(arm, limits, mode="servo").run(TrajectoryReference(traj))
    assert time.monotonic() - t0 < 10.0
    assert res.stop_reason is not None and "PROTECTIVE_STOP" in res.stop_reason, res.stop_reason
    assert 30 <= res.samples <= 30 + 10
    assert fake.names_once_logged("STOP_SCRIPT")[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]  # still stop, then stopScript


def test_every_control_session_enables_the_watchdog_and_an_idle_arm_keeps_it_fed(fake, profile):
    arm = open_arm("ur", profile, host=fake.host)
    with arm:
        time.sleep(3.0 / arm.config.watchdog_hz)  # idle between runs: the keeper kicks, the script keeps running
        assert arm.robot_status()["runtime_state"] == 2  # PLAYING
        st = arm.state()
        arm.servo_pose(st.pos, st.quat)
        arm.wait_period()
    wd = fake.commands("SET_WATCHDOG")
    assert len(wd) == 1 and wd[0]["doubles"][0] == pytest.approx(arm.config.watchdog_hz)
    assert fake.names()[:2] == ["SET_WATCHDOG", "ZERO_FT_SENSOR"]  # right after the script started
    assert fake.event("watchdog") is None
    assert fake.names_once_logged("STOP_SCRIPT")[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]


def test_the_fake_watchdog_stops_a_script_nobody_kicks(fake, profile):
    """The fake's emulation itself: no input package for 1/f s stops the program and the motion."""
    import rtde_control

    c = rtde_control.RTDEControlInterface(fake.host, 125.0)
    try:
        assert c.setWatchdog(5.0)
        assert c.speedL([0.01, 0, 0, 0, 0, 0], 0.5, 0.0)
        deadline = time.monotonic() + 5.0
        while fake.event("watchdog") is None and time.monotonic() < deadline:
            time.sleep(0.02)
        ev = fake.event("watchdog")
        assert ev is not None and ev["mode"] == "speed"
        # never before 1/f; checked every ms (the bound is loose: the fake is Python on a shared host)
        assert 0.2 <= ev["t"] - ev["last_input"] <= 0.2 + 0.25
        deadline = time.monotonic() + 2.0  # the next state packets carry runtime_state STOPPED
        while c.isProgramRunning() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not c.isProgramRunning()
    finally:
        c.disconnect()


def test_clamped_targets_match_the_quaternion_module(fake, profile):
    """The driver's scalar clamp equals the numpy formulation (qt.rotvec_between / exp / mul)."""
    arm = open_arm("ur", profile, host=fake.host)
    rng = np.random.default_rng(3)
    with arm:
        st = arm.state()
        cmd_pos, cmd_q, cmd_v = st.pos, st.quat, np.zeros(3)
        cfg, dt = arm.config, arm.period
        for _ in range(40):
            pos = cmd_pos + rng.normal(0, 0.004, 3)
            q = qt.normalize(qt.mul(qt.exp(rng.normal(0, 0.01, 3)), cmd_q))
            arm.servo_pose(pos, q)
            # the reference clamp, with numpy
            v = (pos - cmd_pos) / dt
            if np.linalg.norm(v) > cfg.safety.max_tcp_speed:
                v *= cfg.safety.max_tcp_speed / np.linalg.norm(v)
            dv = v - cmd_v
            if np.linalg.norm(dv) / dt > cfg.safety.max_tcp_accel:
                v = cmd_v + dv * cfg.safety.max_tcp_accel / (np.linalg.norm(dv) / dt)
            rv = qt.rotvec_between(cmd_q, q)
            if np.linalg.norm(rv) > cfg.safety.max_tcp_ang_speed * dt:
                q = qt.mul(qt.exp(0.5 * rv * cfg.safety.max_tcp_ang_speed * dt / np.linalg.norm(rv)), cmd_q)
            cmd_pos, cmd_v, cmd_q = cmd_pos + v * dt, v, q
        assert arm.clamped > 10
    got = np.array(fake.commands("SERVOL")[-1]["doubles"][:6])
    np.testing.assert_allclose(got[:3], cmd_pos, atol=1e-12)
    np.testing.assert_allclose(abs(np.dot(qt.from_rotvec(got[3:]), cmd_q)), 1.0, atol=1e-12)


def test_non_finite_servo_target_is_refused_before_the_wire(fake, profile):
    from hrc_cli.errors import SafetyStop

    arm = open_arm("ur", profile, host=fake.host)
    with arm:
        st = arm.state()
        with pytest.raises(SafetyStop):
            arm.servo_pose(st.pos + np.array([np.nan, 0, 0]), st.quat)
        with pytest.raises(SafetyStop):
            arm.servo_pose(st.pos, np.array([np.inf, 0, 0, 1.0]))
    assert fake.commands("SERVOL") == []


def test_realtime_scheduling_is_asked_for_and_restored_or_warned_once(monkeypatch, capsys):
    import os

    from hrc_cli.drivers import ur

    calls = []
    monkeypatch.setattr(os, "sched_getscheduler", lambda pid: os.SCHED_OTHER)
    monkeypatch.setattr(os, "sched_getparam", lambda pid: os.sched_param(0))
    monkeypatch.setattr(os, "sched_setscheduler", lambda pid, pol, par: calls.append((pid, pol, par.sched_priority)))
    old = ur.request_realtime(80)
    assert calls == [(0, os.SCHED_FIFO, 80)] and old == (os.SCHED_OTHER, 0)
    ur.restore_scheduling(old)
    assert calls[-1] == (0, os.SCHED_OTHER, 0)

    def refuse(pid, pol, par):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(ur, "_RT_WARNED", False)
    assert ur.request_realtime(80) is None and ur.request_realtime(80) is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no real-time scheduling" in err and "Operation not permitted" in err
    assert ur.request_realtime(0) is None  # 0: not asked


class _OneCallerControl:
    """A control interface stand-in that counts calls made while another is in flight (ur_rtde releases
    the GIL in its calls; the sleep here does too)."""

    def __init__(self) -> None:
        self.inside, self.overlaps, self.servos, self.kicks = False, 0, 0, 0

    def _enter(self) -> None:
        self.overlaps += self.inside
        self.inside = True
        time.sleep(0.0002)
        self.inside = False

    def servoL(self, *args) -> bool:
        self._enter()
        self.servos += 1
        return True

    def kickWatchdog(self) -> bool:
        self._enter()
        self.kicks += 1
        return True


@pytest.mark.parametrize("take_lock_only", [False, True], ids=["take", "lock-only"])
def test_servol_without_the_lock_never_overlaps_the_keepers_kick(take_lock_only, monkeypatch):
    """servo_pose takes no lock per period; the watchdog keeper (here at 500 Hz, kicking in each pause)
    must still never call the interface while a servoL is in flight. The lock-only variant (the keeper
    ignoring servo_pose's flag) shows that the check can fail."""
    import threading

    from hrc_cli.drivers.base import ArmState
    from hrc_cli.drivers.ur import UrConfig

    arm = UrArm(UrConfig(host="127.0.0.1", watchdog_hz=500.0))
    if take_lock_only:
        monkeypatch.setattr(arm, "_take", lambda timeout=-1.0: arm._lock.acquire())
    c = arm._rtde_c = _OneCallerControl()
    arm._last_state = ArmState(0.0, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3), np.zeros(6))
    arm._keeper = threading.Thread(target=arm._keep, daemon=True)
    arm._keeper.start()
    rng = np.random.default_rng(0)
    try:
        for k in range(600):
            arm.servo_pose(np.array([1e-5 * k, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
            if k % 3 == 0:
                time.sleep(rng.uniform(0.0, 0.002))  # a pause: the keeper kicks
    finally:
        arm._keeper_stop.set()
        arm._keeper.join(1.0)
    assert c.servos == 600 and c.kicks > 0
    if take_lock_only:
        assert c.overlaps > 0
    else:
        assert c.overlaps == 0


def test_state_quaternion_matches_the_quaternion_module_over_all_angles():
    """state() maps the rotation vector with one tan(n/4); it must agree with quaternion.from_rotvec
    (up to the sign kept for hemisphere continuity) from zero to beyond a full turn."""
    from hrc_cli.drivers.ur import UrConfig

    rng = np.random.default_rng(1)
    axes = rng.normal(size=(400, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([[0.0, 1e-13, 1e-6, np.pi - 1e-9, np.pi, 2 * np.pi], rng.uniform(0.0, 7.0, 394)])
    rotvecs = axes * angles[:, None]

    class Receive:
        k = 0

        def getTimestamp(self) -> float:
            return float(self.k + 1)

        def getActualTCPPose(self) -> list[float]:
            return [0.1, 0.2, 0.3, *rotvecs[self.k].tolist()]

        def getActualTCPSpeed(self) -> list[float]:
            return [0.0] * 6

        def getActualTCPForce(self) -> list[float]:
            return [0.0] * 6

    arm = UrArm(UrConfig(host="127.0.0.1"))
    r = arm._rtde_r = Receive()
    for k in range(len(rotvecs)):
        r.k = k
        arm._prev_q = None
        q = arm.state().quat
        ref = qt.from_rotvec(rotvecs[k])
        assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12, (k, angles[k], q, ref)


class _ServoLog:
    """A control interface that keeps every servoL pose sent."""

    def __init__(self) -> None:
        self.sent: list[list[float]] = []

    def servoL(self, pose: list[float], *args: float) -> bool:
        self.sent.append(list(pose))
        return True


def test_servo_pose_held_orientation_sends_what_the_full_path_sends(monkeypatch):
    """servo_pose reuses last period's rotation-vector factor where the orientation sent is the same
    floats as the last one; the poses must equal those of the full path (the factor recomputed every
    period) and quaternion.to_rotvec, through holds, turns, both signs of w, a quaternion of norm 2,
    and speed and rotation clamps while the orientation is held or turns."""
    from hrc_cli.drivers import ur
    from hrc_cli.drivers.ur import UrConfig

    class Receive:
        def getTimestamp(self) -> float:
            return 1.0

        def getActualTCPPose(self) -> list[float]:
            return [0.1, 0.2, 0.3, 0.0, 2.0, 0.5]

        def getActualTCPSpeed(self) -> list[float]:
            return [0.0] * 6

        def getActualTCPForce(self) -> list[float]:
            return [0.0] * 6

    atan2_calls = {"cached": 0, "full": 0}
    caller = ["cached"]

    def counted(y: float, x: float) -> float:
        atan2_calls[caller[0]] += 1
        return math.atan2(y, x)

    monkeypatch.setattr(ur, "_atan2", counted)
    arms = {}
    for name in ("cached", "full"):
        arm = arms[name] = UrArm(UrConfig(host="127.0.0.1"))
        arm._rtde_r, arm._rtde_c = Receive(), _ServoLog()
        q = arm.state().quat.copy()
    rng = np.random.default_rng(5)
    pos = np.array([0.1, 0.2, 0.3])
    sent_qs, phases = [], []
    for k in range(240):
        phase = (k // 20) % 4  # 0, 2: held; 1: turning within the rotation limit; 3: beyond it (clamped)
        if phase in (1, 3):
            q = qt.normalize(qt.mul(qt.exp(rng.normal(0, 1e-4 if phase == 1 else 0.2, 3)), q))
        pos = pos + rng.normal(0, 0.05 if k % 7 == 0 else 1e-4, 3)  # some targets beyond the speed limit
        sent_q = -2.0 * q if k % 40 >= 30 else q  # the other sign of w, and a norm of 2
        sent_qs.append(sent_q)
        phases.append(phase)
        for name, arm in arms.items():
            caller[0] = name
            if name == "full" and arm._cmd is not None:
                arm._cmd = (*arm._cmd[:10], None)  # forget the factor: the full path every period
            arm.servo_pose(pos, sent_q)
    got, ref = np.array(arms["cached"]._rtde_c.sent), np.array(arms["full"]._rtde_c.sent)
    assert np.array_equal(got, ref)
    assert arms["cached"].clamped == arms["full"].clamped > 30
    assert atan2_calls["full"] == 240 and atan2_calls["cached"] <= 240 - 30  # the held periods skip it
    for k in range(60):  # before the first rotation clamp: the commanded orientation itself
        np.testing.assert_allclose(got[k, 3:], qt.to_rotvec(qt.normalize(sent_qs[k])), atol=1e-12)


def test_servo_pose_refuses_a_bad_target_in_servo_mode_and_changes_nothing():
    """In servo mode the refusals sit in the branches a good target skips (the quaternion's norm
    window, the speed clamp): NaN or inf in any component, a zero quaternion, or a target so far that
    its speed overflows is still refused, nothing is sent and the last command is kept."""
    from hrc_cli.drivers.base import ArmState
    from hrc_cli.drivers.ur import UrConfig
    from hrc_cli.errors import SafetyStop

    arm = UrArm(UrConfig(host="127.0.0.1"))
    arm._rtde_c = log = _ServoLog()
    pos, quat = np.array([0.4, 0.0, 0.3]), np.array([1.0, 0.0, 0.0, 0.0])
    arm._last_state = ArmState(0.0, pos, quat, np.zeros(3), np.zeros(3), np.zeros(6))
    arm.servo_pose(pos, quat)
    assert arm._mode == "servo" and len(log.sent) == 1
    bad = []
    for i in range(3):
        for v in (math.nan, math.inf, -math.inf, 1e308):
            p = pos.copy()
            p[i] = v
            bad.append((p, quat))
    for i in range(4):
        for v in (math.nan, math.inf, -math.inf):
            q = quat.copy()
            q[i] = v
            bad.append((pos, q))
    bad.append((pos, np.zeros(4)))
    cmd, clamped = arm._cmd, arm.clamped
    for p, q in bad:
        with pytest.raises(SafetyStop, match="finite"):
            arm.servo_pose(p, q)
        assert arm._cmd == cmd and arm.clamped == clamped, (p, q)
    assert len(log.sent) == 1
    arm.servo_pose(pos + 1e-4, 2.0 * quat)  # a good target is still sent (a quaternion of norm 2 normalised)
    assert len(log.sent) == 2 and all(math.isfinite(v) for v in log.sent[1])
    np.testing.assert_allclose(log.sent[1][3:], [math.pi, 0.0, 0.0], atol=1e-12)
