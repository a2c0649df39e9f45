"""`hrc teach` / `hrc replay` on the simulation: real-time factor with the full control loop and recording.

Rows, all in this run on the same curtain-wall model (UR5e-like arm, 5 kg plate, 1 ms physics step,
500 Hz control):

  mj_step alone                 a bare Python loop of ``mujoco.mj_step`` (the ceiling; measured earlier: 90x)
  teach: full loop + recording  ControlLoop in teach mode: SimArm with the simulated operator every
                                period, watchdog, 7 topics per period to MCAP (what `hrc teach` runs)
  replay: full loop + recording ControlLoop in servo mode: our DMP stepper, limiter, servo, 5 topics
  replay, movement_primitives   the same loop with movement_primitives' CartesianDMP.step (Cython RK4)
                                as the reference source, fitted to the same demonstration

Real-time factor = simulated seconds / wall seconds (and / process CPU seconds, which other jobs on
the machine disturb less). Loop step = one period's work excluding the physics advance (state read,
checks, reference, command, recording), p50/p99 in µs; period = wall time per 2 ms period including
the physics (mean). Target (issue 3): >= 20x for teach and replay. Numbers, never assertions.

``--baseline-src DIR`` runs the same rows, in the same run, on another source tree (a directory with an
``hrc_cli`` package, e.g. ``git worktree add /tmp/before REV``), alternating baseline and current
repeat by repeat so both see the same machine state, and prints both tables (before / after).
Under each table, every repeat's wall real-time factor (the spread a shared host gives).

Usage: python bench/bench_sim_loop.py [--repeats 3] [--baseline-src DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from hrc_cli.control.loop import ControlLoop, Reference, StepperReference
from hrc_cli.control.safety import SafetyLimits
from hrc_cli.drivers import open_arm
from hrc_cli.drivers.sim.operator import operator_from_profile
from hrc_cli.io.profiles import load_profile
from hrc_cli.io.recording import RecordingWriter, read_recording
from hrc_cli.motion.dmp import CartesianDMP, DmpParams


def bare_mj_step(prof, seconds: float) -> tuple[float, float]:
    arm = open_arm("sim", prof, seed=0)
    m = arm.model
    d = mujoco.MjData(m)
    d.qpos[:] = arm.sm.home_q
    n = round(seconds / m.opt.timestep)
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return seconds / (time.perf_counter() - w0), seconds / (time.process_time() - c0)


def teach(prof, path: Path):
    arm = open_arm("sim", prof, seed=0)
    with arm, RecordingWriter(path) as rec:
        loop = ControlLoop(arm, SafetyLimits.from_profile(prof), mode="teach", recorder=rec)
        c0 = time.process_time()
        res = loop.run(stop_when=lambda c: bool(c.ground_truth) and c.ground_truth.get("done", 0.0) >= 1.0)
        cpu = time.process_time() - c0
    return res, cpu


class MpReference:
    """movement_primitives' CartesianDMP as a reference source (its own step; nu unsupported, = 1)."""

    def __init__(self, traj, n_weights: int, dt: float) -> None:
        from movement_primitives.dmp import CartesianDMP as MpDMP

        t = traj.t - traj.t[0]
        q = traj.quat[:, [3, 0, 1, 2]]  # xyzw -> wxyz
        y = np.hstack([traj.pos, q])
        self.dmp = MpDMP(execution_time=float(t[-1]), dt=dt, n_weights_per_dim=n_weights, int_dt=dt)
        self.dmp.imitate(t, y)
        self.dmp.configure(start_y=y[0], goal_y=y[-1])
        self.y, self.yd = y[0].copy(), np.zeros(6)
        self.t, self.T = 0.0, float(t[-1])

    def next(self, dt: float, nu: float) -> Reference:
        self.y, self.yd = self.dmp.step(self.y, self.yd)
        self.t += dt
        q = self.y[3:7]
        return Reference(self.y[:3].copy(), np.array([q[1], q[2], q[3], q[0]]), self.yd[:3].copy(),
                         self.yd[3:].copy(), float("nan"), self.t >= self.T)


def replay(prof, reference_factory, path: Path):
    arm = open_arm("sim", prof, seed=0, operator=operator_from_profile(prof, seed=0, kind="follow"))
    with arm:
        loop = ControlLoop(arm, SafetyLimits.from_profile(prof), mode="servo")
        with RecordingWriter(path) as rec:
            loop.recorder = rec
            ref = reference_factory()
            c0 = time.process_time()
            res = loop.run(ref, settle=0.2)
            cpu = time.process_time() - c0
    return res, cpu


Row = tuple[float, float, "dict | None", float, float]  # RTF wall, RTF cpu, step stats, tracking RMS, period µs


