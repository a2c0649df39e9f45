"""Rendered RGB-D frames of the simulated worker: determinism, body IK, image content.

Rendering runs in subprocesses with ``MUJOCO_GL=osmesa`` (conftest disables GL for this process).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from hrc_cli.drivers.sim.render import RenderParams, body_pose

SCRIPT = r"""
import hashlib, json, sys
import numpy as np
from hrc_cli.drivers.sim.render import WorkerRenderer, RenderParams
from hrc_cli.drivers.sim.worker import SimulatedWorker, DEFAULT_SLOTS
m = SimulatedWorker(DEFAULT_SLOTS, seed=int(sys.argv[1])).motion(2)
pos = m.pos[::6]
def digest(f):
    return hashlib.sha256(f.rgb.tobytes() + f.depth.tobytes()).hexdigest()
with WorkerRenderer(seed=7) as r:
    a = r.render(m.t[::6], pos)
    r.set_worker(99)
    other = r.render(m.t[::6], pos)
    r.set_worker(7)
    again = r.render(m.t[::6], pos)
with WorkerRenderer(seed=7) as r2:
    b = r2.render(m.t[::6], pos)
np.savez(sys.argv[2], rgb=a.rgb, depth=a.depth)
print(json.dumps({"a": digest(a), "b": digest(b), "again": digest(again), "other": digest(other),
                  "n": len(a), "shape": list(a.rgb.shape)}))
"""


def _render(seed: int, out: str) -> dict:
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(seed), out], capture_output=True, text=True,
                       cwd=REPO, env=env, timeout=120)
    if p.returncode != 0 and ("OSMesa" in p.stderr or "libOSMesa" in p.stderr):
        pytest.skip("OSMesa not installed (apt-get install -y libosmesa6)")
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_same_seed_same_frames(tmp_path):
    one = _render(3, str(tmp_path / "a.npz"))
    two = _render(3, str(tmp_path / "b.npz"))  # another process: same bytes
    assert one["a"] == one["b"] == one["again"] == two["a"]
    assert one["other"] != one["a"]  # another worker look
    assert one["shape"][1:] == [120, 160, 3]
    f = np.load(tmp_path / "a.npz")
    rgb, depth = f["rgb"], f["depth"]
    assert rgb.dtype == np.uint8 and depth.dtype == np.float32
    assert np.all(np.isfinite(depth)) and depth.min() > 0.3 and depth.max() <= 4.0
    # the body moves: consecutive frames differ, and the image is not flat
    assert np.abs(rgb[1:].astype(int) - rgb[:-1]).mean() > 0.2 and rgb.std() > 10


def test_other_motion_other_frames(tmp_path):
    assert _render(3, str(tmp_path / "a.npz"))["a"] != _render(4, str(tmp_path / "b.npz"))["a"]


@pytest.mark.parametrize("hand", [[1.05, 0.0, 0.10], [0.55, -0.18, 0.06], [0.55, 0.18, 0.06], [0.8, 0.05, 0.2]])
def test_body_ik_reaches_hand_with_fixed_limb_lengths(hand):
    p = RenderParams()
    pose = body_pose(np.array(hand), p)
    assert np.allclose(pose.hand_tip, hand, atol=1e-6)
    assert np.linalg.norm(pose.elbow - pose.shoulder_r) == pytest.approx(p.upper_arm, abs=1e-6)
    assert np.linalg.norm(pose.wrist - pose.elbow) == pytest.approx(p.forearm, abs=1e-6)
    assert np.linalg.norm(pose.neck - pose.hip) == pytest.approx(0.5, abs=1e-6)
    assert pose.elbow[2] < pose.shoulder_r[2]  # the elbow hangs below the shoulder


def test_leaning_follows_the_reach():
    p = RenderParams()
    near = body_pose(np.array([1.05, 0.0, 0.1]), p)
    far = body_pose(np.array([0.55, 0.0, 0.06]), p)
    assert far.neck[0] < near.neck[0] - 0.05  # the torso leans towards the fixture
