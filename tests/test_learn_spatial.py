"""Spatial learning: position and quaternion offsets (seed 001 Eqs. 5-10)."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_cli.learn.spatial import (
    learned_orientation,
    learned_position,
    offset_update,
    orientation_error,
    quat_offset_update,
)
from hrc_cli.motion import quaternion as Q


def _rot_z(angle: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])


def test_position_offset_update_by_hand():
    p0 = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    p_t = np.array([[0.0, 0.01, 0.0], [0.0, 0.0, 0.0]])
    p_l = learned_position(p0, p_t)                                    # Eq. 5
    p_m = np.array([[0.0, 0.03, 0.0], [1.0, 0.0, -0.02]])
    new, dp = offset_update(p_t, p_l, p_m, 0.5)                        # Eqs. 6-7
    assert np.allclose(dp, [[0, 0.02, 0], [0, 0, -0.02]])
    assert np.allclose(new, [[0, 0.02, 0], [0, 0, -0.01]])
    assert np.allclose(offset_update(p_t, p_l, p_m, 1.0)[0], p_m - p0)  # zeta = 1: the measured offset
    assert np.allclose(offset_update(p_t, p_l, p_m, 0.0)[0], p_t)       # zeta = 0: no learning


def test_quaternion_offset_update_by_hand():
    q0 = np.array([_rot_z(0.3)])
    q_t = np.array([Q.IDENTITY])
    q_l = learned_orientation(q_t, q0)                                 # Eq. 8
    q_m = np.array([_rot_z(0.3 + 0.2)])                                # measured 0.2 rad further about z
    omega = orientation_error(q_m, q_l)                                # Eq. 10
    assert np.allclose(omega, [[0, 0, 0.2]])
    new, om = quat_offset_update(q_t, q_l, q_m, 0.5)                   # Eq. 9
    assert np.allclose(om, omega)
    assert Q.angle_between(new[0], _rot_z(0.1)) == pytest.approx(0.0, abs=1e-9)
    # applying the new offset to q0 gives half the way to the measurement
    assert Q.angle_between(learned_orientation(new, q0)[0], _rot_z(0.4)) == pytest.approx(0.0, abs=1e-9)


def test_orientation_error_takes_the_short_way():
    q_l = np.array([_rot_z(0.0)])
    q_m = -np.array([_rot_z(0.1)])   # same rotation, other hemisphere
    assert np.allclose(orientation_error(q_m, q_l), [[0, 0, 0.1]])
