"""Demonstration files: CSV and MCAP load to the same Trajectory; malformed CSV is one InputError."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_dmp import bump_demo

from hrc_cli.errors import InputError
from hrc_cli.io.demo import load_demo, save_csv, save_trajectory
from hrc_cli.motion import quaternion as Q

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "recordings" / "curtain-wall-demo"


def test_shipped_demo_csv_and_mcap_agree() -> None:
    a = load_demo(SHIPPED.with_suffix(".csv"))
    assert np.allclose(a.pos[0], [-0.126751, -0.630049, 0.510334], atol=1e-9)
    assert np.allclose(a.pos[-1], [0.142561, -0.62661, 0.510393], atol=1e-9)
    assert a.quat is not None and len(a) > 500
    b = load_demo(SHIPPED.with_suffix(".mcap"))
    assert b.meta["topic"] == "/tcp/pose" and not b.meta["warnings"]
    assert np.allclose(a.t, b.t, atol=1e-8) and np.allclose(a.pos, b.pos, atol=1e-8)
    assert Q.angle_between(a.quat, b.quat).max() < 1e-6


def test_shipped_demo_is_human_like() -> None:
    d = load_demo(SHIPPED.with_suffix(".csv"))
    v = np.linalg.norm(np.gradient(d.pos, d.t, axis=0), axis=1)
    moving = np.flatnonzero(v > 0.02)
    assert abs(d.pos[-1, 2] - d.pos[0, 2]) < 1e-4  # z: 0.06 mm net
    assert (d.pos[:, 2] - d.pos[0, 2]).max() > 0.005  # but lifted on the way
    peak = int(np.argmax(v))
    assert d.t[moving[0]] < d.t[peak] < 0.5 * (d.t[moving[0]] + d.t[moving[-1]])  # asymmetric: peak early
    assert Q.angle_between(d.quat[0], d.quat[-1]) > np.deg2rad(5)  # orientation change
    hf = d.pos[2:] - 2 * d.pos[1:-1] + d.pos[:-2]
    assert np.abs(hf).max() > 1e-6  # tremor present


def test_csv_position_only_and_extra_columns(tmp_path) -> None:
    p = tmp_path / "d.csv"
    p.write_text("# comment\nT, X, Y, Z, force\n1,0,0,0,5\n1.1,0.1,0,0,5\n\n1.2,0.2,0,0,5\n1.3,0.3,0.1,0,5\n")
    d = load_demo(p)
    assert d.quat is None and d.t[0] == 0.0 and d.pos[-1, 1] == pytest.approx(0.1)


def test_csv_round_trip(tmp_path) -> None:
    demo = bump_demo()
    p = tmp_path / "r.csv"
    save_csv(p, demo)
    back = load_demo(p)
    assert np.allclose(back.pos, demo.pos, atol=1e-9) and np.allclose(back.quat, demo.quat, atol=1e-8)


def test_trajectory_mcap_round_trip(tmp_path) -> None:
    demo = bump_demo()
    demo.meta["phase"] = np.linspace(1, 0.01, len(demo))
    p = tmp_path / "r.mcap"
    save_trajectory(p, demo)
    back = load_demo(p)  # no /tcp/pose: falls back to /reference/pose with a warning
    assert any("/reference/pose" in w for w in back.meta["warnings"])
    assert np.allclose(back.pos, demo.pos, atol=1e-9)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty CSV"),
        ("0,0,0,0\n1,1,1,1\n", "missing column.*first line must be a header"),
        ("t,x,y\n0,0,0\n", "missing column.*z"),
        ("t,x,y,z,qx,qy\n" + "0,0,0,0,0,0\n" * 4, "all four of qx,qy,qz,qw"),
        ("t,x,y,z\n0,0,0,0\n1,0,0\n", r"d.csv:3: expected 4 values, got 3"),
        ("t,x,y,z\n0,0,0,0\n1,a,0,0\n", r"d.csv:3: not a number"),
        ("t,x,y,z\n0,0,0,0\n1,nan,0,0\n", r"d.csv:3: NaN"),
        ("t,x,y,z\n0,0,0,0\n1,0,0,0\n", "2 samples; a demonstration needs at least 4"),
        ("t,x,y,z\n0,0,0,0\n1,0,0,0\n1,0,0,0\n2,0,0,0\n", "time stamps must increase strictly .sample 3"),
        ("t,x,y,z,qx,qy,qz,qw\n" + "".join(f"{i},0,0,0,0,0,0,{int(i != 2)}\n" for i in range(5)), "quaternion of zero length"),
        ("t,t,x,y,z\n", "duplicate column"),
    ],
)
def test_malformed_csv(tmp_path, text, message) -> None:
    p = tmp_path / "d.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=message):
        load_demo(p)


def test_wrong_paths(tmp_path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_demo(tmp_path / "none.csv")
    with pytest.raises(InputError, match="directory"):
        load_demo(tmp_path)
    (tmp_path / "d.txt").write_text("x")
    with pytest.raises(InputError, match=r"expected \.csv or \.mcap"):
        load_demo(tmp_path / "d.txt")
    (tmp_path / "d.mcap").write_bytes(b"garbage")
    with pytest.raises(InputError, match="not an MCAP"):
        load_demo(tmp_path / "d.mcap")
