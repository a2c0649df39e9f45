"""`hrc sweep`: strict specs, cells keyed by their settings, local vs Ray identical, resume, failures."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import osmesa_missing

from hrc_cli.io.demo import load_demo
from hrc_cli.io.profiles import load_profile
from hrc_cli.io.recording import read_recording
from hrc_cli.io.skillfile import save_skill
from hrc_cli.motion.dmp import CartesianDMP, DmpParams
from hrc_cli.sweep.cells import expand
from hrc_cli.sweep.results import metric
from hrc_cli.sweep.runner import run_sweep
from hrc_cli.sweep.spec import load_spec
from hrc_cli.ui import Ui

REPO = Path(__file__).resolve().parents[1]
METRICS = ["tracking_rms_m", "tracking_max_m", "final_error_m", "samples", "clamped_steps"]


@pytest.fixture(scope="module")
def skill(tmp_path_factory) -> Path:
    """The rod-groove skill, fitted from the shipped teach recording."""
    prof = load_profile("rod-groove")
    path = tmp_path_factory.mktemp("skill") / "rod.json"
    save_skill(path, CartesianDMP.fit(load_demo(REPO / "recordings" / "rod-teach.mcap"), DmpParams.from_profile(prof)))
    return path


def _spec(tmp: Path, skill: Path, body: str, *, options: str = "", name: str = "spec.toml") -> Path:
    path = tmp / name
    profile = "" if "profile =" in options else 'profile = "rod-groove"\n'
    path.write_text(
        f'command = "replay"\nmetrics = {json.dumps(METRICS)}\n[options]\nskill = "{skill}"\n{profile}'
        f"{options}\n[axes]\n{body}\n"
    )
    return path


SIX = 'seed = {start = 0, stop = 3}\ntau = [4.0, 5.0]'  # 6 short replay cells (4-5 s of motion each)


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def test_local_and_ray_backends_give_identical_cells(skill, tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'hrc-cli[cluster]')")
    spec = load_spec(_spec(tmp_path, skill, SIX, options="record = true"))
    local = run_sweep(spec, tmp_path / "local", Ui(quiet=True), jobs=2)
    ray = run_sweep(spec, tmp_path / "ray", Ui(quiet=True), jobs=2, ray="local")
    assert local["cells"] == ray["cells"] == 6 and not local["failures"] and not ray["failures"]
    assert ray["backend"]["name"] == "ray" and local["backend"]["name"] == "local"
    a, b = _rows(tmp_path / "local"), _rows(tmp_path / "ray")
    assert [r["status"] for r in a] == ["ok"] * 6
    for ra, rb in zip(a, b, strict=True):
        assert {k: ra[k] for k in ("cell", "seed", "tau", *METRICS)} == {k: rb[k] for k in ("cell", "seed", "tau", *METRICS)}
    assert len({r["tracking_rms_m"] for r in a}) > 1  # the cells differ from each other
    for r in a:
        key = r["cell"]
        sa = json.loads((tmp_path / "local" / "cells" / key / "summary.json").read_text())
        sb = json.loads((tmp_path / "ray" / "cells" / key / "summary.json").read_text())  # written by the driver
        for k in ("samples", "duration_s", "tracking_rms_m", "tracking_max_m", "final_error_m", "start", "goal", "recording"):
            assert sa[k] == sb[k], k
        # the recording stays on the Ray worker (here the same machine) unless --fetch-recordings
        assert (tmp_path / "local" / "cells" / key / "replay.mcap").exists()
        assert not (tmp_path / "ray" / "cells" / key / "replay.mcap").exists()
        rec_b = json.loads((tmp_path / "ray" / "cells" / key / "result.json").read_text())
        ta = read_recording(tmp_path / "local" / "cells" / key / "replay.mcap").trajectory()
        tb = read_recording(Path(rec_b["worker_dir"]) / "replay.mcap").trajectory()
        np.testing.assert_array_equal(ta.pos, tb.pos)
        np.testing.assert_array_equal(ta.t, tb.t)


def test_cell_keys_depend_on_settings_only(skill, tmp_path):
    a = expand(load_spec(_spec(tmp_path, skill, "seed = [0, 1]\ntau = [4.0]", name="a.toml")))
    b = expand(load_spec(_spec(tmp_path, skill, "tau = [4.0]\nseed = [1, 0]", name="b.toml")))
    assert sorted(c.key for c in a) == sorted(c.key for c in b) and len({c.key for c in a}) == 2
    # an override is part of the settings; so is the content of the skill file (not its path)
    c = expand(load_spec(_spec(tmp_path, skill, "seed = [0]\ntau = [4.0]", options='"operator.follow_stiffness" = 90.0')))
    assert c[0].key not in {x.key for x in a}
    assert c[0].settings["profile_data"]["operator"]["follow_stiffness"] == 90.0
    moved = tmp_path / "moved.json"
    moved.write_bytes(skill.read_bytes())
    d = expand(load_spec(_spec(tmp_path, moved, "seed = [0]\ntau = [4.0]", name="d.toml")))
    assert d[0].key == next(x.key for x in a if x.axes["seed"] == 0)
    changed = json.loads(skill.read_text())
    changed["tau"] = changed.get("tau", 1.0) * 1.01
    moved.write_text(json.dumps(changed))
    e = expand(load_spec(_spec(tmp_path, moved, "seed = [0]\ntau = [4.0]", name="e.toml")))
    assert e[0].key != d[0].key


def test_a_failing_cell_is_recorded_and_the_sweep_goes_on(skill, tmp_path, hrc_main):
    spec = _spec(tmp_path, skill, '"safety.max_tcp_speed" = [0.5, 9.0]', options="tau = 4.0")
    code, out, err = hrc_main("sweep", str(spec), "-o", str(tmp_path / "s"), "--jobs", "2", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["cells"] == 2 and len(doc["failures"]) == 1 and doc["ok"] == 1
    (bad, fail), = doc["failures"].items()
    assert fail["axes"] == {"safety.max_tcp_speed": 9.0}
    assert "[safety].max_tcp_speed: must be <= 5.0" in fail["error"] and "\n" not in fail["error"]
    rows = {r["safety.max_tcp_speed"]: r for r in _rows(tmp_path / "s")}
    assert rows["9.0"]["status"] == "failed" and rows["9.0"]["tracking_rms_m"] == "nan"
    assert rows["0.5"]["status"] == "ok" and float(rows["0.5"]["tracking_rms_m"]) < 2e-3
    sweep_json = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert bad in sweep_json["failures"] and sweep_json["versions"]["hrc"]
    # a rerun runs only the failed cell again
    code, out, err = hrc_main("sweep", str(spec), "-o", str(tmp_path / "s"), "--json")
    assert code == 0 and json.loads(out)["ran"] == [bad]


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_keeps_finished_cells_stops_the_workers_and_a_rerun_runs_only_the_missing(skill, tmp_path, sig):
    spec = _spec(tmp_path, skill, SIX)
    out = tmp_path / "s"
    env = dict(os.environ, HRC_DEBUG="")
    proc = subprocess.Popen([sys.executable, "-m", "hrc_cli", "sweep", str(spec), "-o", str(out), "--jobs", "1"],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while len(list(out.glob("cells/*/result.json"))) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no cell finished in time"
            time.sleep(0.2)
        workers = _children(proc.pid)
        assert workers, "the local backend started no worker process"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "sweep interrupted" in err and "Traceback" not in err
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "a worker outlived the sweep"
    kept = {p.parent.name for p in out.glob("cells/*/result.json")}
    assert 2 <= len(kept) < 6
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["interrupted"] and len(doc["missing"]) == 6 - len(kept)
    again = run_sweep(load_spec(spec), out, Ui(quiet=True), jobs=2)
    assert set(again["ran"]) == set(doc["missing"]) and again["reused"] == len(kept) and not again["missing"]
    assert [r["status"] for r in _rows(out)] == ["ok"] * 6


@pytest.mark.slow
def test_a_collaborate_cell_runs_the_learning_session(tmp_path):
    spec = tmp_path / "c.toml"
    spec.write_text('command = "collaborate"\nmetrics = ["final.deviation_max_mm", "per_cycle.-1.mean_nu"]\n'
                    '[options]\nprofile = "rod-groove"\ncycles = 1\n[axes]\nalign = ["projection"]\n')
    doc = run_sweep(load_spec(spec), tmp_path / "s", Ui(quiet=True), jobs=1)
    assert not doc["failures"], doc["failures"]
    (row,) = _rows(tmp_path / "s")
    assert 0 < float(row["final.deviation_max_mm"]) < 10 and float(row["per_cycle.-1.mean_nu"]) > 0.5
    cell = tmp_path / "s" / "cells" / row["cell"]
    assert (cell / "cycle-01.mcap").exists() and (cell / "policy.json").exists()
    assert json.loads((cell / "summary.json").read_text())["files"]["policy"] == "policy.json"  # relative: same on any node


def test_metric_paths():
    s = {"final": {"a": 1.5}, "per_cycle": [{"nu": 1.0}, {"nu": 2.0}], "flag": True}
    assert metric(s, "final.a") == 1.5 and metric(s, "per_cycle.-1.nu") == 2.0 and metric(s, "per_cycle.0.nu") == 1.0
    assert metric(s, "final.b") is None and metric(s, "per_cycle.5.nu") is None and metric(s, "flag.x") is None


@pytest.mark.parametrize(
    ("body", "options", "message"),
    [
        ("seed = [0]\nspeed = [1]", "", "axes.speed: unknown option of 'replay'"),
        ("seed = [0]", "cycles = 2", "options.cycles: unknown option of 'replay'"),
        ('"operator.stifness" = [1.0]', "", "axes.operator.stifness: the profile has no setting 'operator.stifness'"),
        ('"operatr.stiffness" = [1.0]', "", "the profile has no table [operatr]"),
        ('"operator.stiffness" = ["soft"]', "", "axes.operator.stiffness[0]: operator.stiffness is a number in the profile"),
        ("seed = [0, 0.5]", "", "axes.seed[1]: expected an integer"),
        ("seed = {start = 0, stop = 0}", "", "axes.seed: the range 0..0 (step 1) is empty"),
        ("seed = {start = 0, end = 3}", "", "axes.seed: unknown range key(s) end"),
        ("seed = []", "", "axes.seed: an axis needs at least one value"),
        ("seed = [1, 1]", "", "axes.seed: has repeated values"),
        ("tau = [-1.0]", "", "axes.tau[0]: must be >= 0.001"),
        ("goal = [[1.0, 2.0]]", "", "axes.goal[0]: expected 3 finite numbers"),
        ("seed = [0]", 'driver = "ur"', "options.driver: sweeps run on the simulation only"),
        ("seed = [0]", "seed = 1", "axes.seed: is also a fixed option"),
        ("seed = [0]", 'profile = "nope"', "options.profile: profile not found: nope"),
    ],
)
def test_strict_spec_errors_name_the_key(skill, tmp_path, hrc_main, body, options, message):
    spec = _spec(tmp_path, skill, body, options=options)
    code, _, err = hrc_main("sweep", str(spec), "-o", str(tmp_path / "s"))
    assert code == 2 and message in err and str(spec) in err and "Traceback" not in err, err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('command = "teach"\nmetrics = ["a"]', "command: must be one of collaborate, replay, intent eval"),
        ('command = "replay"\nmetrics = ["a"]\nmetric = 1', "metric: unknown key"),
        ('command = "replay"\nmetrics = []', "metrics: expected a non-empty list"),
        ('command = "replay"\nmetrics = ["a"]', "options.skill: missing (required by 'replay')"),
        ('command = "replay"\nmetrics = ["a"]\n[options]\nskill = "nope.json"', "options.skill: not found"),
        ('command = "collaborate"\nmetrics = ["a"]\n[axes]\nalign = ["dwt"]', "axes.align[0]: must be one of projection, dtw, phase"),
        ('command = "collaborate"\nmetrics = ["a"]\n[axes]\nprofile = ["slots"]', "axes.profile: the profile cannot be an axis"),
        ('command = "collaborate"\nmetrics = ["a"\n', "not valid TOML"),
        ('command = "collaborate"\nmetrics = ["seed"]\n[axes]\nseed = [0]', "metrics: 'seed' is already a column"),
    ],
)
def test_strict_spec_errors_top_level(tmp_path, hrc_main, text, message):
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    code, _, err = hrc_main("sweep", str(spec), "-o", str(tmp_path / "s"))
    assert code == 2 and message in err, err


def test_missing_ray_is_one_line_with_the_install_hint(skill, tmp_path, hrc_main, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    spec = _spec(tmp_path, skill, "seed = [0]")
    code, _, err = hrc_main("sweep", str(spec), "-o", str(tmp_path / "s"), "--ray", "auto")
    assert code == 2 and "--ray needs Ray" in err and "pip install" in err and "[cluster]'" in err
    assert len(err.strip().splitlines()) == 1


TINY_RENDER = """
[render]
width = 48
height = 36

