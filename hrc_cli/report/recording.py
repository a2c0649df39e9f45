"""`hrc report REC.mcap`: what a recording holds (topics, schemas, counts, rates, gaps, duration,
whether it was recovered from an unfinished file) and per-axis figures of its poses, wrenches and scalars.

Extension point: ``extra_sections`` — other report parts (e.g. an inferred intention timeline) add an
entry ``(name, target)`` where ``target`` is a callable or a ``"module:function"`` string imported on
use; it is called as ``target(recording, ui=ui, out_dir=out_dir, options=options)`` and returns a dict
(stored under ``result["sections"][name]``) or None. It may print its own tables through ``ui`` and
write figures into ``out_dir``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.errors import HrcError
from hrc_cli.io.recording import Recording, Stream, read_recording
from hrc_cli.report.figures import save_figure
from hrc_cli.ui import Ui

Section = Callable[..., dict[str, Any] | None]

#: (name, callable or "module:function") of extra report sections, run in order after the base report
extra_sections: list[tuple[str, Section | str]] = []
extra_sections.append(("intention timeline", "hrc_cli.report.impulse:recording_section"))  # force-impulse classifier (issue 5)

_MAX_PLOT_POINTS = 20_000


def stream_summary(s: Stream) -> dict[str, Any]:
    """Counts, rate (Hz), duration, start/end and the largest gap between samples (s) of one stream."""
    n = len(s)
    dt = np.diff(s.t) if n > 1 else np.zeros(0)
    return {
        "topic": s.topic,
        "schema": s.schema,
        "frame_id": s.frame_id,
        "messages": n,
        "start_s": float(s.t[0]) if n else None,
        "end_s": float(s.t[-1]) if n else None,
        "duration_s": s.duration,
        "rate_hz": (n - 1) / s.duration if n > 1 and s.duration > 0 else None,
        "median_dt_s": float(np.median(dt)) if dt.size else None,
        "max_gap_s": float(dt.max()) if dt.size else None,
        "names": list(s.names) if s.kind == "scalars" else None,
    }


def report(path: Path, *, ui: Ui, out_dir: Path | None, options: Mapping[str, Any]) -> dict[str, Any]:
    """Report on one recording; returns the JSON result (see docs/recordings.md)."""
    rec = read_recording(path)
    for w in rec.warnings:
        ui.warn(w)
    out = Path(out_dir) if out_dir is not None else Path(path).parent
    lo, hi = rec.time_range
    topics = [stream_summary(s) for s in rec.streams.values()]
    result: dict[str, Any] = {
        "kind": "recording",
        "path": str(path),
        "recovered": rec.recovered,
        "warnings": list(rec.warnings),
        "metadata": dict(rec.metadata),
        "messages": rec.message_count,
        "start_s": lo,
        "end_s": hi,
        "duration_s": rec.duration,
        "topics": topics,
        "skipped": dict(rec.skipped),
        "figures": [],
        "sections": {},
    }
    state = "recovered from an unfinished file" if rec.recovered else "complete"
    ui.info(f"[bold]{path}[/bold]: {rec.message_count} messages, {rec.duration:.3f} s, {state}")
    if rec.metadata:
        ui.table("metadata", ["key", "value"], sorted(rec.metadata.items()))
    ui.table(
        "streams",
        ["topic", "type", "messages", "rate (Hz)", "duration (s)", "max gap (s)"],
        [
            (
                d["topic"],
                d["schema"].rsplit("/", 1)[-1],
                d["messages"],
                d["rate_hz"] or "-",
                d["duration_s"],
                d["max_gap_s"] or "-",
            )
            for d in topics
        ],
    )
    if options.get("figures", True) and rec.message_count:
        out.mkdir(parents=True, exist_ok=True)
        result["figures"] = [str(p) for p in write_figures(rec, out)]
        for p in result["figures"]:
            ui.info(f"figure: {p}")
    for name, target in extra_sections:
        result["sections"][name] = _run_section(name, target, rec, ui=ui, out_dir=out, options=options)
    return result


def _run_section(name: str, target: Section | str, rec: Recording, **kw: Any) -> dict[str, Any] | None:
    try:
        fn = target
        if isinstance(target, str):
            module, _, attr = target.partition(":")
            fn = getattr(importlib.import_module(module), attr)
        return fn(rec, **kw)  # type: ignore[operator]
    except HrcError:
        raise
    except Exception as exc:  # a broken extra section must not hide the rest of the report
        kw["ui"].warn(f"report section {name!r} failed: {type(exc).__name__}: {exc}")
        return {"error": f"{type(exc).__name__}: {exc}"}


def _thin(n: int) -> slice:
    return slice(None, None, max(1, n // _MAX_PLOT_POINTS))


def _rotvec(quat: np.ndarray) -> np.ndarray:
    """Rotation vectors (rad) of unit quaternions (x, y, z, w), sign-continuous along the samples."""
    from scipy.spatial.transform import Rotation

    q = np.array(quat, float)
    flips = np.cumsum(np.r_[False, np.sum(q[1:] * q[:-1], axis=1) < 0]) % 2 == 1
    q[flips] *= -1
    return Rotation.from_quat(q).as_rotvec()


def write_figures(rec: Recording, out_dir: Path) -> list[Path]:
    """Per-axis PNGs: ``<stem>-pose.png`` (position m, rotation vector rad), ``<stem>-wrench.png``
    (force N, torque N·m) and ``<stem>-scalars.png``, each with every topic of that kind overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stem = rec.path.stem
    written: list[Path] = []
    groups = {
        "pose": (("pos", "position (m)"), ("quat", "rotation vector (rad)")),
        "wrench": (("force", "force (N)"), ("torque", "torque (N·m)")),
        "twist": (("lin", "linear velocity (m/s)"), ("ang", "angular velocity (rad/s)")),
    }
    for kind, cols in groups.items():
        streams = [s for s in rec.streams.values() if s.kind == kind and len(s)]
        if not streams:
            continue
        fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True, squeeze=False)
        for s in streams:
            sl = _thin(len(s))
            for c, (field, label) in enumerate(cols):
                data = getattr(s, field)
                data = _rotvec(data) if field == "quat" else data
                for r, axis in enumerate("xyz"):
                    ax = axes[r][c]
                    ax.plot(s.t[sl], data[sl, r], lw=1.0, label=s.topic)
                    ax.set_ylabel(f"{axis}: {label}", fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        axes[0][0].legend(fontsize=7, loc="best")
        fig.suptitle(f"{rec.path.name}: {kind}" + (" (recovered)" if rec.recovered else ""))
        fig.tight_layout()
        target = out_dir / f"{stem}-{kind}.png"
        written.append(save_figure(fig, target))
    scalars = [s for s in rec.streams.values() if s.kind == "scalars" and len(s) and s.names]
    if scalars:
        fig, axes = plt.subplots(
            len(scalars), 1, figsize=(11, 2.4 * len(scalars)), sharex=True, squeeze=False
        )
        for ax, s in zip(axes[:, 0], scalars, strict=True):
            sl = _thin(len(s))
            for j, name in enumerate(s.names):
                ax.plot(s.t[sl], s.values[sl, j], lw=1.0, label=name)
            ax.set_ylabel(s.topic, fontsize=8)
            ax.legend(fontsize=7, loc="best")
        axes[-1, 0].set_xlabel("t (s)")
        fig.tight_layout()
        target = out_dir / f"{stem}-scalars.png"
        written.append(save_figure(fig, target))
    return written
