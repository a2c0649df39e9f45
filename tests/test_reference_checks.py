"""Checks before and during motion: the limiter and the UR clamp refuse NaN/inf, a whole reference is
checked against the workspace box, the speed/acceleration limits (re-timed or refused) and the arm's
reach (sim IK, the UR controller's own answer through the fake) before anything moves."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fakes.ur_fixture import start_fake
from test_control_loop import DOWN, FakeArm

from hrc_cli.control.loop import ControlLoop, Reference
from hrc_cli.control.safety import (
    CommandFault,
    CommandLimiter,
    SafetyLimits,
    reference_peaks,
    retime_factor,
)
from hrc_cli.drivers.base import ArmState
from hrc_cli.drivers.sim import SimArm
from hrc_cli.drivers.ur import UrArm, UrConfig
from hrc_cli.errors import InputError, SafetyStop
from hrc_cli.io.profiles import load_profile
from hrc_cli.io.skillfile import load_skill
from hrc_cli.sessions.runs import check_reference, replay_run

NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("bad", [[NAN, 0.0, 0.0], [INF, 0.0, 0.0], [0.0, -INF, 0.0], [1e300, 0.0, 0.0]])
def test_limiter_refuses_non_finite_and_absurd_commands(bad) -> None:
    lim = CommandLimiter(SafetyLimits(), 0.002)
    with pytest.raises(CommandFault, match="invalid command"):  # even as the very first command
        lim(np.array(bad), DOWN)
    lim(np.array([0.4, 0.0, 0.3]), DOWN)
    with pytest.raises(CommandFault):
        lim(np.array(bad), DOWN)
    with pytest.raises(CommandFault):
        lim(np.array([0.4, 0.0, 0.3]), np.array([NAN, 0.0, 0.0, 1.0]))
    with pytest.raises(CommandFault):
        lim(np.array([0.4, 0.0, 0.3]), np.zeros(4))
    p, q = lim(np.array([0.4, 0.0, 0.3]), DOWN)  # a fault does not poison the limiter's state
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(q))


class NanAfter:
    """A reference that holds ``pos``/``quat`` and turns NaN at period ``k``."""

    def __init__(self, k: int, pos=(0.4, 0.0, 0.3), quat=DOWN) -> None:
        self.k, self.i, self.pos, self.quat = k, 0, np.asarray(pos, float), np.asarray(quat, float)

    def next(self, dt: float, nu: float) -> Reference:
        self.i += 1
        p = self.pos.copy()
        if self.i >= self.k:
            p[0] = NAN
        return Reference(p, self.quat.copy(), np.zeros(3), np.zeros(3))


def test_a_nan_reference_stops_the_loop_and_never_reaches_the_arm() -> None:
    arm = FakeArm()
    res = ControlLoop(arm, SafetyLimits(), mode="servo").run(NanAfter(10), duration=1.0)
    assert res.stop_reason is not None and res.stop_reason.startswith("invalid command")
    assert arm.stops >= 1 and len(arm.commands) == 9
    assert all(np.all(np.isfinite(c)) for c in arm.commands)


def test_a_nan_reference_on_a_ur_gets_servo_stop_in_the_same_period(tmp_path) -> None:
    """Against the fake controller: the NaN never goes on the wire and servoStop follows the last servoL
    within a period or two (the time between them in the fake's log is in docs/safety.md)."""
    pytest.importorskip("rtde_control")
    from test_ur_cli import CI_PROFILE

    prof_path = tmp_path / "ci.toml"
    prof_path.write_text(CI_PROFILE)
    prof = load_profile(str(prof_path))
    fake = start_fake(tmp_path)
    try:
        arm = UrArm.from_profile(prof, host=fake.host)
        with arm:
            st = arm.state()
            res = ControlLoop(arm, SafetyLimits.from_profile(prof)).run(NanAfter(50, st.pos, st.quat), duration=2.0)
    finally:
        fake.stop()
    assert res.stop_reason is not None and res.stop_reason.startswith("invalid command")
    servo, stop = fake.commands("SERVOL"), fake.commands("SERVO_STOP")
    assert len(servo) == 49 and all(all(math.isfinite(x) for x in c["doubles"]) for c in servo)
    assert stop and stop[0]["t"] >= servo[-1]["t"] and stop[0]["t"] - servo[-1]["t"] < 0.05
    print(f"NaN reference: servoStop {1e3 * (stop[0]['t'] - servo[-1]['t']):.1f} ms after the last servoL")


class _ServoLog:
    """A stand-in for ur_rtde's control interface that only records what servoL would send."""

    def __init__(self) -> None:
        self.sent: list[list[float]] = []

    def servoL(self, pose: list[float], *args: float) -> bool:  # ur_rtde's name
        self.sent.append(pose)
        return True


def test_the_ur_drivers_last_clamp_refuses_nan() -> None:
    arm = UrArm(UrConfig.from_profile(load_profile("ur5e"), "127.0.0.1"))
    arm._last_state = ArmState(0.0, np.array([0.4, 0.0, 0.3]), DOWN, np.zeros(3), np.zeros(3), np.zeros(6))
    arm._rtde_c = log = _ServoLog()
    for pos, quat in (([NAN, 0.0, 0.3], DOWN), ([0.4, INF, 0.3], DOWN), ([0.4, 0.0, 0.3], np.zeros(4))):
        with pytest.raises(SafetyStop, match="finite"):  # a fault of the run (exit 1), not bad input
            arm.servo_pose(np.array(pos), np.asarray(quat))
    assert log.sent == []
    arm.servo_pose(np.array([0.4, 0.0, 0.3]), np.asarray(DOWN))  # the stand-in does record a good target
    assert len(log.sent) == 1 and all(math.isfinite(v) for v in log.sent[0])


@pytest.fixture(scope="module")
def skill(tmp_path_factory):
    from conftest import REPO, run_hrc_here

    out = tmp_path_factory.mktemp("ref") / "cw.json"
    assert run_hrc_here("fit", str(REPO / "recordings" / "curtain-wall-demo.csv"), "-o", str(out)).returncode == 0
    return load_skill(out), out


def _reference(dmp, tau: float, dt: float = 0.002):
    return dmp.rollout(tau=tau, dt=dt)


def test_an_over_limit_reference_is_retimed_within_the_limits_or_refused(skill) -> None:
    dmp, _ = skill
    limits = SafetyLimits.from_profile(load_profile("default"))
    arm = SimArm.from_profile(load_profile("default"))
    sp, gp, sq, gq = dmp.start_pos, dmp.goal_pos, dmp.start_quat, dmp.goal_quat
    tau, note, reach = check_reference(dmp, limits, sp, gp, sq, gq, 4.8, arm)
    assert tau == 4.8 and note is None and reach  # the demonstrated speed is fine
    fast = reference_peaks(_reference(dmp, 1.0))
    assert fast.speed > limits.max_tcp_speed or fast.accel > limits.max_tcp_accel
    tau, note, _ = check_reference(dmp, limits, sp, gp, sq, gq, 1.0, arm)
    assert tau == pytest.approx(retime_factor(fast, limits)) and tau > 1.0
    assert note.startswith("re-timed: tau 1 s ->") and "max_tcp" in note
    peaks = reference_peaks(_reference(dmp, tau))
    assert peaks.speed <= limits.max_tcp_speed and peaks.accel <= limits.max_tcp_accel
    assert peaks.ang_speed <= limits.max_tcp_ang_speed
    with pytest.raises(InputError, match=r"exceeds the \[safety\] limits .* refused"):
        check_reference(dmp, limits, sp, gp, sq, gq, 1.0, arm, retime=False)


def test_sim_reachability_is_the_sims_inverse_kinematics(skill) -> None:
    dmp, _ = skill
    arm = SimArm.from_profile(load_profile("default"))
    assert arm.reachable(dmp.start_pos, dmp.start_quat) and arm.reachable(dmp.goal_pos, dmp.goal_quat)
    assert not arm.reachable(np.array([5.0, 5.0, 5.0]), DOWN)
    assert not arm.reachable(np.array([0.0, 0.0, 1.3]), DOWN)  # inside any box, above the arm's reach


def test_an_unreachable_goal_is_refused_before_motion(skill, tmp_path) -> None:
    _, path = skill
    wide = tmp_path / "wide.toml"
    wide.write_text('extends = "default"\n[safety]\nworkspace_min = [-9.0, -9.0, -9.0]\nworkspace_max = [9.0, 9.0, 9.0]\n')
    prof = load_profile(str(wide))
    arm = SimArm.from_profile(prof)
    out = tmp_path / "r.mcap"
    with pytest.raises(InputError, match=r"out of the arm's reach at t = .*nothing was moved"):
        replay_run(prof, path, goal=np.array([5.0, 5.0, 5.0]), arm=arm, out=out)
    assert not arm.started and not out.exists()  # never started, so never moved


def _line_skill(tmp_path: Path) -> Path:
    """A 5 cm line in front of the UR's shoulder, 2 s, fitted by ``hrc fit``."""
    demo = tmp_path / "d.csv"
    t = np.linspace(0.0, 2.0, 201)
    s = 10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5
    rows = [f"{ti:.6f},{0.4 + 0.05 * si:.6f},-0.1,0.3,0,1,0,0" for ti, si in zip(t, s, strict=True)]
    demo.write_text("t,x,y,z,qx,qy,qz,qw\n" + "\n".join(rows) + "\n")
    skill = tmp_path / "s.json"
    fit = subprocess.run([sys.executable, "-m", "hrc_cli", "fit", str(demo), "-o", str(skill)], capture_output=True, timeout=60)
    assert fit.returncode == 0
    return skill


def _ci_profile(tmp_path: Path) -> str:
    """ur5e with the fake-controller settings of the other UR tests (test_ur_cli.CI_PROFILE): the fake
    is a Python process on a shared host, where a stall past the shipped 50 ms script watchdog would
    stop its script in the middle of the reach check."""
    from test_ur_cli import CI_PROFILE

    prof = tmp_path / "ci.toml"
    prof.write_text(CI_PROFILE)
    return str(prof)


def test_the_ur_is_asked_and_its_no_is_a_refusal_before_any_servo(tmp_path) -> None:
    """``isPoseWithinSafetyLimits`` through ur_rtde to the fake controller, which answers for a sphere."""
    pytest.importorskip("rtde_control")
    skill = _line_skill(tmp_path)
    run = [sys.executable, "-m", "hrc_cli"]
    fake = start_fake(tmp_path, "--reach", "0.3")  # the path is 0.43-0.48 m from the shoulder
    try:
        r = subprocess.run([*run, "replay", str(skill), "--driver", "ur", "--host", fake.host, "--profile", _ci_profile(tmp_path)],
                           capture_output=True, text=True, timeout=90)
    finally:
        fake.stop()
    assert r.returncode == 2, r.stderr
    assert "out of the arm's reach" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    log = [json.loads(ln) for ln in fake.log.read_text().splitlines() if ln.strip()]
    asked = [e for e in log if e.get("id") == 36]
    assert asked and math.dist(asked[0]["doubles"][:3], (0.4, -0.1, 0.3)) < 0.06
    assert not any(e.get("id") == 24 for e in log)  # no servoL ever


def test_a_script_that_stops_during_the_reach_check_ends_the_run_not_hangs_it(tmp_path) -> None:
    """A protective stop during ``isPoseWithinSafetyLimits``: ur_rtde answers False, which must not read as
    "unreachable" (an input error) but as a device fault; a call that never returns is bounded by
    ``[ur] call_timeout_s``."""
    pytest.importorskip("rtde_control")
    skill = _line_skill(tmp_path)
    fake = start_fake(tmp_path, "--stop-on-reach-check", "3")
    try:
        r = subprocess.run([sys.executable, "-m", "hrc_cli", "replay", str(skill), "--driver", "ur", "--host", fake.host,
                            "--profile", _ci_profile(tmp_path)], capture_output=True, text=True, timeout=90)
    finally:
        fake.stop()
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    last = r.stderr.strip().splitlines()[-1]  # (ur_rtde prints its own line before it)
    assert "reach check failed (the control script stopped)" in last and "nothing was moved" in last
    log = [json.loads(ln) for ln in fake.log.read_text().splitlines() if ln.strip()]
    assert not any(e.get("id") == 24 for e in log)  # no servoL ever


class _Undecided:
    """An intention stream that never makes up its mind (no switches): the plain reach to the slot."""

    def reset(self) -> None:
        pass

    def update(self, position, t=None) -> np.ndarray:
        return np.full(4, 0.25)


def test_slots_episodes_end_within_the_acceleration_limit(tmp_path) -> None:
    """The robot demonstrations end still moving (at the start of the descent into the pocket); at the
    demonstrated duration each DMP braked at ~10.5 m/s^2 against max_tcp_accel = 6. Re-timed, the
    reference and the measured TCP stay within the limit up to the end of the episode."""
    from hrc_cli.sessions.slots import SlotsSession

    prof = load_profile("slots")
    limit = SafetyLimits.from_profile(prof).max_tcp_accel
    session = SlotsSession(prof, _Undecided(), seed=5)
    eps = session.run_episodes(2, tmp_path)
    assert not any(e["safety_stop"] for e in eps)
    for i in range(2):
        z = np.load(tmp_path / f"episode-{i:03d}.npz")
        for key in ("ref_pos", "tcp_pos"):
            v = np.gradient(z[key], z["t"], axis=0)
            a = np.linalg.norm(np.gradient(v, z["t"], axis=0), axis=1)
            assert a.max() <= limit, (i, key, a.max())
        assert np.linalg.norm(z["tcp_pos"][-1] - session.goals[eps[i]["robot_slot_end"] - 1]) < 0.003  # and it gets there
