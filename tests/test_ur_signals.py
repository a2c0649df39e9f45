"""How a run ends, end to end on loopback: `hrc teach/replay --driver ur` against the fake UR controller,
ended by SIGINT, SIGTERM, SIGHUP, two Ctrl+C's, a Ctrl+C at start-up, SIGKILL and SIGSTOP (the fault
matrix of docs/safety.md). What the controller received is read from the fake's command log."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fakes.ur_fixture import FakeUr, start_fake
from test_ur_cli import CI_PROFILE, REPO, _line_skill

from hrc_cli.io.recording import read_recording

pytestmark = pytest.mark.timeout(150)


@pytest.fixture
def ci_profile(tmp_path: Path) -> Path:
    p = tmp_path / "ci-ur.toml"
    p.write_text(CI_PROFILE)
    return p


def _popen(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hrc_cli", *args], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, HRC_DEBUG=""))


def _wait(cond, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    if not cond():
        if proc.poll() is None:
            proc.kill()
        raise AssertionError(f"the run never got there (exit {proc.wait(10)}): {proc.communicate()[1][-3000:]}")


def _replay(fake: FakeUr, tmp_path: Path, profile: Path, out: Path, duration: float = 6.0) -> subprocess.Popen:
    skill = _line_skill(tmp_path, duration=duration)
    return _popen("replay", str(skill), "--driver", "ur", "--host", fake.host, "--profile", str(profile), "-o", str(out))


def _one_line(err: str) -> str:
    """The run's own last line (a progress bar may come before it); no traceback, no C++ abort."""
    assert "Traceback" not in err and "terminate called" not in err, err
    return err.strip().splitlines()[-1]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_replay_ended_by_a_signal_stops_the_arm_keeps_the_recording(tmp_path, ci_profile, sig):
    out = tmp_path / "sig.mcap"
    fake = start_fake(tmp_path)
    try:
        proc = _replay(fake, tmp_path, ci_profile, out)
        try:
            _wait(lambda: len(fake.commands("SERVOL")) >= 50, proc)
        except AssertionError as e:
            raise AssertionError(f"{e} {fake.names()[-8:]} {len(fake.names())}") from None
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
        names = fake.names_once_logged("STOP_SCRIPT")
    finally:
        fake.stop()
    assert proc.returncode == 1, err
    line = _one_line(err)
    assert line.startswith("hrc: error: interrupted by") and sig.name in line and "recording kept" in line, line
    assert names[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]
    rec = read_recording(out)
    assert not rec.recovered and len(rec.stream("/tcp/pose")) >= 40


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGTERM], ids=["SIGHUP", "SIGTERM"])
def test_teach_ended_by_a_signal_ends_freedrive_and_keeps_the_recording(tmp_path, ci_profile, sig):
    out = tmp_path / "taught.mcap"
    fake = start_fake(tmp_path)
    try:
        proc = _popen("teach", "--driver", "ur", "--host", fake.host, "--profile", str(ci_profile), "-o", str(out))
        _wait(lambda: "TEACH_MODE" in fake.names(), proc)
        time.sleep(0.5)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
        names = fake.names_once_logged("STOP_SCRIPT")
    finally:
        fake.stop()
    assert proc.returncode == 1, err
    line = _one_line(err)
    assert sig.name in line and "the arm was stopped" in line and "recording kept" in line, line
    assert names[-2:] == ["END_TEACH_MODE", "STOP_SCRIPT"]
    rec = read_recording(out)
    assert not rec.recovered and len(rec.stream("/tcp/pose")) > 20


def test_two_quick_ctrl_c_and_one_during_shutdown_are_harmless(tmp_path, ci_profile):
    out = tmp_path / "twice.mcap"
    fake = start_fake(tmp_path)
    try:
        proc = _replay(fake, tmp_path, ci_profile, out)
        _wait(lambda: len(fake.commands("SERVOL")) >= 40, proc)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)  # at once: still in the loop's period, or in the stop
        _wait(lambda: "STOP_SCRIPT" in fake.names(), proc, timeout=10)
        # during the disconnects: before, this Ctrl+C raised in the main thread while it joined the
        # threads running ur_rtde's disconnect(), the interpreter exited under them, and 4 runs in 5
        # aborted (SIGABRT, "terminate called without an active exception")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        names = fake.names_once_logged("STOP_SCRIPT")
    finally:
        fake.stop()
    assert proc.returncode == 1, err
    assert "interrupted by Ctrl+C" in _one_line(err)
    assert names[-2:] == ["SERVO_STOP", "STOP_SCRIPT"] and names.count("STOP_SCRIPT") == 1
    assert not read_recording(out).recovered


