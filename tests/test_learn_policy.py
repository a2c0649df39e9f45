"""Learned policy (seed 001 Sec. II): RBF encoding, files, learner step, distance measure."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hrc_cli.errors import InputError
from hrc_cli.learn.basis import PhaseBasis
from hrc_cli.learn.learner import CycleSamples, LearningRates, learn_cycle
from hrc_cli.learn.metrics import distance_measure, max_deviation, normalised_path_length
from hrc_cli.learn.policy import Policy, load_policy, skill_id
from hrc_cli.motion.trajectory import Trajectory


def _nominal(n: int = 200, tau: float = 2.0) -> Trajectory:
    t = np.linspace(0, tau, n)
    u = t / tau
    s = u * u * (3 - 2 * u)
    pos = np.column_stack([0.5 * s, 0.2 * np.sin(np.pi * s), np.zeros(n)])
    return Trajectory(t, pos, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))


def _policy() -> Policy:
    skill = {"name": "arc", "task": "test"}
    skill["id"] = skill_id(skill)
    return Policy.initial(skill, _nominal(), alpha_x=4.6, n_basis=30, grid=150, initial_variance=1e-5)


def test_basis_fit_reproduces_a_smooth_signal():
    b = PhaseBasis(30, phase_end=0.01)
    s = np.exp(-4.6 * np.linspace(0, 1, 300))
    u = np.log(s) / np.log(0.01)
    y = np.column_stack([np.sin(2 * np.pi * u), u * u])  # smooth in time
    w = b.fit(s, y)
    assert np.max(np.abs(b.eval(w, s) - y)) < 1e-3
    assert np.allclose(b.eval(np.zeros(30), s), 0.0)


def test_initial_policy_is_the_demonstration_at_nu_1():
    pol = _policy()
    tab = pol.tables()
    assert np.allclose(tab.pos, pol.p0)
    assert np.allclose(tab.nu_c, 1.0)              # Eq. 3 with zero weights
    assert np.allclose(tab.frame[:, :, 0], tab.tangent)
    traj = pol.trajectory(dt=0.01)
    assert traj.duration == pytest.approx(pol.tau, abs=0.02)
    assert np.allclose(traj.pos[-1], pol.p0[-1], atol=1e-6)


def _shifted_cycle(pol, dz: float, nu_h: float, n: int = 600, **extra) -> CycleSamples:
    """One repetition of the policy's path shifted by ``dz`` (m) along z, at ``nu = 1 + nu_h``."""
    tab = pol.tables()
    u = np.linspace(0, 1, n)
    meas = np.column_stack([np.interp(u, pol.u, tab.pos[:, k]) for k in range(3)]) + np.array([0.0, 0.0, dz])
    return CycleSamples(t=u * pol.tau, pos=meas, quat=np.tile([0.0, 0, 0, 1], (n, 1)), nu=np.full(n, 1.0 + nu_h),
                        nu_c=np.ones(n), nu_h=np.full(n, nu_h), phase=np.exp(-pol.alpha_x * u), **extra)


def test_learn_cycle_moves_half_way_to_a_shifted_repetition():
    pol = _policy()
    cyc = _shifted_cycle(pol, 0.004, 0.2)
    for method in ("projection", "dtw", "phase"):
        new, diag = learn_cycle(pol, cyc, method, LearningRates(zeta_p=0.5, zeta_nu=0.5, temporal="paper", variance="paper"))
        nt = new.tables()
        assert np.allclose(nt.pos[10:-10, 2], 0.002, atol=2e-4), method        # Eq. 6 with zeta 0.5
        assert np.allclose(nt.nu_c[10:-10], 1.1, atol=0.01), method             # Eq. 11, first cycle
        assert new.cycles == 1 and not diag["suspended"].any()
        # Eq. 13: Sigma = 0.5 (1e-5 + 0.5 * 0.004^2) along z
        assert np.allclose(nt.sigma_p[10:-10, 2, 2], 0.5 * (1e-5 + 0.5 * 1.6e-5), rtol=0.05), method


