"""Diagnosis of issue 15 (soft hands): the robot's measured lateral deviation against the person's intended one.

Reads a population run of ``hrc collaborate --profile rod-groove --operators N`` (simulation only: it
uses the person's intended hand position, the ground truth no method may read) and prints, per person,
over the middle of the path (40-60 % of its length) in cycles 1 and N: the robot's lateral stiffness in
that cycle, the gain of the measured deviation ``d = p_m - p_l`` on the intended one ``d_h = h - p_l``
(least squares), the quasi-static series-spring value ``K_h / (K_h + K_r)``, and the ratio of their
mean squares (what Eq. 13 sees of the person's variability).

With ``--person K`` (a run written since the session saves each cycle's force, reference frame and
Eq. 13 input): per cycle and per segment of the path (start, middle, end), the mean squares on the two
lateral axes (n, b of the reference's frame) of the measured deviation ``d``, the rule's estimate
(what Eq. 13 took) and the intended one ``d_h`` (ground truth), and the error of the estimate split
into the person's force terms. Then Eqs. 13 and 20 replayed offline on that cycle's data with each
of these three as the input (the same recursion, RBF encoding and bounds): the stiffness each would
have learned (open loop: the cycles' motion is the run's).

    PYTHONPATH=. python scripts/softhand_diagnosis.py runs/rod-dev
    PYTHONPATH=. python scripts/softhand_diagnosis.py runs/p10 --person 10
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.io.profiles import load_profile
from hrc_cli.learn.align import chord_tangents, sample_at
from hrc_cli.learn.basis import PhaseBasis
from hrc_cli.learn.learner import LearningRates
from hrc_cli.learn.metrics import normalised_path_length
from hrc_cli.learn.policy import sym_to_vec, vec_to_sym
from hrc_cli.learn.stiffness import (
    StiffnessBounds,
    across_path,
    covariance_update,
    stiffness_path_frame,
    to_path_frame,
)
from hrc_cli.sessions.learning import SEGMENTS, LearningConfig

MIDDLE = SEGMENTS["middle"]


def cycle_rows(person_dir: Path, k_min: float, chord: float) -> list[tuple[float, float, float, float]]:
    """Per cycle: (lateral K_r in the middle, gain d on d_h, mean |d|^2, mean |d_h|^2), both in m^2."""
    z = np.load(person_dir / "learning.npz")
    cycles = json.loads((person_dir / "summary.json").read_text())["cycles"]
    out = []
    for c in range(1, cycles + 1):
        ref = z["demo_grid_pos"] if c == 1 else z[f"c{c - 1:02d}_grid_pos"]
        k_r = np.full(ref.shape[0], k_min) if c == 1 else z[f"c{c - 1:02d}_grid_kdiag"][:, 1:].mean(axis=1)
        pos, gt = z[f"c{c:02d}_pos"], z[f"c{c:02d}_gt_pos"]
        lag = pos.shape[0] - gt.shape[0]  # the ground truth starts with the loop's first step
        kappa = np.clip(z[f"c{c:02d}_kappa_projection"] - lag, 0.0, None)
        t = chord_tangents(ref, chord)
        d = across_path(sample_at(pos[lag:], kappa) - ref, t)
        d_h = across_path(sample_at(gt, kappa) - ref, t)
        u = normalised_path_length(ref)
        m = (u >= MIDDLE[0]) & (u <= MIDDLE[1])
        gain = float(np.sum(d[m] * d_h[m]) / np.sum(d_h[m] * d_h[m]))
        out.append((float(k_r[m].mean()), gain, float(np.mean(np.sum(d[m] ** 2, 1))), float(np.mean(np.sum(d_h[m] ** 2, 1)))))
    return out


def population(run_dir: str) -> None:
    pop = json.loads((Path(run_dir) / "summary.json").read_text())
    profile = load_profile(pop["profile"])
    k_min = StiffnessBounds.from_profile(profile).k_min  # cycle 1 runs on the initial (most compliant) stiffness
    chord = LearningRates.from_profile(profile).tangent_chord
    print("person  K_h   K_r c1->cN  gain c1 (series)  gain cN (series)  |d|^2/|d_h|^2 c1 cN  |d_h|^2 c1 cN (mm^2)")
    for p in pop["persons"]:
        if p["error"] is not None:
            continue
        k_h = p["operator"]["stiffness"]
        rows = cycle_rows(Path(p["out_dir"]), k_min, chord)
        (k1, g1, m1, h1), (kn, gn, mn, hn) = rows[0], rows[-1]
        print(f"{p['person']:6d} {k_h:4.0f} {k1:5.0f}->{kn:4.0f}   {g1:.2f} ({k_h / (k_h + k1):.2f})"
              f"       {gn:.2f} ({k_h / (k_h + kn):.2f})       {m1 / h1:.3f} {mn / hn:.3f}"
              f"      {1e6 * h1:.1f} {1e6 * hn:.1f}")


def lateral(v: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Components (G, 2) of vectors (G, 3) on the frame's normal and binormal (columns 1, 2)."""
    return np.einsum("gi,gij->gj", v, frame[:, :, 1:])


