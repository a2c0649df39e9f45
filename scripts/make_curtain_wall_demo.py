#!/usr/bin/env python3
"""Generate the shipped curtain-wall teaching demonstration (recordings/curtain-wall-demo.{csv,mcap}).

Until the simulation records a real teach session, this script makes a human-like demonstration of
seed 000's curtain-wall transport (Fig. 6): from the paper's start (-0.126751, -0.630049, 0.510334) to
its end (0.142561, -0.62661, 0.510393) m in the UR base frame, sampled at 125 Hz (UR CB3 rate):

- 0.3 s of holding still, a 4.0 s transport, 0.5 s of holding still;
- a minimum-jerk profile on a skewed time base (the peak speed comes at ~40 % of the motion: people
  accelerate faster than they brake),
- a lift of 12 mm and a sideways bump of 18 mm (the panel is carried around, not along a ruler),
  slightly asymmetric,
- a 9° yaw and ~2° pitch wobble of the tool (TCP pointing down, rx = pi),
- physiological tremor: 8-12 Hz, ~0.08 mm / 0.02°, fading to zero at the first and last sample so the
  demonstration starts and ends exactly at the paper's points.

Deterministic (fixed seed). Usage: ``python scripts/make_curtain_wall_demo.py [OUT_STEM]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hrc_cli.io.demo import save_csv  # noqa: E402
from hrc_cli.motion import quaternion as Q  # noqa: E402
from hrc_cli.motion.trajectory import Trajectory  # noqa: E402

START = np.array([-0.126751, -0.630049, 0.510334])
END = np.array([0.142561, -0.62661, 0.510393])
RATE_HZ = 125.0
HOLD_START, MOVE, HOLD_END = 0.3, 4.0, 0.5


def _tremor(t: np.ndarray, rng: np.random.Generator, amp: float, dims: int) -> np.ndarray:
    """Band-limited 8-12 Hz tremor with a slowly varying amplitude (sum of random sinusoids)."""
    out = np.zeros((t.size, dims))
    for d in range(dims):
        for _ in range(6):
            f = rng.uniform(8.0, 12.0)
            out[:, d] += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
        env = 1.0 + 0.4 * np.sin(2 * np.pi * rng.uniform(0.2, 0.5) * t + rng.uniform(0, 2 * np.pi))
        out[:, d] *= env
        out[:, d] *= amp / np.sqrt(np.mean(out[:, d] ** 2))
    taper = np.minimum(1.0, np.minimum(t - t[0], t[-1] - t) / 0.08)
    return out * (np.sin(0.5 * np.pi * taper) ** 2)[:, None]


def make_demo(seed: int = 7) -> Trajectory:
    rng = np.random.default_rng(seed)
    total = HOLD_START + MOVE + HOLD_END
    n = round(total * RATE_HZ) + 1
    t = np.linspace(0.0, total, n)
    s = np.clip((t - HOLD_START) / MOVE, 0.0, 1.0)
    w = s + 0.2 * s * (1.0 - s)  # skewed time base: faster start, slower end
    mj = 10 * w**3 - 15 * w**4 + 6 * w**5
    pos = START + np.outer(mj, END - START)
    bump = np.sin(np.pi * s) ** 2 * (1.0 + 0.25 * np.sin(np.pi * s) * (0.5 - s))
    pos[:, 1] += 0.018 * bump  # towards the robot base and back
    pos[:, 2] += 0.012 * np.sin(np.pi * w) ** 2  # lift
    pos += _tremor(t, rng, 8e-5, 3)
    pos[0], pos[-1] = START, END
    yaw = np.deg2rad(9.0) * mj + _tremor(t, rng, np.deg2rad(0.02), 1)[:, 0]
    pitch = np.deg2rad(2.0) * np.sin(np.pi * s) * np.sin(2 * np.pi * s + 0.4)
    q_down = np.array([1.0, 0.0, 0.0, 0.0])  # TCP z pointing down (UR rx = pi)
    rz = Q.exp(0.5 * np.outer(yaw, [0.0, 0.0, 1.0]))
    ry = Q.exp(0.5 * np.outer(pitch, [0.0, 1.0, 0.0]))
    quat = Q.normalize(Q.mul(Q.mul(rz, ry), q_down))
    meta = {"source": "scripts/make_curtain_wall_demo.py", "seed": seed}
    return Trajectory(t, pos, quat, meta)


def write(stem: Path) -> list[Path]:
    demo = make_demo()
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = [stem.with_suffix(".csv")]
    save_csv(out[0], demo)
    try:
        from hrc_cli.io.recording import RecordingWriter
    except ImportError:  # recording module not available: CSV only
        return out
    vel = np.gradient(demo.pos, demo.t, axis=0)
    ang = Q.rotvec_between(demo.quat[:-1], demo.quat[1:]) / np.diff(demo.t)[:, None]
    ang = np.vstack([ang, np.zeros(3)])
    meta = {"task": "curtain-wall", "generator": "scripts/make_curtain_wall_demo.py", "synthetic": "true", "rate_hz": str(RATE_HZ)}
    mcap = stem.with_suffix(".mcap")
    with RecordingWriter(mcap, metadata=meta) as rec:
        for k in range(len(demo)):
            rec.pose("/tcp/pose", float(demo.t[k]), demo.pos[k], demo.quat[k])
            rec.twist("/tcp/twist", float(demo.t[k]), vel[k], ang[k])
    out.append(mcap)
    return out


if __name__ == "__main__":
    stem = Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "recordings" / "curtain-wall-demo"
    for p in write(stem):
        print(p)
