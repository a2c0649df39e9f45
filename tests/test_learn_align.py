"""Alignment (seed 001 Sec. III, Eq. 22): projection with the crossing test, DTW, same phase."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hrc_cli.learn.align import (
    OnlineProjector,
    dtw_align,
    path_tangents,
    phase_align,
    project,
    sample_at,
)


def _curve(u: np.ndarray) -> np.ndarray:
    return np.column_stack([u, 0.2 * np.sin(3 * u), 0.1 * u * u])


def test_projection_recovers_a_time_warp_on_noisy_dense_data():
    rng = np.random.default_rng(1)
    n = 2000
    u = np.linspace(0, 1, n)
    warp = u + 0.05 * np.sin(2 * np.pi * u)          # measured sample k sits at curve parameter warp[k]
    ref = _curve(u)
    meas = _curve(warp) + rng.normal(0, 1e-4, (n, 3))  # 0.1 mm noise, spacing ~0.6 mm
    kappa = project(ref, meas)
    true = np.interp(u, warp, np.arange(n))           # index whose parameter equals u_j
    inner = slice(50, n - 50)
    assert np.mean(np.abs(kappa[inner] - true[inner])) < 1.0
    assert np.all(np.diff(kappa) >= 0)


def test_projection_crossing_by_hand():
    # reference points on the x axis, measured samples at x = 0, 1, 2, 3: plane x = 1.5 is crossed halfway
    ref = np.array([[0.0, 0, 0], [1.5, 0, 0], [3.0, 0, 0]])
    meas = np.array([[0.0, 1, 0], [1.0, 1, 0], [2.0, 1, 0], [3.0, 1, 0]])
    tan = np.tile([1.0, 0, 0], (3, 1))
    assert np.allclose(project(ref, meas, tan), [0.0, 1.5, 3.0])


def test_fig2b_curvature_case_never_goes_back():
    """Centre of curvature between the two paths (Fig. 2b): naive projection runs backwards, ours holds."""
    th = np.linspace(0.1, np.pi / 2 - 0.1, 40)
    ref = np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])        # arc radius 1 about the origin
    tan = np.column_stack([-np.sin(th), np.cos(th), np.zeros_like(th)])
    # measured: the line x + y = -0.2 on the far side of the centre, walked in the tangent's direction
    w = np.linspace(-0.8, 0.8, 400)
    meas = np.column_stack([0.1 * -1 - w / np.sqrt(2), -0.1 + w / np.sqrt(2), np.zeros_like(w)])
    # hand computation: plane j meets the line where the point lies at w_j = -0.2 (sin - cos) / (sin + cos)
    w_naive = -0.2 * (np.sin(th) - np.cos(th)) / ((np.sin(th) + np.cos(th)) * np.sqrt(2)) * np.sqrt(2)
    assert np.all(np.diff(w_naive) < 0)  # the unconstrained projection goes back
    kappa = project(ref, meas, tan)
    assert np.all(np.diff(kappa) >= 0)
    # after the first plane, every later plane is already crossed: the previous point is kept
    assert np.ptp(kappa[1:]) < 1.0 + 1e-9


@settings(max_examples=30, deadline=None)
@given(st.integers(min_value=0, max_value=10_000), st.floats(min_value=0.0, max_value=0.05))
def test_projection_is_monotone_and_online_equals_batch(seed, noise):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(5, 60)), int(rng.integers(5, 200))
    ref = np.cumsum(rng.normal(0, 1, (m, 3)), axis=0)
    meas = np.cumsum(rng.normal(0, 1, (n, 3)), axis=0) + rng.normal(0, noise, (n, 3))
    kappa = project(ref, meas)
    assert np.all(np.diff(kappa) >= 0)
    assert kappa.min() >= 0 and kappa.max() <= n - 1
    online = OnlineProjector(ref)
    for x in meas:
        online.update(x)
    assert np.allclose(online.finish(), kappa)


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=10_000), st.sampled_from([None, 0.002, 0.05]))
def test_the_skip_over_slow_samples_gives_the_sample_by_sample_indices(seed, max_gap):
    """A learning cycle has many samples per reference point, most where the arm is slow or at rest;
    the 3-D recursion jumps over them by bisection. The same cycle with a zero fourth coordinate goes
    through the sample-by-sample recursion: the indices must be the same, guard or no guard."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(5, 80))
    ref = _curve(np.linspace(0.0, 1.0, m)) + rng.normal(0.0, 2e-4, (m, 3))
    n = int(rng.integers(200, 3000))
    u = np.cumsum(rng.uniform(0.0, 1.0, n) * (rng.random(n) > 0.3))  # stops, slow and fast stretches
    u = 1.1 * u / u[-1] - 0.05
    meas = _curve(u) + rng.normal(0.0, float(rng.choice([0.0, 1e-4, 2e-3])), (n, 3))
    tan = path_tangents(ref)
    kappa = project(ref, meas, tan, max_gap=max_gap)
    pad = np.zeros((1, 1))
    dense = project(np.hstack([ref, pad.repeat(m, 0)]), np.hstack([meas, pad.repeat(n, 0)]),
                    np.hstack([tan, pad.repeat(m, 0)]), max_gap=max_gap)
    assert np.allclose(kappa, dense, rtol=0.0, atol=1e-9)
    if max_gap is None:
        online = OnlineProjector(ref, tan)
        for x in meas:
            online.update(x)
        assert np.allclose(online.finish(), kappa, rtol=0.0, atol=1e-9)


