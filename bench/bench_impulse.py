"""Force-impulse intention (seed 000 Eq. 11 + Kalman): both rules on a population of people, and the per-sample cost.

Part 1 — ``--people`` simulated people of the profile's ``[population]`` (docs/operator.md; person K
with session seed K) through the full MuJoCo session (``hrc collaborate --intent impulse --operators
N``: the impedance-coupled hand with tremor, motor noise and delay, and its communicative push / pull
pulses, docs/intent-impulse.md), once per rule (``template``, the default, ``level`` and ``paper``,
Eq. 11 as written), on the same people. Printed per rule: the median / min / max over the people of segment
accuracy, delay p50 / p95 / max and the Hausdorff distance to the intended path, against the bars
of issue 15 (segments >= 95 %, p95 delay <= 150 ms, Hausdorff <= 1 mm).

Part 2 — per-sample cost of the product's code path on a recorded session (person 0's run of part
1: its ``/tcp/wrench``, ``/tcp/twist`` and ``/reference/pose``): ``ImpulseClassifier.update`` (Kalman
on 6 axes + Eq. 11 + phases) and the profile's ``[intent] rule`` (``template``: ``PulseTemplateRule.update``) on top, target <= 20 µs median, side by
side with the textbook numpy Kalman filter (12-state matrices, filterpy's equations) doing only the
filtering, in the same process.

Usage: python bench/bench_impulse.py [--people 20] [--rules template,level,paper]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hrc_cli.io.profiles import load_profile

PROFILE = "curtain-wall-intent"
BARS = {"segment_accuracy": (">=", 95.0), "detection_delay_p95_s": ("<=", 150.0), "hausdorff_intended_max_m": ("<=", 1.0)}


def population(rule: str, people: int, out: Path) -> dict:
    """The session for ``people`` persons (``hrc_cli.sessions.population``), quiet; its summary."""
    from hrc_cli.sessions import SessionArgs
    from hrc_cli.sessions import impulse as session
    from hrc_cli.sessions import population as pop
    from hrc_cli.ui import Ui

    args = SessionArgs(profile=load_profile(PROFILE), driver="sim", out_dir=out, ui=Ui(quiet=True), seed=0, runs=1, rule=rule)
    return pop.run(args, session, operators=people, first=0)


def print_population(rule: str, summary: dict) -> None:
    print(f"{'':<44} {'median':>8} {'min':>8} {'max':>8}")
    for m in summary["metrics"]:
        bar = BARS.get(m["key"])
        verdict = ""
        if bar is not None and m["median"] is not None:
            worst = m["min"] if bar[0] == ">=" else m["max"]
            ok = worst >= bar[1] if bar[0] == ">=" else worst <= bar[1]
            verdict = f"  [bar {bar[0]} {bar[1]:g} for every person: {'met' if ok else 'NOT met'}]"
        vals = [m[k] for k in ("median", "min", "max")]
        print(f"{m['label']:<44} " + " ".join(f"{v:>8.3g}" if v is not None else f"{'n/a':>8}" for v in vals) + verdict)


def recorded_cost(recording: Path) -> np.ndarray:
    """µs per sample of ImpulseClassifier.update + the profile's rule's update on a recorded session."""
    from hrc_cli.intent.impulse import (
        ImpulseClassifier,
        ImpulseParams,
        _resample,
        make_level_rule,
        path_tangents,
    )
    from hrc_cli.io.recording import read_recording

    rec = read_recording(recording)
    ws, vs, ref = rec.streams["/tcp/wrench"], rec.streams["/tcp/twist"], rec.streams["/reference/pose"]
    t = np.asarray(ws.t, float)
    wrench = np.column_stack([np.asarray(ws.force, float), np.asarray(ws.torque, float)]).tolist()
    vel = _resample(np.asarray(vs.t, float), np.asarray(vs.lin, float), t).tolist()
    tangent = path_tangents(_resample(np.asarray(ref.t, float), np.asarray(ref.pos, float), t)).tolist()
    params = ImpulseParams.from_profile(load_profile(PROFILE))
    clf, rule = ImpulseClassifier(params), make_level_rule(params)
    assert rule is not None, "the profile's [intent] rule has no level rule"

    class Row:
        __slots__ = ("lin_vel", "t", "wrench")

    row, out, moving = Row(), [], False
    for i in range(t.size):
        row.t, row.wrench, row.lin_vel = float(t[i]), wrench[i], vel[i]
        u = tangent[i]
        t0 = time.perf_counter_ns()
        clf.update(row, direction=u)
        x, d = clf.filtered
        rule.update(row.t, u[0] * x[0] + u[1] * x[1] + u[2] * x[2], u[0] * d[0] + u[1] * d[1] + u[2] * d[2], moving)
        out.append(time.perf_counter_ns() - t0)
        moving = moving or rule.level == 1
    return np.asarray(out, float) / 1e3


class NumpyKalman:
    """Textbook KF as filterpy writes it: x (12,), P (12,12); predict x=Fx, P=FPF'+Q; update with H (6,12)."""

    def __init__(self, dt: float, q: float, r: float) -> None:
        f1 = np.array([[1.0, dt], [0.0, 1.0]])
        q1 = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        self.F = np.kron(np.eye(6), f1)
        self.Q = np.kron(np.eye(6), q1)
        self.H = np.kron(np.eye(6), np.array([[1.0, 0.0]]))
        self.R = r * np.eye(6)
        self.x = np.zeros(12)
        self.P = np.eye(12) * 25.0
        self.I = np.eye(12)

    def step(self, z: np.ndarray) -> np.ndarray:
        self.x = self.F @ self.x
        self.P = self.F @ self.P @ self.F.T + self.Q
        y = z - self.H @ self.x
        S = self.H @ self.P @ self.H.T + self.R
        K = self.P @ self.H.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        self.P = (self.I - K @ self.H) @ self.P
        return self.x


