"""LASA handwriting: reproduction RMSE of our DMP vs movement_primitives 0.9.1, in the same run.

First demonstration of each of the 30 shapes in ``../shared/data/lasa/*.mat`` (2D, mm, 1000 samples),
50 basis functions per dimension for both. Ours: :class:`CartesianDMP` on (x, y, 0) rolled out at the
demo's time stamps; theirs: ``movement_primitives.dmp.DMP(n_dims=2, n_weights_per_dim=50,
int_dt=dt)`` imitate + open_loop. Prints per-shape RMSE (mm), means and the ratio. Numbers only.

Run: python bench/bench_lasa.py [LASA_DIR]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import scipy.io as sio

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hrc_cli.motion.dmp import CartesianDMP, DmpParams  # noqa: E402
from hrc_cli.motion.trajectory import Trajectory  # noqa: E402

try:
    from movement_primitives.dmp import DMP as MpDMP
except ImportError:  # pragma: no cover - optional bench dependency
    MpDMP = None

LASA = REPO.parent / "shared" / "data" / "lasa"


def first_demo(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and positions (N, 2) mm of the first demonstration in a LASA .mat file."""
    d = sio.loadmat(str(path), squeeze_me=True, struct_as_record=False)["demos"][0]
    t = np.asarray(d.t, dtype=float)
    return t - t[0], np.asarray(d.pos, dtype=float).T


def ours_rmse(t: np.ndarray, pos: np.ndarray, params: DmpParams) -> tuple[float, float]:
    t0 = time.perf_counter()
    dmp = CartesianDMP.fit(Trajectory(t, np.column_stack([pos, np.zeros(len(t))])), params)
    fit_s = time.perf_counter() - t0
    out = dmp.rollout(times=t)
    return float(np.sqrt(np.mean(np.sum((out.pos[:, :2] - pos) ** 2, axis=1)))), fit_s


def mp_rmse(t: np.ndarray, pos: np.ndarray) -> tuple[float, float]:
    T = float(t[-1])
    dt = T / (len(t) - 1)
    t0 = time.perf_counter()
    m = MpDMP(n_dims=2, execution_time=T, dt=dt, n_weights_per_dim=50, int_dt=dt)
    m.imitate(t, pos)
    fit_s = time.perf_counter() - t0
    m.configure(start_y=pos[0], goal_y=pos[-1])
    _, Y = m.open_loop()
    n = min(len(Y), len(pos))
    return float(np.sqrt(np.mean(np.sum((Y[:n] - pos[:n]) ** 2, axis=1)))), fit_s


def main(argv: list[str]) -> int:
    root = Path(argv[0]) if argv else LASA
    files = sorted(root.glob("*.mat"))
    if not files:
        print(f"no LASA .mat files in {root}")
        return 1
    params = DmpParams.make(n_basis=50)
    print(f"{'shape':18s} {'hrc RMSE (mm)':>14} {'mp RMSE (mm)':>14} {'hrc/mp':>8}")
    ours, theirs, f_ours, f_theirs = [], [], [], []
    for f in files:
        t, pos = first_demo(f)
        e, fs = ours_rmse(t, pos, params)
        ours.append(e)
        f_ours.append(fs)
        if MpDMP is not None:
            e2, fs2 = mp_rmse(t, pos)
            theirs.append(e2)
            f_theirs.append(fs2)
            print(f"{f.stem:18s} {e:14.4f} {e2:14.4f} {e / e2:8.3f}")
        else:
            print(f"{f.stem:18s} {e:14.4f} {'n/a':>14}")
    print(f"{'mean':18s} {np.mean(ours):14.4f} {np.mean(theirs) if theirs else float('nan'):14.4f} "
          f"{np.mean(ours) / np.mean(theirs) if theirs else float('nan'):8.3f}")
    print(f"{'median':18s} {np.median(ours):14.4f} {np.median(theirs) if theirs else float('nan'):14.4f}")
    print(f"{'worst':18s} {np.max(ours):14.4f} {np.max(theirs) if theirs else float('nan'):14.4f}")
    print(f"{'fit time (ms)':18s} {1e3 * np.median(f_ours):14.2f} {1e3 * np.median(f_theirs) if f_theirs else float('nan'):14.2f}")
    print(f"shapes: {len(files)}; target: hrc mean <= 0.7 x mp mean")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
