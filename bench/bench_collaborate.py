"""`hrc collaborate` end to end on the MuJoCo sim: the three --align methods on the same seeded rod scenario.

For each method: 8 learning cycles of the rod-groove profile (seed 0), then the distance measure of
the learned path against the operator's intended path after cycle 1 and after cycle 8 (sum over 100
arc-length nodes, mm), the max deviation (mm), the stiffness ratio ends : middle, the speed profile
error, and the cost (wall seconds per simulated second). The issue's bars after 8 cycles: deviation
<= 2 mm, ratio >= 3, speed error <= 10 %; a cycle of ~8 s simulated well under 10 s of wall time.
On the sim the robot tracks its reference closely (servo arm), so the alignment methods differ less
than in the kinematic model of bench_align.py, where the robot lags its commanded point.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "disable")

from hrc_cli.io.profiles import load_profile
from hrc_cli.sessions import SessionArgs
from hrc_cli.sessions.learning import run
from hrc_cli.ui import Ui

CYCLES = int(os.environ.get("HRC_BENCH_CYCLES", "8"))


def main() -> int:
    print(f"hrc collaborate --driver sim --profile rod-groove --cycles {CYCLES} --seed 0, per --align method")
    head = (f"{'align':<11} {'DM cycle 1':>10} {'DM final':>9} {'dev max (mm)':>12} {'K ratio':>8} "
            f"{'speed err':>9} {'sim s':>6} {'wall s':>7} {'wall/sim':>8}")
    print(head)
    with tempfile.TemporaryDirectory() as tmp:
        for method in ("phase", "dtw", "projection"):
            args = SessionArgs(profile=load_profile("rod-groove"), driver="sim", out_dir=Path(tmp) / method,
                               ui=Ui(quiet=True), seed=0, cycles=CYCLES, align=method)
            try:
                s = run(args)
            except Exception as exc:  # a bench reports, it does not stop the other methods
                print(f"{method:<11} failed: {exc}")
                continue
            f, per = s["final"], s["per_cycle"]
            sim = sum(c["duration_s"] for c in per)
            wall = sum(c["wall_s"] for c in per)
            print(f"{method:<11} {per[0]['distance_measure']:>10.1f} {f['distance_measure']:>9.1f} "
                  f"{f['deviation_max_mm']:>12.2f} {f['stiffness_ratio_ends_to_middle']:>8.2f} "
                  f"{f['speed_profile_error_max']:>9.3f} {sim:>6.1f} {wall:>7.1f} {wall / sim:>8.3f}")
    print("bars (8 cycles): dev max <= 2 mm, K ratio >= 3, speed err <= 0.10; wall/sim well under 1")
    return 0


if __name__ == "__main__":
    sys.exit(main())