def _dashboard_stops(fake: FakeUr) -> list[float]:
    return [r["host_t"] for r in fake.records() if r.get("event") == "dashboard" and r.get("line") == "stop"]


def _program_running(fake: FakeUr) -> str:
    from hrc_cli.drivers.ur_probe import query_dashboard
    return query_dashboard(fake.host, ["running"])["running"]


def test_ctrl_c_while_the_control_interface_starts_stops_the_script(tmp_path, ci_profile):
    """ur_rtde's constructor holds the GIL until the script plays (here 1 s after the upload): the
    watcher process sends the dashboard's stop before it could return, and keeps the script stopped
    when it starts; hrc then closes what started and ends with one line."""
    fake = start_fake(tmp_path, "--script-start-delay", "1.0")  # ur_rtde's constructor waits for PLAYING
    try:
        proc = _replay(fake, tmp_path, ci_profile, tmp_path / "early.mcap")
        _wait(lambda: fake.event("script") is not None, proc)
        time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        names = fake.names()
        stops, uploaded = _dashboard_stops(fake), fake.event("script")["host_t"]
        running = _program_running(fake)
    finally:
        fake.stop()
    assert proc.returncode == 1, err
    assert "interrupted by Ctrl+C" in _one_line(err)
    assert stops and stops[0] < uploaded + 1.0, "the stop waited for the constructor"
    assert running.endswith("false"), running
    assert "SERVOL" not in names and "TEACH_MODE" not in names and "SET_WATCHDOG" not in names, names


def test_sigkill_while_the_control_interface_starts_the_watcher_stops_the_script(tmp_path, ci_profile):
    """Killed before the watchdog is set: nothing of hrc runs any more, and the script starts after the
    kill; the watcher sees hrc's end of the pipe close and stops it."""
    fake = start_fake(tmp_path, "--script-start-delay", "1.0")
    try:
        proc = _replay(fake, tmp_path, ci_profile, tmp_path / "killed-early.mcap")
        _wait(lambda: fake.event("script") is not None, proc)
        time.sleep(0.1)
        proc.kill()
        proc.communicate(timeout=30)
        uploaded = fake.event("script")["host_t"]
        deadline = time.monotonic() + 10
        while not [t for t in _dashboard_stops(fake) if t > uploaded + 1.0] and time.monotonic() < deadline:
            time.sleep(0.05)
        stops, running = _dashboard_stops(fake), _program_running(fake)
    finally:
        fake.stop()
    assert stops and stops[0] < uploaded + 1.0
    assert [t for t in stops if t > uploaded + 1.0], "the script that started after the kill was not stopped"
    assert running.endswith("false"), running


def test_sigkill_mid_replay_the_controller_watchdog_stops_the_motion(tmp_path, ci_profile):
    fake = start_fake(tmp_path)
    try:
        proc = _replay(fake, tmp_path, ci_profile, tmp_path / "killed.mcap")
        _wait(lambda: len(fake.commands("SERVOL")) >= 50, proc)
        proc.kill()
        proc.communicate(timeout=30)
        deadline = time.monotonic() + 10
        while fake.event("watchdog") is None and time.monotonic() < deadline:
            time.sleep(0.02)
        ev = fake.event("watchdog")
        last = fake.commands()[-1]
    finally:
        fake.stop()
    assert proc.returncode == -signal.SIGKILL
    assert ev is not None and ev["mode"] == "servo", "the script kept servoing"
    period = 1 / 2.0  # [ur] watchdog_hz of the CI profile
    assert period <= ev["t"] - ev["last_input"] <= period + 0.25  # loose: the fake is Python on a shared host
    assert last["name"] == "SERVOL" and ev["t"] > last["t"]  # nothing after the kill: the script stopped itself


