"""Diagnosis of issue 15 (soft hands): the robot's measured lateral deviation against the person's intended one.

Reads a population run of ``hrc collaborate --profile rod-groove --operators N`` (simulation only: it
uses the person's intended hand position, the ground truth no method may read) and prints, per person,
over the middle of the path (40-60 % of its length) in cycles 1 and N: the robot's lateral stiffness in
that cycle, the gain of the measured deviation ``d = p_m - p_l`` on the intended one ``d_h = h - p_l``
(least squares), the quasi-static series-spring value ``K_h / (K_h + K_r)``, and the ratio of their
mean squares (what Eq. 13 sees of the person's variability).

    PYTHONPATH=. python scripts/softhand_diagnosis.py runs/rod-dev
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from hrc_cli.io.profiles import load_profile
from hrc_cli.learn.align import chord_tangents, sample_at
from hrc_cli.learn.learner import LearningRates
from hrc_cli.learn.metrics import normalised_path_length
from hrc_cli.learn.stiffness import StiffnessBounds, across_path

MIDDLE = (0.4, 0.6)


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


def main(run_dir: str) -> None:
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


if __name__ == "__main__":
    main(sys.argv[1])