def measure(repeats: int) -> dict[str, list[Row]]:
    """All rows, ``repeats`` times each, in this process (whatever ``hrc_cli`` it imports)."""
    prof = load_profile("default")
    tmp = Path(tempfile.mkdtemp(prefix="bench_sim_loop_"))
    rows: dict[str, list[Row]] = {}

    for _ in range(repeats):
        w, c = bare_mj_step(prof, 4.0)
        rows.setdefault("mj_step alone", []).append((w, c, None, float("nan"), 1e3 / w))
    demo_path = tmp / "teach.mcap"
    for _ in range(repeats):
        res, cpu = teach(prof, demo_path)
        rows.setdefault("teach: full loop + recording", []).append(
            (res.realtime_factor, res.duration / cpu, res.step_stats(), float("nan"), res.wall_s / res.samples * 1e6))
    demo = read_recording(demo_path).trajectory("/tcp/pose")
    params = DmpParams.from_profile(prof)
    dmp = CartesianDMP.fit(demo, params)
    period = 1.0 / prof.section("robot").float("control_rate_hz", 500.0)

    def ours():
        st = dmp.stepper()
        return StepperReference(st)

    refs = {"replay: full loop + recording (hrc DMP)": ours}
    try:
        MpReference(demo, params.n_basis, period)
        refs["replay: same loop, movement_primitives DMP"] = lambda: MpReference(demo, params.n_basis, period)
    except ImportError:
        print("movement_primitives not installed: `make bench` installs it (pip install '.[bench]')", file=sys.stderr)
    for name, factory in refs.items():
        for _ in range(repeats):
            res, cpu = replay(prof, factory, tmp / "replay.mcap")
            rows.setdefault(name, []).append((res.realtime_factor, res.duration / cpu, res.step_stats(),
                                              res.tracking()["rms_m"], res.wall_s / res.samples * 1e6))
    return rows


def table(rows: dict[str, list[Row]], title: str) -> None:
    print(f"\n{title}")
    print(f"{'loop':46s} {'RTF wall (x)':>12s} {'RTF cpu (x)':>12s} {'period (µs)':>12s} {'step p50 (µs)':>14s} "
          f"{'step p99 (µs)':>14s} {'track RMS (mm)':>15s}")
    for name, vals in rows.items():
        wall = float(np.median([v[0] for v in vals]))
        cpu = float(np.median([v[1] for v in vals]))
        per = float(np.median([v[4] for v in vals]))
        st = [v[2] for v in vals if v[2] is not None]
        p50 = float(np.median([s["p50_us"] for s in st])) if st else float("nan")
        p99 = float(np.median([s["p99_us"] for s in st])) if st else float("nan")
        rms = float(np.median([v[3] for v in vals])) * 1e3
        print(f"{name:46s} {wall:12.1f} {cpu:12.1f} {per:12.1f} {p50:14.1f} {p99:14.1f} {rms:15.3f}")
    print("every repeat, RTF wall (x), in run order:")
    for name, vals in rows.items():
        print(f"  {name:44s} " + " ".join(f"{v[0]:.1f}" for v in vals))


def _subprocess_rows(src: str | None, repeats: int) -> dict[str, list[Row]]:
    """The rows measured by a fresh interpreter importing ``hrc_cli`` from ``src`` (None: this tree)."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(Path(src).resolve()), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    out = subprocess.run([sys.executable, __file__, "--json", "--repeats", str(repeats)], env=env,
                         capture_output=True, text=True, check=True).stdout
    return {k: [tuple(r) for r in v] for k, v in json.loads(out).items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline-src", default=None, help="source tree to compare with, in the same run")
    ap.add_argument("--json", action="store_true", help="print the raw rows as JSON (used by --baseline-src)")
    args = ap.parse_args()
    head = (f"simulated operator + UR5e-like arm + 5 kg panel, 1 ms physics, 500 Hz loop; median of {args.repeats}; "
            f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    if args.json:
        print(json.dumps(measure(args.repeats)))
        return
    if args.baseline_src is None:
        table(measure(args.repeats), head)
    else:  # alternate before / after, one repeat each, so both see the same machine state
        before: dict[str, list[Row]] = {}
        after: dict[str, list[Row]] = {}
        for _ in range(args.repeats):
            for src, acc in ((args.baseline_src, before), (None, after)):
                for k, v in _subprocess_rows(src, 1).items():
                    acc.setdefault(k, []).extend(v)
        table(before, f"BEFORE ({args.baseline_src}): {head}")
        table(after, f"AFTER (this tree): {head}")
    print("target: teach and replay >= 20x with the full loop and recording (issue 3)")


if __name__ == "__main__":
    main()
