"""`hrc collaborate` learning cycles on the simulation (seed 001 Sec. IV) and `hrc report` on the run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hrc_cli.drivers.sim import operator as operator_module
from hrc_cli.io.profiles import load_profile
from hrc_cli.learn.learner import LearningRates
from hrc_cli.sessions import SessionArgs
from hrc_cli.ui import Ui

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run8(tmp_path_factory, request):
    """The issue's default: 8 cycles on the rod scenario, projection alignment, seed 0 (one run for all tests)."""
    from conftest import run_hrc_here

    out = tmp_path_factory.mktemp("collab") / "rod"
    proc = run_hrc_here("collaborate", "--driver", "sim", "--profile", "rod-groove", "--cycles", "8", "--align",
                   "projection", "--seed", "0", "--json", "-o", str(out), timeout=400)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out, json.loads(proc.stdout)


def test_eight_cycles_meet_the_issue_bars(run8):
    out, summary = run8
    f = summary["final"]
    assert summary["mode"] == "learning" and summary["cycles"] == 8
    assert f["deviation_max_mm"] <= 2.0                      # learned path within 2 mm of the intended one
    assert f["stiffness_ratio_ends_to_middle"] >= 3.0         # stiff in the grooves, compliant in the middle
    assert f["speed_profile_error_max"] <= 0.10               # learned speed within 10 % over the middle 80 %
    assert f["stops_detected"] >= 3                           # the operator stops the robot in cycles 6-8
    per = summary["per_cycle"]
    assert [c["cycle"] for c in per] == list(range(1, 9))
    assert per[4]["mean_nu"] > per[0]["mean_nu"] * 1.2         # the operator sped up over cycles 1-5
    for name in ["summary.json", "policy.json", "learning.npz"] + [f"cycle-{c:02d}.mcap" for c in range(9)]:
        assert (out / name).is_file(), name
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["mode"] == "learning"


def test_the_dither_measures_the_persons_hand_in_every_cycle(run8):
    """The hand stiffness Eq. 13's estimate takes is the person's own (learn/hand.py), not a guess."""
    _, summary = run8
    person = operator_module.OperatorParams.from_profile(load_profile("rod-groove"))
    for c in summary["per_cycle"]:
        h = c["hand"]
        assert h["measured_stiffness"] == pytest.approx(person.stiffness, rel=0.3), c["cycle"]
        assert h["measured_damping"] == pytest.approx(person.damping, rel=0.1), c["cycle"]
        assert h["stiffness_used"] == pytest.approx(person.stiffness, rel=0.1), c["cycle"]
    assert summary["final"]["hand_stiffness"] == summary["per_cycle"][-1]["hand"]["stiffness_used"]


def test_policy_file_and_recordings(run8):
    from hrc_cli.io.recording import read_recording
    from hrc_cli.learn.policy import load_policy

    out, _ = run8
    pol = load_policy(out / "policy.json")
    assert pol.cycles == 8 and pol.skill["task"] == "rod-cycles"
    traj = pol.trajectory(dt=0.01)
    assert len(traj) > 10 and traj.duration < pol.tau          # learned to go faster than the demonstration
    rec = read_recording(out / "cycle-08.mcap")
    for topic in ("/tcp/pose", "/tcp/wrench", "/reference/pose", "/control/state", "/learning/state",
                  "/operator/intended_pose"):
        assert topic in rec.topics(), topic


def test_stops_in_cycles_six_to_eight_halt_the_robot(run8):
    """The planned stops: while the temporal learning is suspended the TCP comes to rest, then resumes."""
    out, _ = run8
    d = np.load(out / "learning.npz")
    for c in (6, 7, 8):
        speed, stopped, t = d[f"c{c:02d}_speed"], d[f"c{c:02d}_stopped"], d[f"c{c:02d}_t"]
        mid = stopped & (t - t[0] > 1.0)
        assert mid.any(), c
        assert speed[mid].min() < 0.01, c
        last = np.flatnonzero(mid)[-1]
        assert speed[last:].max() > 0.05, c                     # moving again afterwards


