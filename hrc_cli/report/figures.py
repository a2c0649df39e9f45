"""Figures (matplotlib, Agg backend, PNG) of demonstrations against generalised trajectories.

Like seed 000 Figs. 6-9: (a) the trajectories in 3D space with start and goal points marked, (b) each
position axis against time. Pure plotting: takes :class:`Trajectory` objects, writes files.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.errors import InputError
from hrc_cli.motion.trajectory import Trajectory


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path) -> Path:
    """Write a PNG (folders created), close the figure; a disk error is one InputError line."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise InputError(f"cannot write figure {path}: {exc.strerror or exc}") from None
    finally:
        _plt().close(fig)
    return path


def plot_3d(
    curves: Sequence[tuple[str, Trajectory]],
    path: str | Path,
    *,
    title: str = "",
    targets: Sequence[np.ndarray] = (),
) -> Path:
    """3D plot of the positions (m) of each ``(label, trajectory)``; the first is drawn dashed black as
    the demonstration; start (o) and end (x) points marked; ``targets`` as red stars."""
    plt = _plt()
    fig = plt.figure(figsize=(7.5, 6))
    ax = fig.add_subplot(projection="3d")
    for k, (label, tr) in enumerate(curves):
        style = {"color": "k", "ls": "--", "lw": 1.8} if k == 0 else {"lw": 1.3}
        (line,) = ax.plot(tr.pos[:, 0], tr.pos[:, 1], tr.pos[:, 2], label=label, **style)
        ax.scatter(*tr.pos[0], marker="o", color=line.get_color(), s=18)
        ax.scatter(*tr.pos[-1], marker="x", color=line.get_color(), s=24)
    for p in targets:
        ax.scatter(*np.asarray(p), marker="*", color="r", s=60)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_axes(
    curves: Sequence[tuple[str, Trajectory]],
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """x, y, z positions (m) against time (s), one panel per axis; the first curve is the demonstration."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for k, (label, tr) in enumerate(curves):
        style = {"color": "k", "ls": "--", "lw": 1.8} if k == 0 else {"lw": 1.2}
        for i, ax in enumerate(axes):
            ax.plot(tr.t, tr.pos[:, i], label=label, **style)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"{'xyz'[i]} (m)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