def cycle_inputs(z: Any, c: int, align: str) -> dict[str, np.ndarray]:
    """Cycle ``c``'s grid vectors (G, 3): measured ``d``, the rule's estimate, the intended ``d_h``, and
    the person's force terms across the path, plus the reference frame and normalised path length."""
    ref = z["demo_grid_pos"] if c == 1 else z[f"c{c - 1:02d}_grid_pos"]
    pos, gt = z[f"c{c:02d}_pos"], z[f"c{c:02d}_gt_pos"]
    lag = pos.shape[0] - gt.shape[0]  # the ground truth starts with the loop's first step
    kappa = z[f"c{c:02d}_kappa_{align}"]
    return {
        "frame": z[f"c{c:02d}_ref_frame"], "u": normalised_path_length(ref),
        "d": z[f"c{c:02d}_dp"], "est": z[f"c{c:02d}_d_var"],
        "d_h": sample_at(gt, np.clip(kappa - lag, 0.0, None)) - ref,
        "force": sample_at(z[f"c{c:02d}_force"], kappa),
    }


def replay(z: Any, cycles: int, key: str, cfg: LearningConfig, align: str, alpha_x: float) -> list[np.ndarray]:
    """Eqs. 13 and 20 replayed with input ``key`` of :func:`cycle_inputs`: lateral stiffness (G,) after each cycle."""
    s = z["grid_phase"]
    basis = PhaseBasis(cfg.n_basis, phase_end=float(np.exp(-alpha_x)))
    sigma = vec_to_sym(basis.eval(basis.fit(s, sym_to_vec(np.tile(cfg.initial_variance * np.eye(3), (s.size, 1, 1)))), s))
    out = []
    for c in range(1, cycles + 1):
        x = cycle_inputs(z, c, align)
        sig = covariance_update(sigma, x[key], cfg.rates.zeta_p)
        sigma = vec_to_sym(basis.eval(basis.fit(s, sym_to_vec(sig), cfg.rates.ridge), s))
        kd = stiffness_path_frame(to_path_frame(sigma, x["frame"]), np.zeros(s.size), cfg.bounds)
        out.append(kd[:, 1:])
    return out


def segment(u: np.ndarray, v: np.ndarray, name: str) -> np.ndarray:
    lo, hi = SEGMENTS[name]
    return v[(u >= lo) & (u <= hi)].mean(axis=0)


def person(run_dir: str, k: int) -> None:
    """The per-cycle, per-segment table of one person (module doc)."""
    pop = json.loads((Path(run_dir) / "summary.json").read_text())
    row = next(p for p in pop["persons"] if p["person"] == k)
    d = Path(row["out_dir"])
    z = np.load(d / "learning.npz")
    summ = json.loads((d / "summary.json").read_text())
    cfg = LearningConfig.from_profile(load_profile(pop["profile"]))
    alpha_x = json.loads((d / "policy.json").read_text())["alpha_x"]
    op = row["operator"]
    print(f"person {k}: " + ", ".join(f"{n} {v:.4g}" for n, v in op.items())
          + f"; rule {cfg.rates.variance}, K^ {cfg.rates.hand_stiffness:g} N/m")
    print("mean squares on the lateral axes (n, b), mm^2: measured d | estimate (Eq. 13 input) | intended d_h |"
          " error of the estimate (est - d_h)")
    print("cycle seg      d: n    b    est: n    b     d_h: n    b    err: n    b   K_r before (n, b)")
    k_prev = np.full((z["grid_phase"].size, 2), cfg.bounds.k_min)
    for c in range(1, summ["cycles"] + 1):
        x = cycle_inputs(z, c, summ["align"])
        sq = {key: 1e6 * lateral(x[key], x["frame"]) ** 2 for key in ("d", "est", "d_h")}
        err = 1e6 * (lateral(x["est"] - x["d_h"], x["frame"])) ** 2
        for seg in SEGMENTS:
            m = {key: segment(x["u"], v, seg) for key, v in sq.items()}
            e = segment(x["u"], err, seg)
            kr = segment(x["u"], k_prev, seg)
            print(f"{c:5d} {seg:6s} {m['d'][0]:7.2f} {m['d'][1]:5.2f} {m['est'][0]:8.2f} {m['est'][1]:5.2f}"
                  f" {m['d_h'][0]:8.2f} {m['d_h'][1]:5.2f} {e[0]:8.2f} {e[1]:5.2f}   {kr[0]:5.0f} {kr[1]:5.0f}")
        k_prev = z[f"c{c:02d}_grid_kdiag"][:, 1:]
    u = normalised_path_length(z["final_pos"])
    print("Eqs. 13, 20 replayed offline: lateral stiffness start / middle / end (N/m) and ratio after the last cycle;"
          " (n, b) in the middle")
    kd_run = z["final_kdiag"][:, 1:]
    rows = [("run (recorded)", kd_run)] + [(name, replay(z, summ["cycles"], key, cfg, summ["align"], alpha_x)[-1])
                                         for name, key in (("measured d (paper)", "d"), ("the rule's estimate", "est"),
                                                           ("intended d_h (truth)", "d_h"))]
    for name, kd in rows:
        lat = kd.mean(axis=1)
        seg = {n: segment(u, lat, n) for n in SEGMENTS}
        mid = segment(u, kd, "middle")
        ratio = min(seg["start"], seg["end"]) / seg["middle"]
        print(f"  {name:22s} {seg['start']:6.0f} / {seg['middle']:5.0f} / {seg['end']:5.0f}  ratio {ratio:5.2f}"
              f"   middle n {mid[0]:5.0f}, b {mid[1]:5.0f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--person", type=int, default=None, help="one person's per-cycle table and the offline replay")
    a = ap.parse_args()
    if a.person is None:
        population(a.run_dir)
    else:
        person(a.run_dir, a.person)
