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
    est = hand.analyse(t, x, f, env, hand.Dither(0.001).frequencies).impedance
    assert est is not None
    assert est[0] == pytest.approx(k, rel=0.05)
    assert est[1] == pytest.approx(d, rel=0.05)
    assert est[2] == pytest.approx(m, abs=0.1)


def test_one_frequency_cannot_separate_stiffness_from_mass():
    t, x, f, env, _ = _hand_run(275.0, 13.8, 1.5)
    assert hand.analyse(t, x, f, env, (3.0,)).impedance is None


def test_no_dither_at_the_handle_measures_nothing():
    t, x, f, env, _ = _hand_run(275.0, 13.8, 0.1)
    assert hand.analyse(t, 0.0 * x, f, env, (3.0, 5.0)).impedance is None
    assert hand.analyse(t, x, f, np.zeros(t.size), (3.0, 5.0)).impedance is None


def test_the_fitted_dither_part_is_the_dither_and_nothing_else():
    t, x, f, env, r = _hand_run(275.0, 13.8, 0.1)
    freqs = hand.Dither(0.001).frequencies
    tremor = 2e-4 * np.sin(2 * math.pi * 10.0 * t)
    resp = x - tremor  # the handle's dither response (here the dither itself)
    slow = 0.01 * np.sin(2 * math.pi * 0.3 * t)
    assert np.max(np.abs(r)) > 1.5e-3
    fitted = hand.analyse(t, slow + resp, f, env, freqs).displacement
    assert np.max(np.abs(fitted - resp)) < 1e-6  # the slow path is not taken for the dither
    kept = hand.analyse(t, slow + tremor, f, env, freqs).displacement
    assert np.max(np.abs(kept)) < 2e-5  # nor a 10 Hz tremor (under 10 % of it)


def test_the_stiffness_used_is_the_median_of_the_plausible_measurements():
    assert hand.stiffness_to_use(None, [], 800.0) == 800.0  # nothing measured: the profile's guess
    assert hand.stiffness_to_use((300.0, 15.0, 0.1), [None, 280.0, 9000.0], 800.0) == pytest.approx(290.0)
    assert hand.stiffness_to_use((20.0, 1.0, 0.0), [], 800.0) == 800.0  # implausible: not used


def test_the_dither_is_off_outside_its_span_and_ramps_in():
    d = hand.Dither(0.001)
    assert d.offset(1.23, d.envelope(0.1)) == 0.0 and d.offset(1.23, d.envelope(0.9)) == 0.0
    assert d.envelope(0.26) == pytest.approx(0.5 - 0.5 * math.cos(math.pi * 0.01 / 0.05))
    assert d.envelope(0.5) == 1.0