def test_frozen_host_watchdog_stops_the_script_and_the_run_ends_with_a_line(tmp_path, ci_profile):
    fake = start_fake(tmp_path)
    try:
        proc = _replay(fake, tmp_path, ci_profile, tmp_path / "frozen.mcap")
        _wait(lambda: len(fake.commands("SERVOL")) >= 50, proc)
        proc.send_signal(signal.SIGSTOP)
        deadline = time.monotonic() + 10
        while fake.event("watchdog") is None and time.monotonic() < deadline:
            time.sleep(0.02)
        ev = fake.event("watchdog")
        proc.send_signal(signal.SIGCONT)
        _, err = proc.communicate(timeout=30)
    finally:
        fake.stop()
    assert ev is not None and ev["mode"] == "servo"
    assert proc.returncode == 1, err
    line = _one_line(err)
    assert "safety stop" in line and ("control script stopped" in line or "stale" in line), line


def test_frozen_controller_stops_sends_stopscript_and_exits_without_abort(tmp_path, ci_profile):
    """The controller stops streaming (sockets open): the loop's staleness check stops the run; the
    stop calls that the frozen controller never answers are abandoned, and the process exits 1 with
    one line instead of aborting in ur_rtde's threads at interpreter exit (before: SIGABRT, exit -6)."""
    prof = tmp_path / "fast-stale.toml"
    prof.write_text(CI_PROFILE.replace("stale_after_s = 0.5\ncall_timeout_s", "stale_after_s = 0.05\ncall_timeout_s"))
    fake = start_fake(tmp_path, "--freeze-after-servo", "60")
    try:
        proc = _replay(fake, tmp_path, prof, tmp_path / "frozen-ctl.mcap")
        _, err = proc.communicate(timeout=90)
        names = fake.names_once_logged("STOP_SCRIPT")
    finally:
        fake.stop()
    assert proc.returncode == 1, err
    assert "terminate called" not in err and "Traceback" not in err
    assert "stale state" in err and "recording kept" in err
    assert 60 <= names.count("SERVOL") <= 60 + 0.05 * 125 + 3  # stale after 50 ms at 125 Hz (+ a wait of 50 ms)
    assert names[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]


def test_disk_full_stops_the_arm_with_one_line(tmp_path, ci_profile):
    full = tmp_path / "full.mcap"
    os.symlink("/dev/full", full)  # every write fails with ENOSPC
    fake = start_fake(tmp_path)
    try:
        proc = _replay(fake, tmp_path, ci_profile, full, duration=3.0)
        _, err = proc.communicate(timeout=90)
        names = fake.names_once_logged("STOP_SCRIPT")
    finally:
        fake.stop()
    assert proc.returncode == 1, err
    assert "No space left on device" in _one_line(err)
    assert 0 < names.count("SERVOL") < 100 and names[-2:] == ["SERVO_STOP", "STOP_SCRIPT"]


def test_guard_semantics_in_process():
    """The first signal raises once; later ones are counted; deferred() holds one back; the guard
    turns an escaping interrupt, or a run that ended on a signal, into one RunInterrupted line."""
    from hrc_cli import signals

    before = signal.getsignal(signal.SIGTERM)  # SIG_DFL, or what a library (Ray) installed earlier
    with pytest.raises(signals.RunInterrupted) as exc, signals.guard(hint="recording kept: x.mcap"):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler raises here
            raise AssertionError("not interrupted")
        except signals.Interrupted as first:
            assert first.signum == signal.SIGTERM
            os.kill(os.getpid(), signal.SIGINT)  # during "shutdown": only counted
            time.sleep(0.05)
            assert signals._State.later == 1
            raise
    assert str(exc.value) == "interrupted by SIGTERM; the arm was stopped (recording kept: x.mcap)"
    assert signal.getsignal(signal.SIGTERM) == before  # restored

    # held back, then polled (what the control loop does): the run ends normally, the guard reports it
    with pytest.raises(signals.RunInterrupted, match="SIGHUP"), signals.guard(), signals.deferred():
        os.kill(os.getpid(), signal.SIGHUP)
        time.sleep(0.05)
        assert signals.take() == signal.SIGHUP and signals.take() is None

    with pytest.raises(signals.RunInterrupted, match="SIGHUP"), signals.guard():
        with signals.deferred():
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.05)
        raise AssertionError("deferred() must raise at its end")

    with signals.guard(ends_normally=(signal.SIGINT,)), signals.deferred():  # teach: Ctrl+C is the normal end
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert signals.take() == signal.SIGINT