[worker]
duration_range = [0.6, 0.8]
"""


def test_intent_record_render_on_ray_writes_the_same_episodes(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'hrc-cli[cluster]')")
    prof = tmp_path / "tiny.toml"
    prof.write_text(f'extends = "{REPO / "profiles" / "slots.toml"}"\n{TINY_RENDER}')
    env = dict(os.environ, HRC_DEBUG="", MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    outs = {}
    for name, extra in (("local", ["--jobs", "2"]), ("ray", ["--ray", "local", "--jobs", "2"])):
        argv = [sys.executable, "-m", "hrc_cli", "intent", "record", "--render", "-n", "4", "--seed", "3",
                "-o", str(tmp_path / name), "--profile", str(prof), "--json", *extra]
        outs[name] = subprocess.run(argv, capture_output=True, text=True, cwd=REPO, env=env, timeout=300)
        if osmesa_missing(outs[name]):
            pytest.skip("OSMesa not installed (apt-get install -y libosmesa6)")
        assert outs[name].returncode == 0, outs[name].stderr[-2000:]
        assert json.loads(outs[name].stdout)["files"] == 4
    files = sorted(p.name for p in (tmp_path / "local").glob("*.mcap"))
    assert files == sorted(p.name for p in (tmp_path / "ray").glob("*.mcap")) and len(files) == 4
    for f in files:  # rendering is deterministic: the files written by the driver are the same bytes
        assert (tmp_path / "local" / f).read_bytes() == (tmp_path / "ray" / f).read_bytes(), f


def test_ray_option_of_intent_record_needs_render(hrc_main):
    code, _, err = hrc_main("intent", "record", "--ray", "local", "-n", "2", "-o", "/nonexistent/x")
    assert code == 2 and "--ray spreads the rendering: it needs --render" in err


def test_intent_eval_cells_evaluate_the_model(tmp_path):
    pytest.importorskip("torch", reason="torch is not installed (the lstm extra)")
    from conftest import run_hrc_here

    data, model = tmp_path / "d", tmp_path / "m.pt"
    out = run_hrc_here("intent", "record", "-n", "40", "-o", str(data), "--seed", "2")
    assert out.returncode == 0, out.stderr[-2000:]
    out = run_hrc_here("intent", "train", str(data), "--holdout", "12", "--epochs", "2", "-o", str(model))
    assert out.returncode == 0, out.stderr[-2000:]
    spec = tmp_path / "e.toml"
    spec.write_text('command = "intent eval"\nmetrics = ["accuracy.100%", "n_motions"]\n'
                    f'[options]\nmodel = "{model}"\ndata = "{data}"\n[axes]\nstride = [5, 7]\n')
    doc = run_sweep(load_spec(spec), tmp_path / "s", Ui(quiet=True), jobs=2)
    assert not doc["failures"], doc["failures"]
    rows = {r["stride"]: r for r in _rows(tmp_path / "s")}
    assert set(rows) == {"5", "7"}
    for k, r in rows.items():
        assert json.loads((tmp_path / "s" / "cells" / r["cell"] / "summary.json").read_text())["stride"] == int(k)
    for r in rows.values():
        assert float(r["n_motions"]) == 12 and 0.0 <= float(r["accuracy.100%"]) <= 1.0


def test_sweep_help_imports_no_heavy_module():
    code = ("import sys\nfrom hrc_cli.cli import main\ntry:\n    main(['sweep', '--help'])\nexcept SystemExit:\n    pass\n"
            "sys.stderr.write('LOADED ' + ' '.join(m for m in ('numpy', 'mujoco', 'matplotlib', 'ray', 'torch') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert "Usage:" in out.stdout and out.stderr.rsplit("LOADED", 1)[1].split() == []


@pytest.mark.parametrize("path", sorted((REPO / "profiles" / "sweeps").glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_sweep_specs_are_valid(path):
    cells = expand(load_spec(path))
    assert cells and len({c.key for c in cells}) == len(cells)


def test_a_remote_cell_gets_its_inputs_as_bytes_and_sends_its_files_back(skill, tmp_path):
    """What a Ray task does, in-process: inputs unpacked on the node, files (recordings on request) returned."""
    from hrc_cli.sweep.cells import pack_inputs, remote_cell

    (cell,) = expand(load_spec(_spec(tmp_path, skill, "seed = [1]", options="tau = 4.0")))
    blobs = pack_inputs([cell])
    assert list(blobs) == [cell.inputs["skill"]] and blobs[cell.inputs["skill"]]["files"] == {"rod.json": skill.read_bytes()}
    res = remote_cell(cell.key, cell.settings, cell.inputs, True, blobs)
    assert res.ok, res.error
    assert set(res.files) == {"summary.json", "replay.mcap"} and Path(res.worker_dir).name == cell.key
    assert json.loads(res.files["summary.json"])["skill"].endswith(f"{cell.inputs['skill']}/rod.json")  # the node's copy
    res2 = remote_cell(cell.key, cell.settings, cell.inputs, False, blobs)
    assert set(res2.files) == {"summary.json"} and res2.summary["tracking_rms_m"] == res.summary["tracking_rms_m"]


def test_figure_axes_carry_units():
    """A profile axis gets its declared unit, a metric the unit its name ends in; nothing is invented."""
    from hrc_cli.sweep.results import axis_label

    assert axis_label("operator.stiffness") == "operator.stiffness (N/m)"
    assert axis_label("intent.person.transition_s") == "intent.person.transition_s (s)"
    assert axis_label("final.deviation_max_mm") == "final.deviation_max_mm (mm)"
    assert axis_label("detection_delay_p95_s") == "detection_delay_p95_s (s)"
    assert axis_label("seed") == "seed" and axis_label("segment_accuracy") == "segment_accuracy"


def test_figures_of_equal_values_over_seeds(tmp_path):
    """Three seeds with the same value 0.7: their mean is an ulp above it, and the spread is zero, not
    a negative error bar (matplotlib refuses one, which ended a 72-cell sweep in an internal error)."""
    from hrc_cli.sweep.results import write_figures

    rows = [{"status": "ok", "seed": s, "intent.rule": r, "segment_accuracy": 0.7}
            for s in range(3) for r in ("template", "level")]
    paths = write_figures(tmp_path, {"seed": [0, 1, 2], "intent.rule": ["template", "level"]}, ["segment_accuracy"], rows)
    assert len(paths) == 2 and all(p.stat().st_size > 0 for p in paths)
