"""The person's hand impedance from the robot's dither (hrc_cli/learn/hand.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrc_cli.learn import hand


def _hand_run(k: float, d: float, m: float, seed: int = 0, dt: float = 0.002, seconds: float = 6.0):
    """A spring-damper-mass hand held against a position-controlled handle that carries the dither
    over the middle of the run, plus the person's own slow lateral intention and sensor noise:
    ``F = K (h - x) + D (h_dot - x_dot) - M x_ddot``."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, dt)
    dither = hand.Dither(0.001)
    u = t / seconds
    r = np.array([dither.offset(ti, dither.envelope(ui)) for ti, ui in zip(t, u, strict=True)])
    slow = 0.004 * np.sin(2 * math.pi * 0.3 * t + 0.4)      # the path's own lateral motion (m)
    intend = 0.003 * np.sin(2 * math.pi * 0.5 * t + 1.0)    # the person's intention, not the robot's
    x = slow + r + 2e-4 * np.sin(2 * math.pi * 10.0 * t)    # + tremor-driven motion at 10 Hz
    xd, xdd = np.gradient(x, dt), np.gradient(np.gradient(x, dt), dt)
    hd = np.gradient(slow + intend, dt)
    f = k * (slow + intend - x) + d * (hd - xd) - m * xdd + rng.normal(0.0, 0.05, t.size)
    env = np.array([dither.envelope(ui) for ui in u])
    return t, x - slow, f, env, r


@pytest.mark.parametrize(("k", "d", "m"), [(275.0, 13.8, 0.1), (800.0, 40.0, 1.5), (120.0, 6.0, 0.0)])
def test_the_dither_measures_the_hands_stiffness_damping_and_mass(k, d, m):
    t, x, f, env, _ = _hand_run(k, d, m)
    est = hand.hand_impedance(t, x, f, env, hand.Dither(0.001).frequencies)
    assert est is not None
    assert est[0] == pytest.approx(k, rel=0.05)
    assert est[1] == pytest.approx(d, rel=0.05)
    assert est[2] == pytest.approx(m, abs=0.1)


def test_one_frequency_cannot_separate_stiffness_from_mass():
    t, x, f, env, _ = _hand_run(275.0, 13.8, 1.5)
    assert hand.hand_impedance(t, x, f, env, (3.0,)) is None


def test_no_dither_at_the_handle_measures_nothing():
    t, x, f, env, _ = _hand_run(275.0, 13.8, 0.1)
    assert hand.hand_impedance(t, 0.0 * x, f, env, (3.0, 5.0)) is None
    assert hand.hand_impedance(t, x, f, np.zeros(t.size), (3.0, 5.0)) is None


def test_remove_takes_the_dither_out_and_keeps_the_slow_path():
    t, x, _, env, r = _hand_run(275.0, 13.8, 0.1)
    e = np.tile([0.0, 0.6, 0.8], (t.size, 1))  # the dither's direction
    slow = np.column_stack([0.01 * np.sin(2 * math.pi * 0.3 * t), 0.02 * t, np.full(t.size, 0.5)])
    freqs = hand.Dither(0.001).frequencies
    resp = x - 2e-4 * np.sin(2 * math.pi * 10.0 * t)  # the handle's dither response (here the dither itself)
    out = hand.remove(t, slow + resp[:, None] * e, resp, e, env, freqs)
    assert np.max(np.abs(r)) > 1.5e-3
    assert np.max(np.abs(out - slow)) < 1e-6  # the dither is gone, the rest untouched
    tremor = 2e-4 * np.sin(2 * math.pi * 10.0 * t)
    kept = hand.remove(t, slow + tremor[:, None] * e, tremor, e, env, freqs)
    assert np.max(np.abs(kept - slow - tremor[:, None] * e)) < 2e-5  # what is not the dither stays (10 % of the tremor)


def test_the_stiffness_used_is_the_median_of_the_plausible_measurements():
    assert hand.stiffness_to_use(None, [], 800.0) == 800.0  # nothing measured: the profile's guess
    assert hand.stiffness_to_use((300.0, 15.0, 0.1), [None, 280.0, 9000.0], 800.0) == pytest.approx(290.0)
    assert hand.stiffness_to_use((20.0, 1.0, 0.0), [], 800.0) == 800.0  # implausible: not used


def test_the_dither_is_off_outside_its_span_and_ramps_in():
    d = hand.Dither(0.001)
    assert d.offset(1.23, d.envelope(0.1)) == 0.0 and d.offset(1.23, d.envelope(0.9)) == 0.0
    assert d.envelope(0.26) == pytest.approx(0.5 - 0.5 * math.cos(math.pi * 0.01 / 0.05))
    assert d.envelope(0.5) == 1.0
