"""Stiffness learning: covariance, Frenet-Serret frame, Eq. 20 with bounds (seed 001 Eqs. 13-21)."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_cli.errors import ProfileError
from hrc_cli.io.profiles import load_profile
from hrc_cli.learn.stiffness import (
    StiffnessBounds,
    covariance_update,
    damping_diag,
    frenet_serret,
    hand_deviation,
    quasi_static_force,
    stiffness_path_frame,
    to_base,
    to_path_frame,
)


def test_covariance_update_two_cycles_by_hand():
    sig = np.zeros((1, 3, 3))
    d1 = np.array([[0.002, 0.0, 0.0]])
    s1 = covariance_update(sig, d1, 0.5)                    # 0.5 * (0 + 0.5 * 4e-6) = 1e-6
    assert np.allclose(s1[0], np.diag([1e-6, 0, 0]))
    d2 = np.array([[0.0, 0.002, 0.002]])
    s2 = covariance_update(s1, d2, 0.5)                     # 0.5 * (S1 + 0.5 * d d^T)
    want = 0.5 * (np.diag([1e-6, 0, 0]) + 0.5 * np.outer(d2[0], d2[0]))
    assert np.allclose(s2[0], want)
    assert np.allclose(s2[0], s2[0].T)


def test_frenet_serret_frame_of_a_helix():
    r, c = 2.0, 0.5
    t = np.linspace(0, 4 * np.pi, 200)
    vel = np.column_stack([-r * np.sin(t), r * np.cos(t), np.full_like(t, c)])
    acc = np.column_stack([-r * np.cos(t), -r * np.sin(t), np.zeros_like(t)])
    R = frenet_serret(vel, acc)
    k = np.sqrt(r * r + c * c)
    T = np.column_stack([-r * np.sin(t), r * np.cos(t), np.full_like(t, c)]) / k
    N = np.column_stack([-np.cos(t), -np.sin(t), np.zeros_like(t)])     # points to the axis
    B = np.column_stack([c * np.sin(t), -c * np.cos(t), np.full_like(t, r)]) / k
    assert np.allclose(R[:, :, 0], T)
    assert np.allclose(R[:, :, 1], N)
    assert np.allclose(R[:, :, 2], B)
    assert np.allclose(np.einsum("gji,gjk->gik", R, R), np.eye(3))      # orthonormal


def test_frenet_serret_suspends_when_stopped_or_straight():
    vel = np.array([[1.0, 0, 0], [1.0, 0.1, 0], [0.0, 0, 0], [0.0, 1.0, 0], [0.0, 1.0, 0]])
    acc = np.array([[0.0, 1, 0], [0.0, 1, 0], [0.0, 0, 0], [0.0, 0, 0], [0.0, 0, 0]])
    R = frenet_serret(vel, acc)
    assert np.allclose(R[2], R[1])                     # stopped: frame held
    assert np.allclose(R[3][:, 2], R[1][:, 2])         # straight: binormal held (z)
    assert np.allclose(R[3][:, 0], [0, 1, 0])          # tangent follows the motion
    assert np.allclose(R[3][:, 1], np.cross(R[3][:, 2], R[3][:, 0]))
    straight = frenet_serret(np.tile([1.0, 0, 0], (3, 1)), np.zeros((3, 3)))
    assert np.allclose(straight[0][:, 2], [0, 0, 1])  # no bend yet: binormal closest to world z


def test_eq20_stiffness_and_bounds():
    b = StiffnessBounds(k_max=3000, k_min=100, var_floor=1e-6, kt_max=2000, kt_min=500, nu_var_floor=0.01)
    sig = np.zeros((3, 3, 3))
    sig[1] = np.diag([0, 1e-6, 3e-6])        # K = k_max eps / (Sigma + eps) = 1500, 750
    sig[2] = np.diag([0, 1.0, 1.0])          # huge variance: floor
    sig_nu = np.array([0.0, 0.01, 100.0])
    kd = stiffness_path_frame(sig, sig_nu, b)
    assert np.allclose(kd[0], [2000, 3000, 3000])          # no variance: the upper bounds
    assert np.allclose(kd[1], [1000, 1500, 750])
    assert np.allclose(kd[2], [500, 100, 100])             # lower bounds
    R = np.tile(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), (3, 1, 1))  # tangent along y
    K = to_base(kd, R)
    assert np.allclose(K[1] @ np.array([0, 1.0, 0]), [0, 1000, 0])        # tangential stiffness along y
    assert np.allclose(damping_diag(np.array([[400.0, 100.0, 0.0]]), 4.0, 1.0), [[80.0, 40.0, 0.0]])


def test_covariance_in_the_path_frame():
    R = np.array([[[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]])   # t = y, n = -x, b = z
    sig = np.array(np.diag([4.0, 1.0, 9.0]))[None]
    assert np.allclose(to_path_frame(sig, R)[0], np.diag([1.0, 4.0, 9.0]))


def test_negative_stiffness_bound_is_a_profile_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "rod-groove"\n[stiffness]\nk_min = -50.0\n')
    with pytest.raises(ProfileError, match=r"\[stiffness\]\.k_min: must be >= 0"):
        StiffnessBounds.from_profile(load_profile(bad))
    bad.write_text('extends = "rod-groove"\n[stiffness]\nk_min = 5000.0\n')
    with pytest.raises(ProfileError, match="must be <= k_max"):
        StiffnessBounds.from_profile(load_profile(bad))


def _series_spring_cycles(k_h: float, k_r: float, cycles: int = 400, g: int = 5) -> tuple[np.ndarray, ...]:
    """A hand spring ``k_h`` towards an intended deviation ``d_h ~ N(0, (2 mm)^2)`` across the path (y, z),
    in series with a robot of stiffness ``k_r``: the robot moves ``d = k_h / (k_h + k_r) d_h`` and the
    sensor reads ``F = k_r d``, plus a tangential push (x) that sets the speed and is no deviation."""
    rng = np.random.default_rng(7)
    d_h = np.zeros((cycles, g, 3))
    d_h[:, :, 1:] = rng.normal(0.0, 0.002, size=(cycles, 1, 2))  # one intended deviation per cycle
    d = k_h / (k_h + k_r) * d_h
    force = k_r * d + np.array([5.0, 0.0, 0.0])
    return d_h, d, force


def _ewma(deltas: np.ndarray) -> np.ndarray:
    sig = np.zeros((deltas.shape[1], 3, 3))
    for d in deltas:
        sig = covariance_update(sig, d, 0.05)
    return sig


def test_hand_deviation_recovers_the_intended_variance_the_measured_one_does_not():
    k_h, k_r = 300.0, 2000.0                  # a soft hand on a robot that has stiffened
    d_h, d, force = _series_spring_cycles(k_h, k_r)
    tangent = np.tile([1.0, 0.0, 0.0], (d.shape[1], 1))
    est = np.stack([hand_deviation(d[i], force[i], tangent, k_h) for i in range(d.shape[0])])
    assert np.allclose(est, d_h, atol=1e-12)  # exact for the right hand stiffness, tangential push ignored
    want, paper, hand = _ewma(d_h)[0, 2, 2], _ewma(d)[0, 2, 2], _ewma(est)[0, 2, 2]
    assert hand == pytest.approx(want, rel=1e-9)
    assert paper == pytest.approx((k_h / (k_h + k_r)) ** 2 * want, rel=1e-9)  # 1.7 % of the person's variance
    # an assumed hand stiffer than the person's: between the two, and at least (k_h / k_hat)^2 of the truth
    est800 = np.stack([hand_deviation(d[i], force[i], tangent, 800.0) for i in range(d.shape[0])])
    hand800 = _ewma(est800)[0, 2, 2]
    assert paper < (k_h / 800.0) ** 2 * want < hand800 < want


def test_quasi_static_force_keeps_the_hand_spring_and_removes_tremor_noise_and_a_stale_sample():
    t = np.arange(0.0, 6.0, 0.002)                       # a cycle at the 500 Hz control rate
    slow = np.column_stack([1.5 * np.sin(2 * np.pi * 0.3 * t), 0.8 * np.ones_like(t), 0.5 * t / t[-1]])
    rng = np.random.default_rng(3)
    tremor = 0.18 * np.sqrt(2.0) * np.sin(2 * np.pi * 10.0 * t + rng.uniform(0, 6, (3, 1))).T  # 0.18 N RMS at 10 Hz
    raw = slow + tremor + rng.normal(0.0, 0.05, slow.shape)
    raw[0] = [-3.6, 2.7, -0.6]                           # the cycle's first reading is stale
    out = quasi_static_force(t, raw, 2.0)
    rms = lambda e: float(np.sqrt(np.mean(e[5:-5] ** 2)))  # noqa: E731
    assert rms(raw - slow) > 0.18
    assert rms(out - slow) < 0.02                        # the tremor and noise are gone, the 0.3 Hz part stays
    assert np.max(np.abs(out[:5] - slow[:5])) < 0.1       # and the stale sample left no trace at the start
    assert np.array_equal(quasi_static_force(t, raw, 0.0), raw)  # 0: the raw reading (the earlier rule)
