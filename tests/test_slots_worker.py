"""The simulated worker's hand reaches (seed 002, Sec. IV-A, Fig. 4)."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_cli.drivers.sim.worker import DEFAULT_SLOTS, SimulatedWorker, WorkerParams, slots_from_profile
from hrc_cli.errors import ProfileError
from hrc_cli.io.profiles import Profile


def test_reaches_start_in_area_and_end_at_slot_at_30hz():
    w = SimulatedWorker(DEFAULT_SLOTS, seed=3)
    p = w.params
    for k in range(1, 5):
        m = w.motion(k)
        assert m.slot == k
        assert np.allclose(np.diff(m.t), 1 / 30)
        assert p.duration_range[0] - 0.05 <= m.duration <= 3 * p.duration_range[1]
        assert np.linalg.norm(m.pos[0, :2] - np.array(p.start[:2])) < p.start_radius + 0.01
        # the end is much closer to its own slot than to any other
        d = np.linalg.norm(DEFAULT_SLOTS - m.pos[-1], axis=1)
        assert int(np.argmin(d)) == k - 1 and d[k - 1] < 0.04


def test_seeded_and_varied():
    a = SimulatedWorker(DEFAULT_SLOTS, seed=1).dataset(8)
    b = SimulatedWorker(DEFAULT_SLOTS, seed=1).dataset(8)
    c = SimulatedWorker(DEFAULT_SLOTS, seed=2).dataset(8)
    assert all(np.array_equal(x.pos, y.pos) for x, y in zip(a, b, strict=True))
    assert not all(x.pos.shape == y.pos.shape and np.allclose(x.pos, y.pos) for x, y in zip(a, c, strict=True))
    lengths = {len(m.t) for m in SimulatedWorker(DEFAULT_SLOTS, seed=0).dataset(40)}
    assert len(lengths) > 5  # durations vary


def test_balanced_labels():
    ms = SimulatedWorker(DEFAULT_SLOTS, seed=0).dataset(41)
    counts = np.bincount([m.slot for m in ms], minlength=5)[1:]
    assert counts.max() - counts.min() <= 1


def test_early_parts_look_alike_late_parts_do_not():
    """Fig. 4: paths to the four slots share their start; they separate towards the end."""
    w = SimulatedWorker(DEFAULT_SLOTS, seed=0)
    ms = w.dataset(200)

    def spread(share: float) -> float:
        pts = {k: [] for k in range(1, 5)}
        for m in ms:
            pts[m.slot].append(m.pos[int(share * (len(m.t) - 1)), :2])
        means = np.array([np.mean(v, axis=0) for v in pts.values()])
        within = np.mean([np.std(v, axis=0).sum() for v in pts.values()])
        return float(np.ptp(means[:, 1]) / max(within, 1e-9))

    assert spread(0.15) < 2.5
    assert spread(1.0) > 10 * spread(0.15)


def test_profile_keys_validated(tmp_path):
    prof = Profile(tmp_path / "x.toml", {"worker": {"duration_range": [3.0, 1.0]}})
    with pytest.raises(ProfileError, match=r"\[worker\]\.duration_range"):
        WorkerParams.from_profile(prof)
    prof = Profile(tmp_path / "x.toml", {"worker": {"hesitation_prob": 2.0}})
    with pytest.raises(ProfileError, match="hesitation_prob"):
        WorkerParams.from_profile(prof)
    prof = Profile(tmp_path / "x.toml", {"task": {"slots": [[0, 0], [1, 1]]}})
    with pytest.raises(ProfileError, match=r"\[task\]\.slots"):
        slots_from_profile(prof)
    ok = Profile(tmp_path / "x.toml", {"worker": {"tremor_amp": 0.0, "start": [1.0, 0.1, 0.2]}})
    assert WorkerParams.from_profile(ok).start == (1.0, 0.1, 0.2)