def test_online_projector_resolves_phases_during_the_cycle():
    ref = np.column_stack([np.linspace(0, 1, 11), np.zeros(11), np.zeros(11)])
    op = OnlineProjector(ref)
    resolved = []
    for x in np.linspace(0, 1, 101):
        resolved += op.update([x, 0.01, 0.0])
    assert [j for j, _ in resolved][:10] == list(range(10))  # known before the cycle ends
    assert np.allclose([k for _, k in resolved[:10]], np.arange(10) * 10, atol=1e-9)


def test_dtw_on_identical_paths_is_the_identity():
    ref = _curve(np.linspace(0, 1, 50))
    assert np.allclose(dtw_align(ref, ref), np.arange(50))


def test_dtw_follows_a_stop():
    ref = _curve(np.linspace(0, 1, 30))
    meas = np.vstack([ref[:10], np.repeat(ref[10:11], 20, axis=0), ref[11:]])  # stands still at sample 10
    kappa = dtw_align(ref, meas)
    assert kappa[9] == pytest.approx(9)
    assert kappa[10] == pytest.approx(10 + 9.5)
    assert kappa[11] == pytest.approx(30)


def test_phase_alignment_by_hand():
    meas_phase = np.array([1.0, 0.8, 0.8, 0.6, 0.4])   # the robot stopped at phase 0.8 for one sample
    kappa = phase_align(np.array([1.0, 0.9, 0.8, 0.5, 0.4]), meas_phase)
    assert np.allclose(kappa, [0.0, 0.5, 1.0, 3.5, 4.0])


def test_the_registry_lists_the_three_methods_and_names_the_closest_for_a_typo():
    from hrc_cli.errors import InputError
    from hrc_cli.learn import ALIGNERS
    from hrc_cli.learn.learner import align_dtw

    assert ALIGNERS.names() == ("projection", "dtw", "phase")
    assert ALIGNERS.get("dtw") is align_dtw and all(ALIGNERS.help(m) for m in ALIGNERS)
    with pytest.raises(InputError, match=r"unknown alignment method 'dwt' \(did you mean 'dtw'\?\)"):
        ALIGNERS.get("dwt")


def test_sample_at_and_tangents():
    v = np.arange(10.0)[:, None] * np.array([1.0, 2.0])
    assert np.allclose(sample_at(v, np.array([0.5, 8.25, 20.0])), [[0.5, 1.0], [8.25, 16.5], [9.0, 18.0]])
    t = path_tangents(np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]]))
    assert np.allclose(t[:, 0], 1.0)


def test_backward_wiggle_of_the_reference_needs_chord_tangents_or_the_gap_guard():
    """A demonstration that jitters 1 mm while leaving the groove: a plane facing back would only be
    crossed at the far end of the measured cycle (the path comes back down into the end groove)."""
    from hrc_cli.learn.align import chord_tangents

    z = np.concatenate([[0.0, 0.0005, 0.001, 0.0008, 0.0006, 0.0004], np.linspace(0.0006, 0.05, 20)])  # up, down, up
    up = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    over = np.column_stack([np.zeros(30), np.linspace(0.0, 0.3, 30), np.full(30, 0.05)])
    down = np.column_stack([np.zeros(20), np.full(20, 0.3), np.linspace(0.05, 0.0, 20)])
    ref = np.vstack([up, over[1:], down[1:]])
    meas = np.vstack([np.column_stack([np.zeros(50), np.zeros(50), np.linspace(0, 0.05, 50)]),
                      np.column_stack([np.zeros(100), np.linspace(0, 0.3, 100), np.full(100, 0.05)]),
                      np.column_stack([np.zeros(50), np.full(50, 0.3), np.linspace(0.05, 0.0, 50)])])
    naive = project(ref, meas)
    assert naive[3] > 150          # the plane at j = 3 faces back: "crossed" only in the end groove
    fixed = project(ref, meas, chord_tangents(ref, 0.01))
    guarded = project(ref, meas, max_gap=0.02)
    for kappa in (fixed, guarded):
        p = sample_at(meas, kappa)
        assert np.max(np.linalg.norm(p - ref, axis=1)) < 0.02
        assert np.all(np.diff(kappa) >= 0)
