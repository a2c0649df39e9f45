"""`hrc collaborate --intent impulse` end to end on the sim, its report, and its failure modes."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from hrc_cli.control.loop import ControlLoop
from hrc_cli.control.safety import SafetyLimits
from hrc_cli.drivers.base import Arm, ArmState
from hrc_cli.errors import DeviceError
from hrc_cli.intent.impulse import ImpulseClassifier
from hrc_cli.motion.stitch import DEFAULT_TAUS, Stitcher
from hrc_cli.motion.trajectory import Trajectory
from hrc_cli.sessions.impulse import IntentDriver, summarize


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from tests.conftest import run_hrc

    out = tmp_path_factory.mktemp("impulse")
    proc = run_hrc("collaborate", "--driver", "sim", "--profile", "curtain-wall-intent", "--intent", "impulse",
                   "--runs", "1", "--seed", "3", "-o", str(out), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out, json.loads(proc.stdout)


def test_curved_scenario_run(run_dir):
    out, result = run_dir
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mode"] == "impulse" and result["mode"] == "impulse"
    assert summary["scenario"] == "intent-curved"
    run = summary["runs"][0]
    # the paper's curved transport: 3 accelerate, 8 decelerate, 7 constant intentions
    codes = [s["code"] for s in run["per_segment"]]
    assert (codes.count(1), codes.count(-1), codes.count(0)) == (3, 8, 7)
    assert summary["segment_accuracy"] == 1.0
    assert summary["hausdorff_mean_m"] < 0.0005          # Eq. 13, executed -> tau 1.0 trajectory
    assert summary["detection_delay_mean_s"] < 0.15
    assert summary["standstill_false_accel"] == 0
    assert run["finished"] and run["goal_error_m"] < 0.002
    for name in ("run-00.mcap", "run-00-intent.png", "run-00-path.png", "run-00-intent.npz"):
        assert (out / name).stat().st_size > 0
    assert result["runs"][0]["figures"] == ["run-00-intent.png", "run-00-path.png"]


def test_report_of_the_run_and_of_its_recording(run_dir, tmp_path):
    from tests.conftest import run_hrc

    out, _ = run_dir
    proc = run_hrc("report", str(out), "-o", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    rep = json.loads(proc.stdout)
    assert rep["mode"] == "impulse" and rep["segment_accuracy"] == 1.0
    assert (tmp_path / "run-00-intent.png").exists()
    proc = run_hrc("report", str(out / "run-00.mcap"), "-o", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    sec = json.loads(proc.stdout)["sections"]["intention timeline"]
    assert sec["samples"] > 1000 and sec["rejected"] == 0
    assert sec["agreement_with_recorded_truth"] > 0.7
    assert sec["agreement_with_recorded_estimate"] > 0.99   # offline == what the loop estimated
    assert (tmp_path / "run-00-intention.png").exists()


def test_bad_intent_key_is_one_line_exit_2(tmp_path):
    from tests.conftest import REPO, run_hrc

    prof = tmp_path / "bad.toml"
    prof.write_text(f'extends = "{REPO / "profiles" / "curtain-wall-intent.toml"}"\n[intent]\nimpulse_threshold = -1.0\n')
    proc = run_hrc("collaborate", "--profile", str(prof), "--intent", "impulse", "-o", str(tmp_path / "r"))
    assert proc.returncode == 2
    assert "[intent].impulse_threshold" in proc.stderr and "Traceback" not in proc.stderr


class _FakeArm(Arm):
    """A kinematic arm whose F/T sensor reports ``n_wrench`` values (6 is a full sensor)."""

    def __init__(self, n_wrench: int = 6) -> None:
        self.n = n_wrench
        self.t = 0.0
        self.pos = np.zeros(3)
        self.rng = np.random.default_rng(0)

    period = 0.002

    def start(self) -> None: ...
    def teach_mode(self, enabled: bool) -> None: ...
    def speed(self, lin_vel, ang_vel) -> None: ...
    def stop(self) -> None: ...
    def close(self) -> None: ...

    def state(self) -> ArmState:
        noise = self.rng.normal(0.0, 0.3, self.n)  # a live sensor: the watchdog stops on a frozen one
        return ArmState(self.t, self.pos.copy(), np.array([0, 0, 0, 1.0]), np.zeros(3), np.zeros(3), noise)

    def servo_pose(self, pos, quat) -> None:
        self.pos = np.asarray(pos, float)

    def wait_period(self) -> None:
        self.t += self.period


def _stitcher() -> Stitcher:
    t = np.linspace(0.0, 1.0, 501)
    trajs = {c: Trajectory(t * tau, np.outer(t, [0.1, 0.0, 0.0]), None, {"tau": tau}) for c, tau in DEFAULT_TAUS.items()}
    return Stitcher(trajs)


def test_missing_ft_channel_fails_at_start(monkeypatch, tmp_path):
    import hrc_cli.drivers as drivers
    from hrc_cli.io.profiles import load_profile
    from hrc_cli.sessions import SessionArgs
    from hrc_cli.sessions import impulse as session
    from hrc_cli.ui import Ui

    arm = _FakeArm(n_wrench=3)
    monkeypatch.setattr(drivers, "open_arm", lambda *a, **k: arm)
    args = SessionArgs(profile=load_profile("curtain-wall-intent"), driver="ur", out_dir=tmp_path, ui=Ui(quiet=True))
    with pytest.raises(DeviceError, match="missing F/T channel: got 3 wrench values"):
        session.run(args)
    assert arm.t == 0.0 and not list(tmp_path.glob("*.mcap"))   # nothing moved, nothing recorded
    drv = IntentDriver(ImpulseClassifier(), _stitcher())
    with pytest.raises(DeviceError, match="missing F/T channel"):
        drv.observe(SimpleNamespace(state=arm.state()))
    assert drv.clf.samples == 0


def test_nobody_pushing_the_arm_stays_at_the_start():
    drv = IntentDriver(ImpulseClassifier(), _stitcher())
    arm = _FakeArm()
    loop = ControlLoop(arm, SafetyLimits(), mode="servo", speed_scaling=drv.observe, after_step=[drv.after_step],
                       record_ground_truth=False)
    res = loop.run(drv, duration=0.5)
    data = drv.arrays()
    assert res.samples >= 250 and not drv.started
    assert np.all(data["progress"] == 0.0) and np.all(data["est"] != 1)
    assert np.allclose(arm.pos, 0.0)


def test_summarize_averages_runs():
    assert summarize([])["n_runs"] == 0
    r = {"segments": 18, "segments_recognised": 18, "sample_accuracy": 1.0, "detection_delay_mean_s": 0.08,
         "standstill_false_accel": 0, "hausdorff_m": 2e-4, "classifier_us_p50": 10.0, "rejected": {"rejected": 2},
         "finished": True}
    s = summarize([r, {**r, "segments_recognised": 17, "hausdorff_m": 4e-4}])
    assert s["segment_accuracy"] == pytest.approx(35 / 36)
    assert s["hausdorff_mean_m"] == pytest.approx(3e-4) and s["hausdorff_max_m"] == pytest.approx(4e-4)
    assert s["rejected_samples"] == 4
