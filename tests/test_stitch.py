"""Three-speed stitching (seed 000 Sec. 4.3): continuous in position, bounded velocity jump at every switch."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_cli.motion.stitch import DEFAULT_TAUS, Stitcher, speed_trajectories
from hrc_cli.motion.trajectory import Trajectory

START = np.array([0.27820, -0.27396, 0.24901])
GOAL = np.array([0.07846, -0.42374, 0.34907])


def _curved(tau: float, T: float = 4.0, dt: float = 0.002) -> Trajectory:
    t = np.arange(0.0, T * tau + dt / 2, dt)
    u = t / (T * tau)
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    pos = START + np.outer(s, GOAL - START) + np.outer(np.sin(np.pi * s), [0.03, 0.0, 0.05])
    ang = 0.4 * s
    quat = np.column_stack([np.zeros_like(s), np.zeros_like(s), np.sin(ang / 2), np.cos(ang / 2)])
    return Trajectory(t, pos, quat, {"tau": tau})


@pytest.fixture
def stitcher():
    return Stitcher({c: _curved(tau) for c, tau in DEFAULT_TAUS.items()}, blend_s=0.1)


def test_each_constant_intention_reproduces_its_trajectory(stitcher):
    for code, tau in DEFAULT_TAUS.items():
        stitcher.reset()
        ref = _curved(tau)
        dt = 0.002
        pts = []
        while not stitcher.done:
            pts.append(stitcher.step(dt, code).pos)
        pts = np.array(pts)
        # the first blend_s the rate ramps up from 0; after that we are on the trajectory itself
        assert np.linalg.norm(pts[-1] - GOAL) < 1e-9
        dists = [np.min(np.linalg.norm(ref.pos - p, axis=1)) for p in pts[::25]]
        assert max(dists) < 1e-4


def test_switches_are_continuous_in_position_and_smooth_in_velocity(stitcher):
    dt = 0.002
    rng = np.random.default_rng(0)
    codes = []
    code = 1
    for _ in range(3000):
        if rng.random() < 0.01:
            code = int(rng.choice([c for c in (1, 0, -1) if c != code]))
        codes.append(code)
    pos, vel, switches = [], [], []
    for k, c in enumerate(codes):
        p = stitcher.step(dt, c)
        pos.append(p.pos)
        vel.append(p.vel)
        if k and c != codes[k - 1]:
            switches.append(k)
        if p.done:
            break
    pos, vel = np.array(pos), np.array(vel)
    assert len(switches) >= 5
    vmax = np.max(np.linalg.norm(vel, axis=1))
    amax = stitcher.max_rate_change * max(np.linalg.norm(d, axis=1).max() for d in (a["dp"] for a in stitcher.arrays.values()))
    for k in switches:
        # no position jump: the step at a switch is no longer than the motion at top speed
        assert np.linalg.norm(pos[k] - pos[k - 1]) <= vmax * dt * 1.01 + 1e-9
        # bounded velocity jump: the rate changes by at most max_rate_change * dt per step
        dv = np.linalg.norm(vel[k] - vel[k - 1])
        assert dv <= amax * dt * 1.5 + 1e-6
        assert dv < 0.05 * vmax
    # the three trajectories are one path: positions at equal progress coincide
    s = stitcher.progress * 0.5
    pts = [stitcher.point(c, s).pos for c in (1, 0, -1)]
    assert np.max(np.abs(np.array(pts) - pts[1])) < 1e-6


def test_literal_switch_without_blend_jumps_in_velocity():
    st = Stitcher({c: _curved(tau) for c, tau in DEFAULT_TAUS.items()}, blend_s=0.0)
    dt = 0.002
    for _ in range(500):
        a = st.step(dt, -1)
    b = st.step(dt, 1)
    ratio = np.linalg.norm(b.vel) / np.linalg.norm(a.vel)
    assert ratio == pytest.approx(1.3 / 0.7, rel=0.02)
    assert np.linalg.norm(np.subtract(b.pos, a.pos)) < np.linalg.norm(b.vel) * dt * 1.05


def test_go_false_holds_and_rate_ramps(stitcher):
    dt = 0.002
    for _ in range(50):
        p = stitcher.step(dt, 0, go=False)
    assert p.progress == 0.0 and p.rate == 0.0
    for _ in range(200):
        p = stitcher.step(dt, 0)
    assert p.rate == pytest.approx(1.0)
    for _ in range(100):
        p = stitcher.step(dt, 0, go=False)
    assert p.rate == 0.0
    held = p.pos
    assert stitcher.step(dt, 0, go=False).pos == held


class _FakeDmp:
    def __init__(self):
        self.calls = []

    def rollout(self, *, start_pos, goal_pos, tau, dt, **kw):
        self.calls.append(tau)
        return _curved(tau, T=2.0, dt=dt)


def test_speed_trajectories_rolls_out_each_tau():
    dmp = _FakeDmp()
    trajs = speed_trajectories(dmp, start_pos=START, goal_pos=GOAL, tau0=2.0, dt=0.002)
    assert sorted(dmp.calls) == [1.4, 2.0, 2.6]
    assert {c: t.meta["tau"] for c, t in trajs.items()} == DEFAULT_TAUS
