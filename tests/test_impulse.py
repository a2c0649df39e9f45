"""Eq. 11 case by case, the phases of Fig. 4, bad samples, missing channels, offline classification."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hrc_cli.errors import DeviceError, InputError
from hrc_cli.intent.impulse import (
    ACCELERATE,
    CONSTANT,
    DECELERATE,
    ImpulseClassifier,
    ImpulseParams,
    classify_recording,
    classify_series,
    eq11,
)
from hrc_cli.io.profiles import load_profile

TH = 6.0


@pytest.mark.parametrize(
    ("v_df", "v_f", "expected"),
    [
        (+10.0, +5.0, ACCELERATE),   # v·df > 0 and v·f > 0 -> accelerate
        (+10.0, -5.0, DECELERATE),   # v·df > 0 and v·f < 0 -> decelerate (easing a pull)
        (-10.0, +5.0, DECELERATE),   # v·df < 0 -> decelerate
        (-10.0, -5.0, DECELERATE),
        (+3.0, +5.0, CONSTANT),      # v·df ~ 0 -> constant
        (-3.0, -5.0, CONSTANT),
        (0.0, 0.0, CONSTANT),
        (+TH, +5.0, CONSTANT),       # at the threshold: still ~0
        (-TH, +5.0, CONSTANT),
        (+TH + 1e-6, 1e-3, ACCELERATE),
        (+TH + 1e-6, 0.0, DECELERATE),  # v·f not > 0
    ],
)
def test_eq11_truth_table(v_df, v_f, expected):
    assert eq11(v_df, v_f, TH) == expected


def test_eq11_force_threshold():
    assert eq11(10.0, 1.0, TH, force_threshold=2.0) == DECELERATE
    assert eq11(10.0, 3.0, TH, force_threshold=2.0) == ACCELERATE


def _sample(t, force, vel, torque=(0.0, 0.0, 0.0)):
    return SimpleNamespace(t=t, wrench=np.array([*force, *torque], dtype=float), lin_vel=np.array(vel, dtype=float))


def _run(clf, rate, f0=5.0, vel=(0.1, 0.0, 0.0), n=200, dt=0.002, t0=0.0):
    """Force along +x with the given rate for n samples; returns the last estimate."""
    est = None
    for k in range(n):
        t = t0 + k * dt
        est = clf.update(_sample(t, (f0 + rate * k * dt, 0.0, 0.0), vel))
    return est


@pytest.mark.parametrize(
    ("rate", "f0", "vel", "expected"),
    [
        (+20.0, 5.0, (0.1, 0.0, 0.0), ACCELERATE),
        (-20.0, 15.0, (0.1, 0.0, 0.0), DECELERATE),
        (0.0, 5.0, (0.1, 0.0, 0.0), CONSTANT),
        (+20.0, -15.0, (0.1, 0.0, 0.0), DECELERATE),   # pulling (f·v < 0) but easing off
        (-20.0, -5.0, (-0.1, 0.0, 0.0), ACCELERATE),   # moving along -x, push along -x growing
    ],
)
def test_streaming_classifier_follows_eq11_in_operation(rate, f0, vel, expected):
    clf = ImpulseClassifier(ImpulseParams(operation_speed=0.05))
    est = _run(clf, rate, f0=f0, vel=vel)
    assert est.phase == "operation"
    assert est.code == expected
    assert est.valid


def test_phases_of_fig4():
    clf = ImpulseClassifier(ImpulseParams(operation_speed=0.25, stop_speed=0.005))
    dt = 0.002
    # (until t s, force rate N/s, speed m/s along +x)
    script = [(0.2, 0.0, 0.0), (0.4, 20.0, 0.0), (0.44, 20.0, 0.2), (0.5, 20.0, 0.3), (0.8, -20.0, 0.1),
              (1.0, -20.0, 0.0), (1.6, 0.0, 0.0)]
    f, t, seen = 0.0, 0.0, {}
    for until, rate, speed in script:
        while t < until - 1e-9:
            est = clf.update(_sample(t, (f, 0.0, 0.0), (speed, 0.0, 0.0)))
            f += rate * dt
            t += dt
        seen[until] = (est.phase, est.code)
        if until == 1.0:
            f = 0.0  # let go
    assert seen[0.2] == ("standstill", CONSTANT)      # standing, nobody pushes: no motion wanted
    assert seen[0.4] == ("initiation", ACCELERATE)    # a rising push starts it (direction from the force)
    assert seen[0.44] == ("initiation", ACCELERATE)   # still slower than 0.25 m/s
    assert seen[0.5] == ("operation", ACCELERATE)     # faster: operation, Eq. 11
    assert seen[0.8] == ("termination", DECELERATE)   # slower again while pulling back
    assert seen[1.0] == ("termination", DECELERATE)   # stopped but still pulling: not yet standstill
    assert seen[1.6] == ("standstill", CONSTANT)      # let go: standstill


def test_no_false_acceleration_while_standing_still_with_noise():
    clf = ImpulseClassifier()
    rng = np.random.default_rng(0)
    codes = []
    for k in range(5000):
        f = rng.normal(0.0, 0.5, 3)
        codes.append(clf.update(_sample(k * 0.002, f, rng.normal(0, 1e-4, 3))).code)
    assert ACCELERATE not in codes


def test_debounce_ignores_a_short_spike():
    clf = ImpulseClassifier(ImpulseParams(operation_speed=0.05, hold_s=0.1))
    _run(clf, 0.0, n=200)
    est = _run(clf, 60.0, n=25, t0=0.4)             # 50 ms of rising force: shorter than hold_s
    assert est.raw == ACCELERATE and est.code == CONSTANT


def test_nan_and_saturated_samples_are_rejected_and_counted():
    clf = ImpulseClassifier(ImpulseParams(operation_speed=0.05, saturation_force=100.0))
    before = _run(clf, 20.0, n=200)
    assert before.code == ACCELERATE
    x_before = list(clf.kf._x)
    bad = [
        _sample(0.5, (np.nan, 0, 0), (0.1, 0, 0)),
        _sample(0.502, (5.0, 0, 0), (np.nan, 0, 0)),
        _sample(0.504, (5.0, 0, 0), (0.1, 0, 0), torque=(0.0, np.inf, 0.0)),
        _sample(0.506, (150.0, 0, 0), (0.1, 0, 0)),
        _sample(0.508, (5.0, -100.0, 0), (0.1, 0, 0)),
        _sample(0.510, (5.0, 0, 0), (0.1, 0, 0), torque=(40.0, 0, 0)),
    ]
    for s in bad:
        est = clf.update(s)
        assert not est.valid
        assert est.code == before.code          # held, never classified
    assert clf.kf._x == x_before                # the filter never saw them
    assert clf.rejected_nan == 3 and clf.rejected_saturated == 3
    assert clf.counters()["rejected"] == 6 and clf.counters()["samples"] == 206


@pytest.mark.parametrize(
    ("wrench", "vel", "match"),
    [
        (None, (0, 0, 0), "missing F/T channel: got no wrench"),
        (np.zeros(3), (0, 0, 0), "missing F/T channel: got 3 wrench values"),
        (np.zeros(6), (0, 0), "missing TCP velocity channel"),
        (np.zeros(6), None, "missing TCP velocity channel"),
    ],
)
def test_missing_channel_fails_at_start(wrench, vel, match):
    clf = ImpulseClassifier()
    with pytest.raises(DeviceError, match=match):
        clf.update(SimpleNamespace(t=0.0, wrench=wrench, lin_vel=vel))
    assert clf.samples == 0


def test_classify_series_and_recording():
    dt = 0.002
    t = np.arange(0.0, 2.0, dt)
    f = np.where(t < 1.0, 2.0 + 20.0 * t, 22.0 - 20.0 * (t - 1.0))
    w = np.zeros((t.size, 6))
    w[:, 0] = f
    v = np.tile([0.1, 0.0, 0.0], (t.size, 1))
    out = classify_series(t, w, v, ImpulseParams(operation_speed=0.05))
    assert out["intention"][(t > 0.2) & (t < 1.0)].tolist().count(ACCELERATE) > 0.95 * np.sum((t > 0.2) & (t < 1.0))
    assert np.all(out["intention"][t > 1.2] == DECELERATE)
    rec = SimpleNamespace(streams={
        "/tcp/wrench": {"t": t, "force": w[:, :3], "torque": w[:, 3:]},
        "/tcp/twist": {"t": t[::2], "linear": v[::2], "angular": np.zeros((t[::2].size, 3))},
    })
    out2 = classify_recording(rec, ImpulseParams(operation_speed=0.05))
    assert np.array_equal(out2["intention"], out["intention"])
    with pytest.raises(InputError, match="no /tcp/wrench"):
        classify_recording(SimpleNamespace(streams={"/tcp/twist": rec.streams["/tcp/twist"]}))
    with pytest.raises(InputError, match="missing F/T channel"):
        classify_series(t, w[:, :3], v)


def test_params_from_profile(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text("[intent]\nimpulse_threshold = 4.0\noperation_speed = 0.1\n[intent.kalman]\nq_force = 50.0\n")
    params = ImpulseParams.from_profile(load_profile(p))
    assert params.impulse_threshold == 4.0 and params.operation_speed == 0.1 and params.kalman.q_force == 50.0
    p.write_text("[intent]\nforce_sign = 2.0\n")
    with pytest.raises(InputError, match=r"\[intent\]\.force_sign"):
        ImpulseParams.from_profile(load_profile(p))
    p.write_text("[intent]\nstop_speed = 0.5\noperation_speed = 0.1\n")
    with pytest.raises(InputError, match="stop_speed"):
        ImpulseParams.from_profile(load_profile(p))
