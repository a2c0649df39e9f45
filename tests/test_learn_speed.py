"""Speed scaling and temporal learning (seed 001 Eqs. 2-4, 11-12, 14)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrc_cli.learn.speed import (
    PhaseClock,
    human_speed_factor,
    sigm,
    speed_factor,
    speed_variance_update,
    stop_mask,
    temporal_update,
)


def test_sigmoid_of_eq4():
    assert sigm(0.0, 3.0) == pytest.approx(0.5)
    assert sigm(1.0, 2.0) == pytest.approx(1 / (1 + math.exp(-2)))
    assert sigm(1e6, 1.0) == pytest.approx(1.0)
    assert np.allclose(sigm(np.array([-1e6, 0.0]), 1.0), [0.0, 0.5])


def test_human_speed_factor_by_hand():
    f = np.array([3.0, 4.0, 0.0])          # |F| = 5 N
    t_p = np.array([1.0, 0.0, 0.0])        # F . t_p = 3 N
    m = np.array([0.0, 0.0, 2.0])          # |M| = 2 N m, M . t_r = 2
    t_r = np.array([0.0, 0.0, 1.0])
    nu = human_speed_factor(f, m, t_p, t_r, nu_p=0.1, nu_o=0.05, a=1.0, force_deadband=1.0, torque_deadband=0.0)
    want = 0.1 * (1 / (1 + math.exp(-4.0))) * 3.0 + 0.05 * (1 / (1 + math.exp(-2.0))) * 2.0
    assert nu == pytest.approx(want)
    # pushing against the tangent gives a negative contribution
    assert human_speed_factor(-f, m * 0, t_p, t_r, nu_p=0.1, nu_o=0.0, a=1.0) < 0


def test_speed_factor_clamps_to_zero_and_ceiling():
    assert speed_factor(1.0, -2.5) == 0.0
    assert speed_factor(1.0, 0.5) == 1.5
    assert speed_factor(1.0, 5.0, nu_max=3.0) == 3.0


def test_phase_clock_integrates_stops_and_restarts():
    clock = PhaseClock(tau=2.0, phase_end=0.01)
    for _ in range(100):
        clock.step(0.01, 1.0)           # 1 s at nu = 1: s = exp(-alpha * 0.5)
    assert clock.s == pytest.approx(math.exp(-clock.alpha_x * 0.5))
    s_stop = clock.s
    for _ in range(50):
        clock.step(0.01, 0.0)           # stopped: the phase holds
    assert clock.s == s_stop
    for _ in range(200):
        clock.step(0.01, 1.0)
    assert clock.done and clock.s == pytest.approx(0.01)


def test_temporal_update_by_hand_and_suspension():
    nu_c = np.array([1.0, 1.0, 1.0])
    nu_l = np.array([1.2, 0.1, 1.0])
    nu_prev = np.array([1.1, 1.0, 1.0])
    nu_h = np.array([0.2, -0.9, 0.0])
    new = temporal_update(nu_c, nu_l, nu_prev, nu_h, 0.5, suspended=np.array([False, True, False]))
    # Eq. 12: delta = nu_l - nu_{l-1} + nu_h = 0.1 + 0.2 = 0.3; Eq. 11: 1 + 0.5 * 0.3
    assert np.allclose(new, [1.15, 1.0, 1.0])
    first = temporal_update(nu_c, nu_l, None, nu_h, 0.5)   # first cycle: delta = nu_h
    assert np.allclose(first, [1.1, 0.55, 1.0])


def test_speed_variance_update_eq14():
    sig = speed_variance_update(np.array([0.0, 0.04]), np.array([0.2, 0.0]), 0.5, suspended=np.array([False, True]))
    assert np.allclose(sig, [0.5 * (0.0 + 0.5 * 0.04), 0.04])


def test_stop_mask_dilates_in_time():
    t = np.arange(0, 3.0, 0.1)
    nu_c = np.ones_like(t)
    nu = np.ones_like(t)
    nu_h = np.zeros_like(t)
    nu[15] = 0.0
    nu_h[15] = -1.0
    m = stop_mask(t, nu, nu_c, nu_h, stop_fraction=0.3, margin_s=0.25)
    assert list(np.flatnonzero(m)) == [13, 14, 15, 16, 17]
    nu_h[15] = 0.5                        # slow but not pushed back: not a stop
    assert not stop_mask(t, nu, nu_c, nu_h).any()
