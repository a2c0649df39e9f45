"""The simulated operator's float path (what SimArm calls every substep) equals its numpy ``wrench``."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_cli.drivers.sim import SimArm
from hrc_cli.drivers.sim.arm import _fast_wrench
from hrc_cli.drivers.sim.operator import FollowingOperator, operator_from_profile
from hrc_cli.io.profiles import load_profile


@pytest.fixture(scope="module")
def profile():
    return load_profile("default")


@pytest.mark.parametrize("kind", [None, "follow"])
def test_wrench_fast_is_the_same_arithmetic_as_wrench(profile, kind):
    a = operator_from_profile(profile, seed=4, kind=kind)
    b = operator_from_profile(profile, seed=4, kind=kind)
    rng = np.random.default_rng(0)
    pos, quat = np.array([0.1, -0.6, 0.5]), np.array([1.0, 0.0, 0.0, 0.0])
    for i in range(300):  # 0.3 s of 1 ms substeps: the plan's clock updates every 2 ms
        t = 0.001 * i
        pos = pos + rng.normal(0.0, 2e-4, 3)
        quat = quat + rng.normal(0.0, 1e-3, 4)
        quat /= np.linalg.norm(quat)
        lin, ang = rng.normal(0.0, 0.05, 3), rng.normal(0.0, 0.05, 3)
        f, tau = a.wrench(t, pos, quat, lin, ang)
        x, y, z, w = quat.tolist()
        out = b.wrench_fast(t, pos.tolist(), [w, x, y, z], [*ang.tolist(), *lin.tolist()])
        assert np.array_equal(np.r_[f, tau], np.array(out)), i  # bit for bit
    ga, gb = a.ground_truth(0.3), b.ground_truth(0.3)
    assert ga.keys() == gb.keys()
    for k in ga:
        assert np.array_equal(np.asarray(ga[k]), np.asarray(gb[k])), k


class _Pushing(FollowingOperator):
    """A subclass that overrides only ``wrench``: SimArm must call it, not the inherited float path."""

    def wrench(self, t, pos, quat, lin_vel, ang_vel):
        return np.array([0.0, 3.0, 0.0]), np.zeros(3)


def test_a_subclass_overriding_only_wrench_is_called_through_wrench(profile):
    op = _Pushing(operator_from_profile(profile, kind="follow").p)
    assert _fast_wrench(op) is None and _fast_wrench(FollowingOperator(op.p)) is not None
    arm = SimArm.from_profile(profile, seed=0, operator=op)
    with arm:
        arm.teach_mode(True)
        for _ in range(20):
            arm.state()
            arm.wait_period()
        applied = arm.ground_truth()["applied_wrench"]
    np.testing.assert_array_equal(applied, [0.0, 3.0, 0.0, 0.0, 0.0, 0.0])