def test_force_and_stiffness_variance_rules_estimate_the_hand_and_the_paper_rule_does_not():
    pol = _policy()
    tab = pol.tables()
    force = np.tile([0.0, 0.0, 2.0], (600, 1))  # 2 N across the path (z) holds the robot 1 mm off at 2000 N/m
    with_force, without = _shifted_cycle(pol, 0.001, 0.0, force=force), _shifted_cycle(pol, 0.001, 0.0)
    paper, _ = learn_cycle(pol, with_force, "phase", LearningRates(variance="paper"))
    hand, diag = learn_cycle(pol, with_force, "phase", LearningRates(variance="force", hand_stiffness=500.0))
    assert np.allclose(diag["d_var"][10:-10, 2], 0.001 + 2.0 / 500.0, atol=1e-4)  # d + F / K_h (Eq. 13's input)
    assert np.allclose(hand.tables().pos, paper.tables().pos)                      # the path learns the same
    mid = slice(10, -10)
    # Eq. 13 from the initial 1e-5: 0.5 (1e-5 + 0.5 d^2) with d = 1 mm (paper) and 5 mm (hand)
    assert np.allclose(paper.tables().sigma_p[mid, 2, 2], 0.5 * (1e-5 + 0.5 * 1e-6), rtol=0.02)
    assert np.allclose(hand.tables().sigma_p[mid, 2, 2], 0.5 * (1e-5 + 0.5 * 25e-6), rtol=0.02)
    assert np.all(hand.tables().kdiag[mid, 2] <= paper.tables().kdiag[mid, 2])
    _, sdiag = learn_cycle(pol, without, "phase", LearningRates(variance="stiffness", hand_stiffness=500.0))
    k_z = tab.kdiag[mid, 2]  # z is the binormal of this planar path: K_r d across it
    assert np.allclose(sdiag["d_var"][mid, 2], 0.001 * (1.0 + k_z / 500.0), rtol=1e-3)
    with pytest.raises(ValueError, match="measured force"):
        learn_cycle(pol, without, "phase", LearningRates(variance="force"))



def test_force_rule_with_a_cutoff_takes_the_slow_force_only():
    pol = _policy()
    n = 600
    t = np.linspace(0, 1, n) * pol.tau
    force = np.tile([0.0, 0.0, 2.0], (n, 1))
    force[:, 2] += 1.0 * np.sin(2 * np.pi * 10.0 * t)  # a 10 Hz oscillation of 1 N across the path (tremor)
    force[0] = [0.0, 0.0, -4.0]                          # and a stale first reading
    cyc = _shifted_cycle(pol, 0.001, 0.0, force=force)
    rates = LearningRates(variance="force", hand_stiffness=500.0, force_cutoff=0.0)
    _, raw = learn_cycle(pol, cyc, "phase", rates)
    _, slow = learn_cycle(pol, cyc, "phase", dataclasses.replace(rates, force_cutoff=2.0))
    want = 0.001 + 2.0 / 500.0                           # d + F / K_h with the 2 N only
    assert np.allclose(slow["d_var"][10:-10, 2], want, atol=1e-4)   # 0.05 N of the 1 N oscillation left
    assert np.allclose(slow["d_var"][:10, 2], want, atol=6e-4)      # at the ends: 0.3 N (the trend fitted there)
    assert np.max(np.abs(raw["d_var"][10:-10, 2] - want)) > 1e-3   # the raw reading carries the 10 Hz part
    assert abs(raw["d_var"][0, 2] - want) > 1e-2                    # and the stale sample


def test_policy_file_round_trip_and_errors(tmp_path):
    pol = _policy()
    path = pol.save(tmp_path / "policy.json")
    data = json.loads(path.read_text())
    assert data["format"] == "hrc-policy" and data["version"] == 1
    back = load_policy(path, expect_skill=pol.skill)
    assert np.allclose(back.tables().pos, pol.tables().pos)
    other = {"name": "curtain-wall-demo", "id": "0123456789abcdef"}
    with pytest.raises(InputError, match="learned for skill 'arc'"):
        load_policy(path, expect_skill=other)
    data["version"] = 99
    (tmp_path / "v99.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="unsupported hrc-policy version"):
        load_policy(tmp_path / "v99.json")
    (tmp_path / "skill.json").write_text(json.dumps({"format": "hrc-skill"}))
    with pytest.raises(InputError, match="not an hrc policy"):
        load_policy(tmp_path / "skill.json")
    with pytest.raises(InputError, match="not found"):
        load_policy(tmp_path / "missing.json")


def test_distance_measure_and_deviation_by_hand():
    x = np.linspace(0, 1, 500)
    intended = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    shifted = intended + np.array([0.0, 0.001, 0.0])        # 1 mm beside it
    assert distance_measure(shifted, intended, nodes=100) == pytest.approx(100.0)
    assert max_deviation(shifted, intended) == pytest.approx(0.001)
    assert np.allclose(normalised_path_length(intended), x)