def cost_alternatives(n: int = 5000) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    zs = rng.normal(0.0, 0.5, size=(n, 6))
    out: dict[str, np.ndarray] = {}
    kf = NumpyKalman(0.002, 400.0, 0.25)
    ts = []
    for z in zs:
        t0 = time.perf_counter_ns()
        kf.step(z)
        ts.append(time.perf_counter_ns() - t0)
    out["numpy Kalman, 12 states (filterpy's equations), filter only"] = np.array(ts) / 1e3
    try:
        from filterpy.kalman import KalmanFilter  # optional

        f = KalmanFilter(dim_x=12, dim_z=6)
        f.F, f.Q, f.H, f.R, f.P = kf.F, kf.Q, kf.H, kf.R, np.eye(12) * 25.0
        ts = []
        for z in zs:
            t0 = time.perf_counter_ns()
            f.predict()
            f.update(z)
            ts.append(time.perf_counter_ns() - t0)
        out["filterpy KalmanFilter, filter only"] = np.array(ts) / 1e3
    except ImportError:
        pass
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--people", type=int, default=20)
    ap.add_argument("--rules", default="template,level,paper", help="comma-separated rules, each on the same people")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        first_run = None
        for rule in a.rules.split(","):
            t0 = time.perf_counter()
            out = Path(tmp) / rule
            summary = population(rule, a.people, out)
            print(f"\n[1] rule {rule}: {a.people} people of [population], full sim session ({time.perf_counter() - t0:.1f} s)")
            print_population(rule, summary)
            first_run = first_run or out / "person-000" / "run-00.mcap"
        cost = recorded_cost(first_run)
    print("\n[2] per-sample cost (µs) on person 0's recorded session, same process")
    print(f"{'':<62} {'median':>7} {'p99':>7}")
    print(f"{'ImpulseClassifier.update + the profile rule update':<62} {np.median(cost):>7.2f} {np.percentile(cost, 99):>7.2f}"
          f"  [target <= 20 µs median: {'met' if np.median(cost) <= 20 else 'NOT met'}]")
    for name, c in cost_alternatives().items():
        print(f"{name:<62} {np.median(c):>7.2f} {np.percentile(c, 99):>7.2f}  (ratio {np.median(c) / np.median(cost):.1f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
