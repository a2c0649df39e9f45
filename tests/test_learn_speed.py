"""Speed scaling and temporal learning (seed 001 Eqs. 2-4, 11-12, 14)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrc_cli.learn.learner import CycleSamples, LearningRates, learn_cycle, speed_gate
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


def test_speed_gate_follows_the_nominal_speed():
    from types import SimpleNamespace

    v = np.column_stack([np.linspace(0.0, 2.0, 5), np.zeros(5), np.zeros(5)])  # |dp/du| = 0, .5, 1, 1.5, 2
    gate = speed_gate(SimpleNamespace(dpos_du=v), LearningRates(temporal="gated", gate_fraction=0.5))
    assert np.allclose(gate, [0.0, 0.5, 1.0, 1.0, 1.0])  # full authority from 50 % of the peak


def _start_pulling_cycles(rule: str, cycles: int = 14) -> np.ndarray:
    """``cycles`` learning steps of a person who pulls (nu_h = 0.2) over the first 3 % of the path,
    where the nominal speed is ~0 and no nu_c can help (the robot starts from rest), and in the middle
    wants nu = 1.3 (nu_h = 1.3 - nu_c). Returns nu_c on the grid after each cycle."""
    from test_learn_policy import _policy

    pol = _policy()
    rates = LearningRates(zeta_nu=0.5, temporal=rule, variance="paper")
    out = []
    for _ in range(cycles):
        tab = pol.tables()
        n = 600
        u = np.linspace(0.0, 1.0, n)
        nu_c = np.interp(u, pol.u, tab.nu_c)
        nu_h = np.where(u < 0.03, 0.2, 0.5 * (1.3 - nu_c))
        pos = np.column_stack([np.interp(u, pol.u, tab.pos[:, k]) for k in range(3)])
        cyc = CycleSamples(t=u * pol.tau, pos=pos, quat=np.tile([0.0, 0, 0, 1], (n, 1)), nu=nu_c + nu_h, nu_c=nu_c,
                           nu_h=nu_h, phase=np.exp(-pol.alpha_x * u))
        pol, _ = learn_cycle(pol, cyc, "phase", rates)
        out.append(pol.tables().nu_c)
    return np.asarray(out)


def test_eq11_winds_nu_c_up_where_the_path_is_at_rest_and_the_gate_does_not():
    paper, gated = _start_pulling_cycles("paper"), _start_pulling_cycles("gated")
    start = slice(0, 3)  # the first grid phases: nominal speed ~0
    mid = slice(60, 90)
    print(f"nu_c at the start after 7 / 14 cycles: paper {paper[6, start].max():.2f} / {paper[13, start].max():.2f}, "
          f"gated {gated[6, start].max():.2f} / {gated[13, start].max():.2f}")
    assert paper[13, start].max() > 1.8 and paper[13, start].max() > paper[6, start].max() + 0.3  # the wind-up
    assert gated[13, start].max() < 1.35 and gated[13, start].max() - gated[6, start].max() < 0.1
    for nu_c in (paper, gated):  # where nu helps, both learn the person's speed
        assert np.allclose(nu_c[13, mid], 1.3, atol=0.02)
