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
    from tests.conftest import run_hrc_here

    out = tmp_path_factory.mktemp("impulse")
    proc = run_hrc_here("collaborate", "--driver", "sim", "--profile", "curtain-wall-intent", "--intent", "impulse",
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
    assert summary["rule"] == "template"
    # the arm follows the stitched path (the profile's compliance is off): only servo tracking is left
    assert summary["hausdorff_reference_max_m"] < 0.001
    # Eq. 13 to the path the person intended, matched within settle_s in time: the headline number
    assert 0.0 < summary["hausdorff_intended_mean_m"] < 0.1
    assert run["hausdorff_intended_symmetric_m"] >= run["hausdorff_intended_m"]
    assert run["detection_delay_p50_s"] <= run["detection_delay_p95_s"] <= run["detection_delay_max_s"]
    assert summary["detection_delay_max_s"] == run["detection_delay_max_s"]
    assert run["finished"]
    for name in ("run-00.mcap", "run-00-intent.png", "run-00-path.png", "run-00-intent.npz"):
        assert (out / name).stat().st_size > 0
    assert result["runs"][0]["figures"] == ["run-00-intent.png", "run-00-path.png"]


def test_report_of_the_run_and_of_its_recording(run_dir, tmp_path):
    from tests.conftest import run_hrc_here

    out, _ = run_dir
    proc = run_hrc_here("report", str(out), "-o", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    rep = json.loads(proc.stdout)
    assert rep["mode"] == "impulse" and rep["segment_accuracy"] == json.loads((out / "summary.json").read_text())["segment_accuracy"]
    assert (tmp_path / "run-00-intent.png").exists()
    proc = run_hrc_here("report", str(out / "run-00.mcap"), "-o", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    sec = json.loads(proc.stdout)["sections"]["intention timeline"]
    assert sec["samples"] > 1000 and sec["rejected"] == 0
    assert sec["agreement_with_recorded_truth"] > 0.7
    assert sec["agreement_with_recorded_estimate"] > 0.99   # offline == what the loop estimated
    assert (tmp_path / "run-00-intention.png").exists()


def test_report_replays_a_recording_with_the_rule_its_run_used(tmp_path):
    """A run with ``--rule level`` (the profile says template): the recording names its rule, and the
    offline replay uses it, so it reproduces the loop's estimate (with the profile's rule it would not)."""
    from tests.conftest import run_hrc_here

    proc = run_hrc_here("collaborate", "--driver", "sim", "--profile", "curtain-wall-intent", "--intent", "impulse",
                        "--rule", "level", "--runs", "1", "--seed", "3", "-o", str(tmp_path / "run"), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    proc = run_hrc_here("report", str(tmp_path / "run" / "run-00.mcap"), "-o", str(tmp_path / "rep"), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    sec = json.loads(proc.stdout)["sections"]["intention timeline"]
    assert sec["rule"] == "level"
    assert sec["agreement_with_recorded_estimate"] > 0.99


def test_bad_intent_key_is_one_line_exit_2(tmp_path):
    from tests.conftest import REPO, run_hrc_here

    prof = tmp_path / "bad.toml"
    prof.write_text(f'extends = "{REPO / "profiles" / "curtain-wall-intent.toml"}"\n[intent]\nimpulse_threshold = -1.0\n')
    proc = run_hrc_here("collaborate", "--profile", str(prof), "--intent", "impulse", "-o", str(tmp_path / "r"))
    assert proc.returncode == 2
    assert "[intent].impulse_threshold" in proc.stderr and "Traceback" not in proc.stderr


def test_a_real_arm_needs_a_skill_and_says_so_before_connecting(tmp_path):
    """The scripted demonstration belongs to the simulation's world: a UR run must be given its skill
    (nothing listens on the address: the error comes before any connection)."""
    from tests.conftest import run_hrc_here

    proc = run_hrc_here("collaborate", "--driver", "ur", "--host", "127.0.0.1", "--profile", "curtain-wall-intent",
                   "--intent", "impulse", "-o", str(tmp_path / "r"))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "--skill FILE" in proc.stderr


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
    from hrc_cli.drivers.sim.world import SimWorld
    from hrc_cli.io.profiles import load_profile
    from hrc_cli.io.skillfile import save_skill
    from hrc_cli.motion.dmp import CartesianDMP, DmpParams
    from hrc_cli.sessions import SessionArgs
    from hrc_cli.sessions import impulse as session
    from hrc_cli.ui import Ui

    profile = load_profile("curtain-wall-intent")
    skill = tmp_path / "skill.json"  # a real arm runs a given skill: here the sim's demonstration, fitted
    save_skill(skill, CartesianDMP.fit(SimWorld(profile).demonstration(), DmpParams.from_profile(profile)))
    arm = _FakeArm(n_wrench=3)
    monkeypatch.setattr(drivers, "open_arm", lambda *a, **k: arm)
    args = SessionArgs(profile=profile, driver="ur", out_dir=tmp_path, ui=Ui(quiet=True), skill=skill)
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
         "standstill_false_accel": 0, "hausdorff_intended_m": 2e-3, "hausdorff_reference_m": 2e-4,
         "classifier_us_p50": 10.0, "rejected": {"rejected": 2}, "finished": True,
         "per_segment": [{"delay_s": d} for d in (0.01, 0.02, 0.03)]}
    s = summarize([r, {**r, "segments_recognised": 17, "hausdorff_intended_m": float("nan"), "hausdorff_reference_m": 4e-4,
                       "per_segment": [{"delay_s": 0.04}, {"delay_s": 0.10}, {"delay_s": None}]}])
    assert s["segment_accuracy"] == pytest.approx(35 / 36)
    assert s["hausdorff_reference_mean_m"] == pytest.approx(3e-4) and s["hausdorff_reference_max_m"] == pytest.approx(4e-4)
    assert s["hausdorff_intended_mean_m"] == pytest.approx(2e-3) and s["hausdorff_intended_max_m"] == pytest.approx(2e-3)
    assert s["rejected_samples"] == 4
    # pooled over the runs' detected changes 10, 20, 30, 40, 100 ms (the missed one left out)
    assert s["changes_detected"] == 5
    assert s["detection_delay_p50_s"] == pytest.approx(0.03)
    assert s["detection_delay_p95_s"] == pytest.approx(0.04 + 0.8 * 0.06)   # linear between the 4th and 5th
    assert s["detection_delay_max_s"] == pytest.approx(0.10)


def test_delay_percentiles_of_known_changes():
    from hrc_cli.intent.scoring import score

    dt = 0.001
    t = np.arange(1000) * dt
    truth = np.repeat([1, 0, -1, 0, 1], 200)           # a change every 200 ms (and the start at 0)
    lag = [0, 10, 30, 50, 90]                         # samples (ms) before the estimate follows each segment
    est = truth.copy()
    for k, n in enumerate(lag):
        est[200 * k:200 * k + n] = truth[200 * k - 1] if k else 0  # still the previous intention
    sc = score(t, truth, est, np.ones(t.size, bool), settle_s=0.1)
    delays = [seg["delay_s"] for seg in sc["per_segment"]]
    assert delays == pytest.approx([0.0, 0.010, 0.030, 0.050, 0.090])
    assert sc["detection_delay_mean_s"] == pytest.approx(0.036)
    assert sc["detection_delay_p50_s"] == pytest.approx(0.030)
    assert sc["detection_delay_p95_s"] == pytest.approx(0.050 + 0.8 * 0.040)
    assert sc["detection_delay_max_s"] == pytest.approx(0.090)


def _line_run(codes_est: np.ndarray, truth: np.ndarray, segment: np.ndarray, dt: float):
    """A run on a straight 0.2 m path: the arm executes exactly what ``codes_est`` says (ideal servo)."""
    t = np.linspace(0.0, 2.0, 1001)
    trajs = {c: Trajectory(t * tau, np.outer(t, [0.1, 0.0, 0.0]), None, {"tau": tau}) for c, tau in DEFAULT_TAUS.items()}
    st = Stitcher(trajs, blend_s=0.1)
    n = truth.size
    pos, prog = np.empty((n, 3)), np.empty(n)
    go = False
    for i in range(n):
        go = go or segment[i] >= 0
        p = st.step(dt, int(codes_est[i]), go=go)
        pos[i], prog[i] = p.pos, p.progress
    data = {"t": np.arange(n) * dt, "pos": pos, "est": codes_est, "truth": truth.astype(float),
            "segment": segment.astype(float), "progress": prog}
    return data, st


def _timeline(dt: float):
    # rest 0.2 s, then accelerate 0.6 s, constant 0.6 s, decelerate 0.8 s, rest (segment -2)
    durations = [(0, 0.2, -1), (1, 0.6, 0), (0, 0.6, 1), (-1, 0.8, 2), (0, 0.8, -2)]
    truth = np.concatenate([np.full(round(d / dt), c) for c, d, _ in durations])
    segment = np.concatenate([np.full(round(d / dt), k) for _, d, k in durations])
    return truth, segment


def test_hausdorff_to_the_intended_path_fails_on_a_wrong_intention():
    from hrc_cli.sessions.impulse import intended_trajectory, score_run

    dt = 0.002
    truth, segment = _timeline(dt)
    wrong = np.where(truth == 1, -1, truth)           # reads the acceleration as a deceleration
    data, st = _line_run(wrong, truth, segment, dt)
    reference = st.arrays[0]["pos"]
    intended = intended_trajectory(st, data["t"], data["truth"], data["segment"])
    sc = score_run(data, reference, 0.15, st.end, intended)
    # on the path by construction: the old number cannot see it (0.1 mm: half the 0.2 mm reference grid)
    assert sc["hausdorff_reference_m"] <= 1.01e-4 and sc["hausdorff_reference_symmetric_m"] <= 1.01e-4
    # 0.6 s at rate 1/1.3 instead of 1/0.7 is 0.6 * (1/0.7 - 1/1.3) * 0.1 m/s ≈ 40 mm behind, less
    # the ±150 ms window at the intended 0.14 m/s (21 mm): ≈ 19 mm
    assert sc["hausdorff_intended_m"] > 0.015 and sc["hausdorff_intended_symmetric_m"] >= sc["hausdorff_intended_m"]
    assert sc["segments_recognised"] == 2 and sc["segments"] == 3

    right, _ = _line_run(truth, truth, segment, dt)
    ok = score_run(right, reference, 0.15, st.end, intended_trajectory(st, right["t"], right["truth"], right["segment"]))
    assert ok["hausdorff_intended_m"] < 1e-9 and ok["segments_recognised"] == 3
    late = np.concatenate([[0] * 40, truth[:-40]])      # every intention read 80 ms late
    slow, _ = _line_run(late, truth, segment, dt)
    lag = score_run(slow, reference, 0.15, st.end, intended_trajectory(st, slow["t"], slow["truth"], slow["segment"]))
    assert 0.0 < lag["hausdorff_intended_m"] < 0.001    # a reaction inside the 150 ms window costs little


def test_hausdorff_to_the_intended_path_is_na_without_the_truth():
    from hrc_cli.sessions.impulse import intended_trajectory, score_run

    dt = 0.002
    truth, segment = _timeline(dt)
    data, st = _line_run(truth, truth, segment, dt)
    data["truth"] = np.full(truth.size, np.nan)       # a real arm: nobody knows what the person meant
    data["segment"] = np.full(truth.size, np.nan)
    intended = intended_trajectory(st, data["t"], data["truth"], data["segment"])
    assert intended is None
    sc = score_run(data, st.arrays[0]["pos"], 0.15, st.end, intended)
    assert np.isnan(sc["hausdorff_intended_m"]) and sc["hausdorff_reference_m"] <= 1.01e-4
    assert "segments" not in sc


def test_hausdorff_timed_by_hand():
    from hrc_cli.motion.metrics import hausdorff, hausdorff_timed

    a = np.array([[0.0], [1.0], [2.0], [3.0]])
    ta = np.array([0.0, 1.0, 2.0, 3.0])
    b = np.array([[0.0], [0.0], [1.0], [2.0], [3.0]])   # the same points, one second later
    tb = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    assert hausdorff(a, b) == 0.0                      # Eq. 13 sees the same set
    assert hausdorff_timed(a, ta, b, tb, 0.0) == 1.0   # same time: 1 m apart
    assert hausdorff_timed(a, ta, b, tb, 1.0) == 0.0   # a second's slack finds each point
    assert hausdorff_timed(a, ta, b, tb, 0.5, symmetric=True) == 1.0
    assert hausdorff_timed(b[4:], tb[4:], a, ta, 0.0) == 0.0  # no a at t = 4 s: the nearest in time (3 m at 3 s)
    assert hausdorff_timed(a, ta, b, tb, 1e9) == hausdorff(a, b)
    with pytest.raises(ValueError):
        hausdorff_timed(a, ta, b, tb[:-1], 0.1)


def test_rule_option_selects_the_papers_rule_and_rejects_a_misspelling(tmp_path):
    from tests.conftest import run_hrc_here

    bad = run_hrc_here("collaborate", "--profile", "curtain-wall-intent", "--intent", "impulse", "--rule", "papr",
                       "-o", str(tmp_path / "bad"))
    assert bad.returncode == 2 and "--rule" in bad.stderr
    from hrc_cli.intent.impulse import ImpulseParams
    from hrc_cli.io.profiles import load_profile

    assert ImpulseParams.from_profile(load_profile("curtain-wall-intent")).rule == "template"
