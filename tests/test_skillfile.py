"""Skill files: round trip gives identical rollouts; bad files are one clear InputError."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_dmp import GOAL, bump_demo

from hrc_cli.errors import InputError
from hrc_cli.io.skillfile import load_skill, save_skill
from hrc_cli.motion.dmp import CartesianDMP, DmpParams


@pytest.fixture(scope="module")
def dmp() -> CartesianDMP:
    d = CartesianDMP.fit(bump_demo(), DmpParams.make(n_basis=30, phase_end=0.02))
    d.info["fit_time"] = 0.01
    return d


def test_round_trip_identical_rollouts(tmp_path, dmp: CartesianDMP) -> None:
    path = tmp_path / "s.json"
    doc = save_skill(path, dmp)
    assert doc["format"] == "hrc-skill" and doc["version"] == 1
    text = json.loads(path.read_text())
    assert text["dmp"]["params"]["n_basis"] == 30 and len(text["dmp"]["weights_pos"]) == 30
    assert text["fit"]["pos_rmse_m"] == pytest.approx(dmp.info["pos_rmse"])
    assert text["demo"]["source"] == "test"
    back = load_skill(path)
    assert back.params == dmp.params
    kw = {"goal_pos": GOAL + 0.03, "start_quat": [0.0, 0.0, 0.1, 1.0], "tau": 2.0, "dt": 0.004}
    a, b = dmp.rollout(**kw), back.rollout(**kw)
    assert np.array_equal(a.pos, b.pos) and np.array_equal(a.quat, b.quat)
    sa, sb = dmp.stepper(tau=2.5), back.stepper(tau=2.5)
    for _ in range(200):
        assert sa.step(0.002, 0.9) == sb.step(0.002, 0.9)
    assert back.info["pos_rmse"] == pytest.approx(dmp.info["pos_rmse"])


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.update(format="something-else"), "not an hrc skill file"),
        (lambda d: d.update(version=2), "unsupported skill file version 2"),
        (lambda d: d.pop("dmp"), "missing 'dmp'"),
        (lambda d: d["dmp"].pop("weights_pos"), "missing dmp key 'weights_pos'"),
        (lambda d: d["dmp"].update(weights_pos=[[1.0, 2.0]]), "weights must be 30 x 3"),
        (lambda d: d["dmp"].update(tau=-1.0), "tau must be"),
        (lambda d: d["dmp"]["params"].update(n_basis="many"), "malformed skill file"),
        (lambda d: d["dmp"]["params"].update(colour="red"), "unknown DMP parameters: colour"),
        (lambda d: d["dmp"].update(goal_pos=[1.0, None, 2.0]), "malformed skill file"),
        (lambda d: d["dmp"].update(centres=[0.5] * 30), "centres do not match"),
    ],
)
def test_malformed_skill_is_one_input_error(tmp_path, dmp: CartesianDMP, mutate, message) -> None:
    path = tmp_path / "s.json"
    save_skill(path, dmp)
    doc = json.loads(path.read_text())
    mutate(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message) as exc:
        load_skill(path)
    assert str(path) in str(exc.value)


def test_not_json_missing_and_directory(tmp_path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_skill(bad)
    with pytest.raises(InputError, match="not found"):
        load_skill(tmp_path / "none.json")
    with pytest.raises(InputError, match="directory"):
        load_skill(tmp_path)
    lst = tmp_path / "list.json"
    lst.write_text("[1, 2]")
    with pytest.raises(InputError, match="expected a JSON object"):
        load_skill(lst)