def test_pushing_against_the_tangent_stops_and_resumes_and_is_not_learned(tmp_path, monkeypatch):
    """``[push]`` (the person holds the object and pushes 12 N against its motion 3.5 s into cycles 1-2,
    seed 3: with the 0.25 N demonstration dead band the demonstration lasts 12.5 s instead of 10.4 s, a push
    at 3 s came at u = 0.26 instead of 0.31 and, unsuspended, moved nu_c by only -0.013: the test could not
    tell suspension from none)."""
    import hrc_cli.sessions.learning as session
    from hrc_cli.learn import learner

    pushes: list[operator_module.PushingOperator] = []
    real = operator_module.operator_from_profile

    def keep(profile, **kw):
        op = real(profile, **kw)
        pushes.append(op)
        return op

    calls = []
    real_learn = learner.learn_cycle

    def spy(policy, cyc, method, rates, **kw):
        calls.append((policy, cyc))
        return real_learn(policy, cyc, method, rates, **kw)

    monkeypatch.setattr(operator_module, "operator_from_profile", keep)
    monkeypatch.setattr(session, "learn_cycle", spy)
    prof = tmp_path / "push.toml"
    prof.write_text('extends = "rod-groove"\n[push]\nat = 3.5\nforce = 12.0\nduration = 1.0\n')
    args = SessionArgs(profile=load_profile(str(prof)), driver="sim", out_dir=tmp_path / "push", ui=Ui(quiet=True),
                       seed=3, cycles=2)
    summary = session.run(args)
    d = np.load(tmp_path / "push" / "learning.npz")
    op = pushes[0]
    assert isinstance(op, operator_module.PushingOperator)
    for c in (1, 2):
        t, speed = d[f"c{c:02d}_t"], d[f"c{c:02d}_speed"]
        t_on, t_off = op.log[c]
        i_on = np.searchsorted(t, t_on)
        assert speed[i_on] > 0.05, "the robot was moving when the push began"
        held = (t >= t_on + 0.3) & (t < t_off)
        assert speed[held].max() < 0.01, f"cycle {c}: TCP speed {speed[held].max():.4f} m/s 0.3 s after the push"
        after = (t > t_off) & (t < t_off + 1.5)
        assert speed[after].max() > 0.05, f"cycle {c}: the robot did not resume"
    assert summary["per_cycle"][0]["stops"] >= 1
    # the speed profile is not learned from the stopped part: compare with the same cycle learned without suspension
    policy, cyc = calls[0]
    rates = LearningRates.from_profile(args.profile)
    learned, diag = real_learn(policy, cyc, "projection", rates)
    assert diag["suspended"].any()
    no_suspend = LearningRates(**{**rates.__dict__, "stop_fraction": 0.0})
    naive, _ = real_learn(policy, cyc, "projection", no_suspend)
    sel = diag["suspended"]
    before = policy.tables().nu_c[sel]
    kept = float(np.max(np.abs(learned.tables().nu_c[sel] - before)))
    dragged = float(np.min(naive.tables().nu_c[sel] - before))
    print(f"suspended phases: |change of nu_c| <= {kept:.3f}; without suspension down to {dragged:.3f}")
    assert kept < 0.04
    assert dragged < -0.05 and abs(dragged) > 2.5 * kept  # a stop would have dragged nu_c down (held: a short stop)


PUSH_AT, PUSH_N, PUSH_S = 3.0, 20.0, 1.0


