"""Reports of force-impulse intention runs (seed paper 000, Sec. 4.3, Fig. 11).

* :func:`report` — ``hrc report runs/NAME`` for a run directory of mode ``impulse``: the per-run
  table and the averages of ``summary.json``, figures regenerated from the per-run ``.npz``.
* :func:`run_figures` — per run: ``<stem>-intent.png`` (intention estimated vs true with 1 / 0 / −1 as in
  Fig. 11, force along the motion, force impulse, TCP speed and the tau followed) and
  ``<stem>-path.png`` (executed vs generalised trajectory, x/y/z over progress and in 3D).
* :func:`recording_section` — the "intention timeline" section of ``hrc report REC.mcap``: runs the
  streaming classifier offline over the recording's ``/tcp/wrench`` and ``/tcp/twist``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.errors import InputError
from hrc_cli.report.figures import save_figure
from hrc_cli.sessions.impulse import _finite
from hrc_cli.ui import Ui

_NAMES = {1: "accelerate", 0: "constant", -1: "decelerate"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def timeline_figure(t: np.ndarray, estimate: np.ndarray, truth: np.ndarray | None, force: np.ndarray,
                    impulse: np.ndarray, speed: np.ndarray, target: Path, *, title: str = "",
                    tau: np.ndarray | None = None, thresholds: Mapping[str, float] | None = None) -> Path:
    """Fig. 11-style figure: intention (1/0/−1) estimated vs true, force (N), impulse (N/s), speed (m/s)."""
    plt = _plt()
    rows = 4 if tau is None else 5
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.0 * rows + 0.6), sharex=True)
    ax = axes[0]
    if truth is not None and np.any(np.isfinite(truth)):
        ax.step(t, truth, where="post", color="0.55", lw=2.4, label="true")
    ax.step(t, estimate, where="post", color="tab:green", lw=1.2, label="estimated")
    ax.set_yticks([-1, 0, 1], ["−1 decel.", "0 const.", "1 accel."])
    ax.set_ylim(-1.4, 1.4)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_ylabel("intention (code: 1 acc., 0 const., -1 dec.)")
    axes[1].plot(t, force, lw=0.9)
    axes[1].set_ylabel("v̂·f_H (N)")
    axes[2].plot(t, impulse, lw=0.9, color="tab:orange")
    if thresholds and "impulse" in thresholds:
        for s in (1, -1):
            axes[2].axhline(s * thresholds["impulse"], color="0.5", lw=0.8, ls="--")
    axes[2].set_ylabel("v̂·df_H (N/s)")
    axes[3].plot(t, speed, lw=0.9, color="tab:purple")
    if thresholds and "operation_speed" in thresholds:
        axes[3].axhline(thresholds["operation_speed"], color="0.5", lw=0.8, ls="--")
    axes[3].set_ylabel("|v| (m/s)")
    if tau is not None:
        axes[4].step(t, tau, where="post", color="tab:red", lw=1.0)
        axes[4].set_ylabel("tau followed (1, × nominal)")
    axes[-1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, target)


def path_figure(executed: np.ndarray, reference: np.ndarray, target: Path, *, title: str = "",
                t_executed: np.ndarray | None = None,
                speeds: Mapping[float, tuple[np.ndarray, np.ndarray]] | None = None,
                intended: np.ndarray | None = None) -> Path:
    """Seed 000 Fig. 9: the executed TCP path against the speed-generalised trajectories. Left: 3D,
    equal scale, start/end marked; right: x, y, z (m) against time (s) from the start of the motion,
    the executed path over the ``speeds`` trajectories (tau -> (t, pos); e.g. 0.7 / 1.0 / 1.3), or over
    the tau = 1 ``reference`` alone when they are not given, and (black, dashed) the path the person
    intended at the executed samples' times (``intended``, same length as ``executed``) when known."""
    from hrc_cli.report.figures import equal_aspect_3d, marker_handles

    plt = _plt()
    fig = plt.figure(figsize=(12, 4.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*reference.T, color="0.5", lw=2.5, label="generalised (tau 1.0)")
    ax.plot(*executed.T, color="tab:blue", lw=1.0, label="executed")
    for p, m in ((executed[0], "o"), (executed[-1], "x")):
        ax.scatter(*p, marker=m, color="0.3", s=24)
    equal_aspect_3d(ax, [reference, executed])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + marker_handles(), fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    if speeds is None or not speeds:
        speeds = {1.0: (np.arange(reference.shape[0]) * (1.0 if t_executed is None else
                                                          float(np.median(np.diff(t_executed)))), reference)}
    dashes = ("--", "-", ":")
    for k, (tau, (ts, ps)) in enumerate(sorted(speeds.items())):
        for c in range(3):
            ax2.plot(ts - ts[0], ps[:, c], color=("tab:red", "tab:green", "tab:blue")[c], lw=1.6, alpha=0.45,
                     ls=dashes[k % 3], label=f"tau {tau:g}" if c == 0 else None)
    te = np.arange(executed.shape[0], dtype=float) if t_executed is None else t_executed - t_executed[0]
    for c in range(3):
        ax2.plot(te, executed[:, c], color=("tab:red", "tab:green", "tab:blue")[c], lw=1.0,
                 label=f"{'xyz'[c]} executed")
    if intended is not None and len(intended) == len(executed):
        for c in range(3):
            ax2.plot(te, np.asarray(intended)[:, c], color="k", lw=0.8, ls="--", label="intended" if c == 0 else None)
    ax2.set_xlabel("t from the start of the motion (s)" if t_executed is not None else "sample")
    ax2.set_ylabel("position (m)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, ncol=2)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, target)


def run_figures(data: Mapping[str, np.ndarray], reference: np.ndarray, out_dir: Path, stem: str,
                taus: Mapping[int, float] | None = None,
                speeds: Mapping[float, tuple[np.ndarray, np.ndarray]] | None = None) -> list[Path]:
    """The two PNGs of one run (see the module docstring); ``speeds``: tau -> (t, pos) of the
    speed-generalised trajectories (:func:`~hrc_cli.sessions.impulse.speeds_from` reads them back from a run's .npz)."""
    from hrc_cli.sessions.impulse import speeds_from

    t = np.asarray(data["t"], float)
    t = t - t[0] if t.size else t
    truth = np.asarray(data["truth"], float) if "truth" in data else None
    tau = np.asarray(data["tau"], float) if "tau" in data else None
    a = timeline_figure(t, data["est"], truth, data["force"], data["impulse"], data["speed"],
                        out_dir / f"{stem}-intent.png", title=f"{stem}: intention, force, impulse, speed", tau=tau)
    moving = np.flatnonzero(np.asarray(data["progress"]) > 0)
    first = int(moving[0]) if moving.size else 0
    executed = np.asarray(data["pos"])[first:]
    b = path_figure(executed, reference, out_dir / f"{stem}-path.png", title=f"{stem}: executed vs generalised (Fig. 9)",
                    t_executed=t[first:] if t.size == len(data["pos"]) else None,
                    speeds=speeds if speeds is not None else speeds_from(data),
                    intended=np.asarray(data["intended"])[first:] if "intended" in data else None)
    return [a, b]


def report(path: Path, *, ui: Ui, out_dir: Path | None, options: Mapping[str, Any]) -> dict[str, Any]:
    """``hrc report runs/NAME`` for an impulse run: table, averages, figures (regenerated from the .npz)."""
    try:
        summary = json.loads((path / "summary.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}/summary.json: cannot read: {exc}") from None
    if summary.get("mode") != "impulse" or "runs" not in summary:
        raise InputError(f"{path}/summary.json: not an impulse run summary")
    out = Path(out_dir) if out_dir is not None else path
    out.mkdir(parents=True, exist_ok=True)
    figures: list[str] = []
    for r in summary["runs"]:
        npz = path / f"run-{int(r['run']):02d}-intent.npz"
        if npz.exists():
            with np.load(npz) as z:
                data = {k: z[k] for k in z.files}
            figures += [str(p) for p in run_figures(data, data["reference"], out, npz.stem.replace("-intent", ""))]

    print_summary(ui, summary)
    ui.table("segments of run 0 (true intention, share of samples estimated right after settling, delay)",
             ["#", "intention", "start (s)", "share (%)", "delay (ms)", "recognised"],
             [[i, _NAMES.get(int(s["code"]), s["code"]), s["t_start"], s["share"] * 100,
               (s["delay_s"] or float("nan")) * 1e3, "yes" if s["recognised"] else "no"]
              for i, s in enumerate(summary["runs"][0].get("per_segment", []))] if summary["runs"] else [])
    keys = ("n_runs", "segment_accuracy", "sample_accuracy", "detection_delay_mean_s", "detection_delay_p50_s",
            "detection_delay_p95_s", "detection_delay_max_s", "standstill_false_accel", "hausdorff_intended_mean_m",
            "hausdorff_intended_max_m", "hausdorff_reference_mean_m", "hausdorff_reference_max_m",
            "classifier_us_p50", "rejected_samples", "scenario", "driver")
    return {"mode": "impulse", "path": str(path), **{k: summary.get(k) for k in keys}, "figures": figures}


def recording_section(rec: Any, *, ui: Ui, out_dir: Path | None, options: Mapping[str, Any]) -> dict[str, Any] | None:
    """The intention timeline the streaming classifier infers from a recording (``hrc report REC.mcap``).

    Skipped (None) when the recording has no wrench or twist topic — a teach recording of the hand
    alone, for instance. Thresholds and rule from ``--profile`` (``[intent]``), else from the profile
    named in the recording's metadata with the rule the run used (its metadata's ``rule``), else the defaults.
    """
    from dataclasses import replace

    from hrc_cli.intent import RULES
    from hrc_cli.intent.impulse import PHASES, ImpulseParams, classify_recording
    from hrc_cli.io.profiles import load_profile

    streams = getattr(rec, "streams", {})
    if "/tcp/wrench" not in streams or "/tcp/twist" not in streams:
        return None
    profile = options.get("profile") if isinstance(options, Mapping) else None
    meta = getattr(rec, "metadata", None) or {}
    rule = None
    if profile is None:  # the profile the recording was made with, when it is still there, and its run's rule
        recorded = meta.get("profile")
        if recorded and Path(recorded).exists():
            profile = recorded
        rule = meta.get("rule") if meta.get("rule") in RULES else None  # --rule may have overridden the profile's
    params = ImpulseParams.from_profile(load_profile(profile)) if profile is not None else ImpulseParams()
    if rule is not None:
        params = replace(params, rule=rule)
    out = classify_recording(rec, params)
    t, code = out["t"], out["intention"]
    changes = int(np.count_nonzero(np.diff(code))) if code.size > 1 else 0
    dt = np.diff(t, append=t[-1]) if t.size else t
    share = {_NAMES[c]: float(np.sum(dt[code == c]) / max(float(np.sum(dt)), 1e-12)) for c in (1, 0, -1)}
    truth = None
    if "/operator/intention" in streams:
        s = streams["/operator/intention"]
        try:
            truth = np.interp(t, s.t, s.column("intention"))
            truth = np.round(truth)
        except (KeyError, ValueError):
            truth = None
    result: dict[str, Any] = {
        "profile": str(profile) if profile is not None else None, "rule": params.rule,
        "samples": int(t.size), "changes": changes, "time_share": share, **out["counters"],
        "phases": {name: int(np.sum(out["phase"] == i)) for i, name in enumerate(PHASES)},
    }
    if truth is not None:  # every sample, the reaction time after each change included
        result["agreement_with_recorded_truth"] = float(np.mean(truth == code))
    if "/intent/estimate" in streams:  # what the loop estimated while recording (same classifier)
        s = streams["/intent/estimate"]
        try:
            online = np.round(np.interp(t, s.t, s.column("intention")))
            result["agreement_with_recorded_estimate"] = float(np.mean(online == code))
        except (KeyError, ValueError):
            pass
    ui.table(f"intention timeline inferred from {getattr(rec, 'path', 'recording')}",
             ["intention", "time share (%)"], [[k, v * 100] for k, v in share.items()])
    ui.info(f"{changes} changes of intention; {out['counters']['rejected']} samples rejected (NaN/saturated)")
    if out_dir is not None and t.size:
        stem = Path(getattr(rec, "path", "recording")).stem
        fig = timeline_figure(t - t[0], code, truth, out["force"], out["impulse"], out["speed"],
                              Path(out_dir) / f"{stem}-intention.png", title=f"{stem}: inferred intention",
                              thresholds={"impulse": params.impulse_threshold, "operation_speed": params.operation_speed})
        result["figure"] = str(fig)
    return result


def _show(x: Any, scale: float = 1.0, digits: int = 1) -> Any:
    """A table cell: ``x * scale`` rounded, or "n/a" where unknown (None / NaN)."""
    return round(float(x) * scale, digits) if _finite(x) else "n/a"


def print_summary(ui: Any, s: dict[str, Any]) -> None:
    """The per-run table (80 columns) and one line of totals; the headline Hausdorff is to the intended path."""
    rows = [[r["run"], f"{r.get('segments_recognised', '-')}/{r.get('segments', '-')}",
             _show(r.get("sample_accuracy"), 100, 2), _show(r.get("detection_delay_mean_s"), 1e3),
             _show(r.get("detection_delay_p50_s"), 1e3), _show(r.get("detection_delay_p95_s"), 1e3),
             _show(r.get("detection_delay_max_s"), 1e3), r.get("standstill_false_accel", "-"),
             _show(r.get("hausdorff_intended_m"), 1e3, 2), _show(r.get("classifier_us_p50"), 1.0),
             "yes" if r["finished"] else "no"]
            for r in s["runs"]]
    ui.table(f"impulse intention, {s['scenario']} ({s['driver']}); delay: mean, p50, p95, max",
             ["run", "segments ok", "sample acc. (%)", "delay (ms)", "p50 (ms)", "p95 (ms)", "max (ms)",
              "false accel. still", "Hausdorff to intended (mm)", "classifier (µs)", "finished"], rows)

    def mm(key: str) -> str:
        v = s.get(key)
        return f"{float(v) * 1e3:.3f} mm" if _finite(v) else "n/a"

    def ms(key: str) -> str:
        v = s.get(key)
        return f"{float(v) * 1e3:.0f}" if _finite(v) else "n/a"

    ref = s.get("hausdorff_reference_mean_m", s.get("hausdorff_mean_m"))  # or a summary written before the rename
    ref_txt = f"{float(ref) * 1e3:.3f} mm" if _finite(ref) else "n/a"
    acc = s.get("segment_accuracy")
    acc_txt = f"{float(acc) * 100:.1f} %" if _finite(acc) else "n/a"
    ui.info(f"{s['n_runs']} runs: segment accuracy {acc_txt}, "
            f"mean Hausdorff to the intended path {mm('hausdorff_intended_mean_m')} (max {mm('hausdorff_intended_max_m')}; "
            f"against the executed reference, exact by construction: {ref_txt}), "
            f"delay mean {ms('detection_delay_mean_s')} / p50 {ms('detection_delay_p50_s')} / "
            f"p95 {ms('detection_delay_p95_s')} / max {ms('detection_delay_max_s')} ms, "
            f"{s.get('rejected_samples', 0)} samples rejected → {s['out_dir']}/summary.json")
