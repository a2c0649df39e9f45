"""Alignment methods side by side (seed 001 Sec. III-IV, Fig. 4): accuracy of the learned average and time.

Part 1 — accuracy, one learning cycle as in the paper's Fig. 4. A *kinematic model* of one
repetition (not the MuJoCo sim: the sim gives only a few repetitions per minute, see
``bench_collaborate.py`` for the end-to-end runs): the robot's reference is the learned path of the
rod-groove task (the operator's nominal path); in this cycle the operator reshapes the middle of it
(a smooth 4 mm bump, twice the scenario's per-cycle variability) and modulates the speed, with one 1 s stop; the measured TCP lags its commanded
point along the path (tracking / friction / tangential compliance, ``lag_s`` of motion) and carries
0.1 mm sensor noise, sampled at 500 Hz. Each method aligns the measured cycle to the reference
phases and the average ``p_l + 0.5 (p_m - p_l)`` (Eqs. 6-7 with zeta = 0.5) is compared with the
operator's intended path by the distance measure (sum over 100 arc-length nodes of the distance, mm;
hrc_cli/learn/metrics.py); the column "vs ideal" compares it with the ideal average
``p_l + 0.5 (p_intended - p_l)`` instead (the alignment error alone). Paper: same-phase 29.86, DTW 14.76,
projection 16.03. Bar: projection within 20 % of DTW, both <= 0.67 x same-phase.

Part 2 — time to align a time-warped noisy copy (3D, 0.1 mm noise) of N samples to N reference
points: hrc projection (batch, pure Python crossing recursion, no guard), hrc projection online (per sample),
dtaidistance DTW warping path (C), and its 10 % window. Bar: projection >= 10x faster than
dtaidistance's DTW path, online <= 10 us per sample.

Part 3 — the same on the session's own data: ``hrc collaborate`` runs three cycles in-process and each
cycle's reference grid and samples are aligned again with ``align_cycle``, the function the session
calls (the column "in session" is the session's own measurement of it).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dtaidistance import dtw_ndim

from hrc_cli.drivers.sim.scenario_rod import nominal_path
from hrc_cli.io.profiles import load_profile
from hrc_cli.learn.align import OnlineProjector, dtw_align, path_tangents, phase_align, project, sample_at
from hrc_cli.learn.learner import align_cycle
from hrc_cli.learn.metrics import arc_length, distance_measure

SEED = 7
RATE = 500.0
LAG_S = 0.25
BUMP = 0.004  # m, the operator reshapes the middle by 2 x the scenario's lateral_std
GRID = 300
TAU = 6.0
ALPHA = math.log(100.0)


def middle_window(u: np.ndarray, ends: float = 0.15, ramp: float = 0.15) -> np.ndarray:
    """The bump's shape along the path: 0 over the first and last ``ends`` of it, 1 in the middle,
    quintic ramps of ``ramp`` in between (the operator reshapes the middle, not the grooves)."""

    def step(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, 0.0, 1.0)
        return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)

    return step((u - ends) / ramp) * step((1.0 - ends - u) / ramp)


def scenario(seed: int = SEED) -> dict[str, np.ndarray]:
    """Reference grid, intended path and one measured repetition (kinematic model, see module doc)."""
    rng = np.random.default_rng(seed)
    profile = load_profile("rod-groove")
    path = nominal_path(profile, site="handle")
    s_path = arc_length(path)
    length = s_path[-1]
    u_path = s_path / length
    bump = middle_window(u_path)[:, None] * np.array([BUMP, 0.0, 0.6 * BUMP])
    intended = path + bump

    def at(arr: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(sigma, s_path, arr[:, k]) for k in range(3)])

    # reference: the learned path p_l on a phase grid evenly spaced in nominal time (a bell speed profile)
    u = np.linspace(0.0, 1.0, GRID)
    prog = u - np.sin(2 * np.pi * u) / (2 * np.pi)       # nominal progress (0..1), slow at both ends
    ref = at(path, prog * length)
    ref_phase = np.exp(-ALPHA * u)

    # one repetition: the phase integrated with the operator's speed factor, a stop of 1 s in the middle
    dt = 1.0 / RATE
    t, x, xs, nus = 0.0, 0.0, [], []
    stop_at, stopped_for = 0.55, 0.0
    while x < 1.0 and t < 60:
        nu = 1.25 + 0.25 * math.sin(2 * math.pi * t / 2.3 + rng.uniform(0, 0.1))
        if x >= stop_at and stopped_for < 1.0:
            nu, stopped_for = 0.0, stopped_for + dt
        x = min(x + nu * dt / TAU, 1.0)
        xs.append(x)
        nus.append(nu)
        t += dt
    xs = np.asarray(xs)
    tt = np.arange(xs.size) * dt
    # the robot lags its commanded point along the path by LAG_S seconds of motion
    lagged = np.interp(tt - LAG_S, tt, xs, left=0.0)
    prog_m = lagged - np.sin(2 * np.pi * lagged) / (2 * np.pi)
    meas = at(intended, prog_m * length) + rng.normal(0.0, 1e-4, (xs.size, 3))
    meas_phase = np.exp(-ALPHA * xs)
    ideal = ref + 0.5 * (at(intended, prog * length) - ref)
    return {"ref": ref, "ref_phase": ref_phase, "meas": meas, "meas_phase": meas_phase, "intended": intended,
            "ideal": ideal}


def accuracy() -> dict[str, float]:
    sc = scenario()
    out = {}
    tan = path_tangents(sc["ref"])
    kappas = {"phase": phase_align(sc["ref_phase"], sc["meas_phase"]), "dtw": dtw_align(sc["ref"], sc["meas"]),
              "projection": project(sc["ref"], sc["meas"], tan)}  # the primitives, on synthetic arrays (no policy)
    for method, kappa in kappas.items():
        avg = sc["ref"] + 0.5 * (sample_at(sc["meas"], kappa) - sc["ref"])
        out[method] = distance_measure(avg, sc["intended"])
        out[method + "/ideal"] = distance_measure(avg, sc["ideal"])
    return out


def warped_copy(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, n)
    w = u + 0.05 * np.sin(2 * np.pi * u)

    def f(v: np.ndarray) -> np.ndarray:
        return np.column_stack([v, 0.2 * np.sin(3 * v), 0.1 * v * v])

    return f(u), f(w) + rng.normal(0.0, 1e-4, (n, 3))


def best_of(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def timing() -> list[tuple[int, float, float, float, float]]:
    rows = []
    for n in (1000, 10_000):
        ref, meas = warped_copy(n)
        rep = 5 if n <= 1000 else 2
        # unguarded: the copy is warped by up to 6 cm along the path, beyond the session's 5 cm guard
        # (a rejected crossing rescans from the held pointer); part 3 times the guarded session path
        t_proj = best_of(lambda r=ref, m=meas: project(r, m), rep)
        t_dtw = best_of(lambda r=ref, m=meas: dtw_ndim.warping_path(r, m, use_c=True), 1 if n > 1000 else 3)
        t_win = best_of(lambda r=ref, m=meas, n=n: dtw_ndim.warping_path(r, m, use_c=True, window=n // 10), 1 if n > 1000 else 3)
        op_times = []
        for _ in range(2):
            op = OnlineProjector(ref)
            t0 = time.perf_counter()
            for x in meas:
                op.update(x)
            op.finish()
            op_times.append((time.perf_counter() - t0) / n)
        rows.append((n, t_proj, t_dtw, t_win, min(op_times)))
    return rows


def session_data(cycles: int = 3, seed: int = 0) -> list[tuple[Any, Any, Any, dict[str, float]]]:
    """Run ``hrc collaborate`` (sim, rod-groove, ``cycles`` cycles) in-process and keep, per cycle, what the
    session aligned: its reference tables, its measured samples, its rates and its own timings (ms)."""
    import tempfile

    from hrc_cli.sessions import SessionArgs
    from hrc_cli.sessions import learning as session
    from hrc_cli.ui import Ui

    kept = []
    real = session.align_all

    def spy(tab, cyc, rates, nodes=100):
        aligned = real(tab, cyc, rates, nodes)
        kept.append((tab, cyc, rates, {m: a.ms for m, a in aligned.items()}))
        return aligned

    session.align_all = spy
    try:
        with tempfile.TemporaryDirectory() as tmp:
            session.run(SessionArgs(profile=load_profile("rod-groove"), driver="sim", out_dir=Path(tmp), ui=Ui(quiet=True),
                                    seed=seed, cycles=cycles))
    finally:
        session.align_all = real
    return kept


def session_timing() -> list[tuple[int, int, float, float, float]]:
    """Per cycle: samples, grid, best-of-5 time (s) of the session's projection (``align_cycle``: chord
    tangents, ``max_gap`` guard) and of its DTW, and the DTW time the session itself measured."""
    rows = []
    for tab, cyc, rates, ms in session_data():
        t_proj = best_of(lambda a=tab, c=cyc, r=rates: align_cycle(a, c, "projection", r), 5)
        t_dtw = best_of(lambda a=tab, c=cyc, r=rates: align_cycle(a, c, "dtw", r), 3)
        rows.append((cyc.t.size, tab.pos.shape[0], t_proj, t_dtw, ms["projection"] / 1e3))
    return rows


def main() -> int:
    acc = accuracy()
    print(f"alignment accuracy, one learning cycle (kinematic model of the rod-groove repetition, seed {SEED})")
    print(f"{'method':<12} {'distance measure':>17} {'vs ideal':>9} {'paper':>8}")
    paper = {"phase": 29.86, "dtw": 14.76, "projection": 16.03}
    for m in ("phase", "dtw", "projection"):
        print(f"{m:<12} {acc[m]:>17.2f} {acc[m + '/ideal']:>9.2f} {paper[m]:>8.2f}")
    ok_close = abs(acc["projection"] - acc["dtw"]) <= 0.2 * acc["dtw"]
    ok_better = max(acc["projection"], acc["dtw"]) <= 0.67 * acc["phase"]
    print(f"bar: projection within 20 % of DTW: {'yes' if ok_close else 'NO'} "
          f"({acc['projection'] / acc['dtw']:.2f} x); both <= 0.67 x same-phase: {'yes' if ok_better else 'NO'} "
          f"({max(acc['projection'], acc['dtw']) / acc['phase']:.2f} x)")
    print()
    print("alignment time, time-warped 3D copy with 0.1 mm noise, N reference points x N samples")
    print(f"{'N':>7} {'hrc projection':>15} {'dtaidistance DTW':>17} {'DTW 10% window':>15} {'speed-up':>9} {'online / sample':>16}")
    for n, tp, td, tw, to in timing():
        print(f"{n:>7} {tp * 1e3:>12.2f} ms {td * 1e3:>14.1f} ms {tw * 1e3:>12.1f} ms {td / tp:>8.0f}x {to * 1e6:>13.2f} us")
    print("bar: projection >= 10x faster than dtaidistance's DTW path; online <= 10 us per sample")
    print()
    print("on the session's own data: hrc collaborate (sim, rod-groove, seed 0), each cycle aligned to its grid")
    print(f"{'samples':>8} {'grid':>5} {'projection':>11} {'DTW':>9} {'speed-up':>9} {'in session':>11}")
    for n, g, tp, td, ts in session_timing():
        print(f"{n:>8} {g:>5} {tp * 1e3:>8.2f} ms {td * 1e3:>6.1f} ms {td / tp:>8.1f}x {ts * 1e3:>8.2f} ms")
    print("bar: projection >= 10x faster than dtaidistance on the session's data")
    return 0


if __name__ == "__main__":
    sys.exit(main())