@pytest.fixture(scope="module")
def run14_push(tmp_path_factory):
    """14 cycles, seed 0, and in every cycle the person pushes 20 N against the motion 3 s in, for 1 s."""
    from conftest import run_hrc_here

    base = tmp_path_factory.mktemp("push14")
    prof = base / "push.toml"
    prof.write_text(f'extends = "rod-groove"\n[push]\nat = {PUSH_AT}\nforce = {PUSH_N}\nduration = {PUSH_S}\n')
    out = base / "run"
    proc = run_hrc_here("collaborate", "--driver", "sim", "--profile", str(prof), "--cycles", "14", "--seed", "0", "--json",
                   "-o", str(out), timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out, json.loads(proc.stdout)


def test_a_20_n_push_stops_the_robot_within_0_3_s_in_every_cycle(run14_push):
    out, summary = run14_push
    d = np.load(out / "learning.npz")
    for c in range(1, 15):
        t, speed = d[f"c{c:02d}_t"], d[f"c{c:02d}_speed"]
        on = t[0] + PUSH_AT  # the person's clock starts with the cycle
        assert speed[np.searchsorted(t, on)] > 0.1, f"cycle {c}: not moving when the push began"
        held = (t >= on + 0.3) & (t < on + PUSH_S)
        assert speed[held].max() < 0.01, f"cycle {c}: {speed[held].max():.3f} m/s 0.3 s into the push"
        assert speed[(t > on + PUSH_S) & (t < on + PUSH_S + 1.5)].max() > 0.05, f"cycle {c}: did not resume"
        assert summary["per_cycle"][c - 1]["stops"] >= 1


def test_nu_c_does_not_wind_up_over_14_cycles(run14_push):
    """Eq. 11 integrates the person's force where the path is at rest and no nu_c can help (the paper's
    rule on seed 0: max nu_c 1.71 -> 1.87 over cycles 10-14, still rising; tests/test_learn_speed.py shows
    the mechanism). The gated rule levels off once the person stops speeding up (cycle 5)."""
    out, summary = run14_push
    d = np.load(out / "learning.npz")
    top = np.array([d[f"c{c:02d}_grid_nu_c"].max() for c in range(1, 15)])
    from hrc_cli.sessions.learning_control import SpeedScaling

    nu_max = SpeedScaling.from_profile(load_profile("rod-groove")).nu_max
    print("max nu_c per cycle:", np.round(top, 2))
    assert top.max() < 0.75 * nu_max
    assert top[13] - top[9] < 0.1
    assert summary["final"]["nu_c_max"] == pytest.approx(d["final_nu_c"].max(), rel=0.01)


def test_every_cycle_reports_all_three_alignments_and_the_effort(run14_push):
    """Seed 001 Fig. 4's distance measure for each method on the same cycles, and the person's effort."""
    _, summary = run14_push
    f = summary["final"]
    assert set(f["alignment"]) == {"projection", "dtw", "phase"}
    a = f["alignment"]
    print(f"Fig. 4 distance measure (mm, mean of 14 cycles): {a}; align ms p50: {f['align_ms_p50']}")
    assert abs(a["projection"] - a["dtw"]) <= 0.2 * a["dtw"]  # the paper: projection ~ DTW
    assert a["phase"] > 1.3 * max(a["projection"], a["dtw"])    # same-phase pairing lags along the path
    for c in summary["per_cycle"]:
        assert c["alignment"]["projection"] > 0 and c["align_ms"]["dtw"] > 0
        assert c["effort_mean_n"] > 0.5 and c["effort_impulse_ns"] > c["effort_mean_n"] * 0.5 * c["duration_s"]
    assert len(f["effort_mean_n"]) == 14


@pytest.mark.parametrize("case", ["negative-stiffness", "leaves-workspace", "unknown-kind"])
def test_bad_profiles_are_one_line_errors(tmp_path, hrc, case):
    body = {
        "negative-stiffness": "[stiffness]\nk_min = -100.0\n",
        "leaves-workspace": "[collaborate]\narch_height = 0.9\n",
        "unknown-kind": '[collaborate]\nkind = "rod-cycle"\n',
    }[case]
    prof = tmp_path / f"{case}.toml"
    prof.write_text(f'extends = "{Path(__file__).resolve().parents[1] / "profiles" / "rod-groove.toml"}"\n{body}')
    proc = hrc("collaborate", "--driver", "sim", "--profile", str(prof), "--cycles", "1", "-o", str(tmp_path / "o"))
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("hrc: error:"), proc.stderr
    assert "Traceback" not in proc.stderr
    expected = {"negative-stiffness": ["k_min"], "leaves-workspace": ["workspace"],
                "unknown-kind": ["[collaborate].kind", "unknown scenario kind 'rod-cycle'", "rod-cycles"]}[case]
    assert all(e in lines[0] for e in expected), lines[0]


def test_policy_of_another_skill_is_refused(tmp_path, hrc, run8):
    out, _ = run8
    data = json.loads((out / "policy.json").read_text())
    data["skill"]["task"] = "curtain-wall"
    data["skill"]["name"] = "curtain-wall-demo"
    other = tmp_path / "other.policy.json"
    other.write_text(json.dumps(data))
    proc = hrc("collaborate", "--driver", "sim", "--profile", "rod-groove", "--cycles", "1", "--skill", str(other),
               "-o", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "learned for skill 'curtain-wall-demo'" in proc.stderr and "Traceback" not in proc.stderr


def test_report_on_the_run(run8, hrc, tmp_path):
    out, _ = run8
    figs = tmp_path / "figs"
    proc = hrc("report", str(out), "-o", str(figs), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout)
    assert res["mode"] == "learning"
    assert len(res["cycles"]) == 8
    for name in ("fig4_alignment.png", "fig4_deviation.png", "fig5_positions.png", "fig6_speed_factor.png",
                 "fig7_variances.png", "fig8_gains.png"):
        assert (figs / name).is_file() and (figs / name).stat().st_size > 1000, name


def test_report_on_an_old_run_says_why_fig4_is_missing(run8, hrc, tmp_path):
    import shutil

    out, _ = run8
    old = tmp_path / "old"
    shutil.copytree(out, old, ignore=shutil.ignore_patterns("*.mcap"))
    with np.load(old / "learning.npz") as arr:
        kept = {k: arr[k] for k in arr.files if "_kappa_" not in k}  # as written before the session kept them
    np.savez_compressed(old / "learning.npz", **kept)
    proc = hrc("report", str(old), "-o", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "no Fig. 4 alignment figure" in proc.stderr and not (tmp_path / "figs" / "fig4_alignment.png").exists()


def test_learned_motion_replays(run8, hrc, tmp_path):
    out, summary = run8
    assert summary["files"]["learned_skill"].endswith("learned-skill.json")
    proc = hrc("replay", str(out / "learned-skill.json"), "--driver", "sim", "--profile", "rod-groove", "--json",
               "-o", str(tmp_path / "replay.mcap"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "replay.mcap").is_file()


def test_rod_scenario_on_another_task_is_a_one_line_error(hrc, tmp_path):
    proc = hrc("collaborate", "--driver", "sim", "--profile", "default", "--cycles", "1", "-o", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "needs the rod task" in proc.stderr
