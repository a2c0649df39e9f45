"""Intent scenarios (seed 000 Sec. 4.3): the timelines are what Eq. 11 says, and the operator behaves."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hrc_cli.drivers.sim import scenario_intent as si
from hrc_cli.intent.impulse import eq11
from hrc_cli.io.profiles import load_profile


def _noise_free_labels(tl: si.IntentTimeline) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tab = tl.tabulate(0.001)
    labels = np.array([eq11(r, f, 6.0) for r, f in zip(tab["rate"], tab["force"], strict=True)])
    motion = (tab["t"] >= tl.motion_start) & (tab["t"] < tl.motion_end)
    settled = np.ones_like(motion)
    for c in tl.change_times():
        settled &= ~((tab["t"] >= c) & (tab["t"] < c + 0.06))   # the person's 40 ms rate blend
    return labels, tab["code"], motion & settled


def test_curved_timeline_is_the_papers():
    tl = si.curved_timeline(12.0, np.random.default_rng(0))
    codes = tl.codes
    assert len(codes) == 18 and (codes.count(1), codes.count(-1), codes.count(0)) == (3, 8, 7)
    assert codes[0] == 1 and codes[-1] == -1
    assert all(a != b for a, b in itertools.pairwise(codes))
    assert sum(d / si.TAUS[c] for d, c in zip(tl.durations, codes, strict=True)) == pytest.approx(12.0)


@pytest.mark.parametrize("seed", range(12))
def test_every_timeline_reads_as_its_truth_under_eq11(seed):
    rng = np.random.default_rng(seed)
    tl = si.curved_timeline(12.0, rng) if seed == 0 else si.random_timeline(12.0, rng)
    labels, truth, keep = _noise_free_labels(tl)
    assert np.all(labels[keep] == truth[keep])
    tab = tl.tabulate(0.001)
    before_end = tab["t"] < tl.change_times()[-1]
    assert tab["force"][before_end].max() <= tl.style.ceiling + 1e-6
    assert np.all(tab["force"][(truth == 1) & keep] > 0)        # accelerating means pushing


def test_line_timelines_change_at_the_papers_samples():
    for axis, change in (("x", 167), ("y", 130), ("z", 190)):
        tl = si.line_timeline(axis, si.line_nominal(axis), np.random.default_rng(1))
        assert tl.codes == [1, -1]
        assert tl.durations[0] == pytest.approx(change / 150.0)
        assert tl.durations[1] == pytest.approx(si.LINE_DECEL_RATIO * change / 150.0)
        start, goal = si.endpoints(f"intent-line-{axis}")
        moved = np.flatnonzero(np.abs(goal - start) > 0)
        assert moved.tolist() == [si.LINES[axis][0]]


def test_random_timelines_are_reproducible_from_the_seed():
    a = si.random_timeline(12.0, si.episode_rng(7, 0))
    b = si.random_timeline(12.0, si.episode_rng(7, 0))
    c = si.random_timeline(12.0, si.episode_rng(8, 0))
    assert a.codes == b.codes and a.durations == b.durations and a.style == b.style
    assert (a.codes, a.durations) != (c.codes, c.durations)


def test_operator_is_registered_waits_for_the_grip_and_pushes_along_the_motion(tmp_path):
    from hrc_cli.drivers.sim.operator import operator_from_profile

    op = operator_from_profile(load_profile("curtain-wall-intent"), seed=2)
    assert isinstance(op, si.ImpulseOperator)
    still = np.zeros(3)
    q = np.array([0.0, 0.0, 0.0, 1.0])
    f, _ = op.wrench(0.0, still, q, still, still)
    assert not f.any() and op.ground_truth(0.0) == {}          # nobody at the handle before the episode
    op.reset(0)
    for k in range(200):                                       # resting: grips after 0.25 s
        f, _ = op.wrench(k * 0.001, si.CURVED_START, q, still, still)
    assert not f.any()
    t_grip = 0.3
    op.wrench(t_grip, si.CURVED_START, q, still, still)
    assert op._t0 == pytest.approx(t_grip)
    tl = op.timeline
    t_push = t_grip + tl.motion_start + 0.5 * tl.durations[0]  # mid first (accelerate) segment
    v = 0.02 * np.array(op.start_dir)
    f, _ = op.wrench(t_push, si.CURVED_START, q, v, still)
    along = float(f @ np.array(op.start_dir))
    assert along > 3.0 and np.linalg.norm(f - along * np.array(op.start_dir)) < 3.0
    gt = op.ground_truth(t_push)
    assert gt["intention"] == 1.0 and gt["segment"] == 0.0


def test_offline_episode_closes_the_loop():
    from hrc_cli.intent.impulse import ImpulseClassifier, ImpulseParams
    from hrc_cli.intent.scoring import score
    from hrc_cli.motion.stitch import Stitcher
    from hrc_cli.motion.trajectory import Trajectory

    t = np.linspace(0.0, 6.0, 3001)
    u = t / 6.0
    s = u**3 * (10 - 15 * u + 6 * u**2)
    trajs = {c: Trajectory(t * tau, si.CURVED_START + np.outer(s, si.CURVED_GOAL - si.CURVED_START), None, {"tau": tau})
             for c, tau in si.TAUS.items()}
    tl = si.IntentTimeline([1, 0, -1], si.fit_durations([1, 0, -1], [1.0, 1.0, 1.0], 6.0), [20.0, 0.0, -15.0])
    rec = si.offline_episode(tl, ImpulseClassifier(ImpulseParams(operation_speed=0.02)), Stitcher(trajs), seed=0)
    motion = (rec.t >= tl.motion_start) & (rec.t < tl.motion_end)
    sc = score(rec.t, rec.truth, rec.estimate, motion, standstill=rec.t < tl.motion_start)
    assert sc["segment_accuracy"] == 1.0 and sc["standstill_false_accel"] == 0
    assert rec.progress[-1] > 0.9 * 6.0
