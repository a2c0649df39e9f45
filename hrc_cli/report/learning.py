"""`hrc report runs/NAME` for a learning run (seed 001): the cycle table and Figs. 4-8 against path length.

Reads ``summary.json`` and ``learning.npz`` written by :mod:`hrc_cli.sessions.learning` and writes
(PNG, into ``out_dir`` or ``RUN/report``):

* ``fig5_positions.png``  positional part of the repetitions (x, y, z of the TCP) and the final policy
  (dashed), with the operator's intended path, against normalised path length (the paper's Fig. 5);
* ``fig6_speed_factor.png`` speed factor nu of every cycle, the learned nu_c and the operator's
  preferred one (Fig. 6);
* ``fig7_variances.png``  positional variances in the path frame (normal, binormal) per cycle (Fig. 7);
* ``fig8_gains.png``      learned stiffness along tangent, normal, binormal per cycle (Fig. 8);
* ``fig4_deviation.png``  distance of the learned path from the intended one per cycle;
* ``fig4_alignment.png``  the last cycle averaged with each alignment method (``p_l + 0.5 (p_m - p_l)``,
  as the paper's Fig. 4) and each average's distance measure against the intended path; below it, the
  distance of each reference point from the measured point each method pairs with it, where the
  methods part (same-phase pairing runs ahead of or behind the person around a stop).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.errors import InputError
from hrc_cli.learn import ALIGNERS
from hrc_cli.learn.metrics import normalised_path_length
from hrc_cli.report.figures import save_figure
from hrc_cli.ui import Ui

COLUMNS = ("#", "T (s)", "nu mean", "nu max", "dev (mm)", "DM", "K min (N/m)", "K max (N/m)", "stops",
           "susp. (%)")
LEGEND = ("T duration, nu speed factor, dev max deviation of the learned path from the intended one, DM distance "
          "measure, K lateral stiffness of the learned policy, susp. share of phases with temporal learning suspended")


def _load(path: Path) -> tuple[dict[str, Any], Any]:
    try:
        summary = json.loads((path / "summary.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read summary.json ({exc})") from None
    npz = path / "learning.npz"
    if not npz.exists():
        raise InputError(f"{path}: learning.npz is missing (the run did not finish?)")
    try:
        arrays = np.load(npz)
    except (OSError, ValueError) as exc:
        raise InputError(f"{npz}: cannot read ({exc})") from None
    return summary, arrays


def report(path: Path, *, ui: Ui, out_dir: Path | None = None, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Tables on stderr, figures as PNG; returns the result dict (``--json``)."""
    path = Path(path)
    summary, arr = _load(path)
    out = Path(out_dir) if out_dir is not None else path / "report"
    out.mkdir(parents=True, exist_ok=True)
    cycles = summary.get("per_cycle", [])
    rows = [[c["cycle"], f"{c['duration_s']:.2f}", f"{c['mean_nu']:.3f}", f"{c['max_nu']:.3f}",
             f"{c['deviation_max_mm']:.2f}", f"{c['distance_measure']:.1f}", f"{c['k_lateral_min']:.0f}",
             f"{c['k_lateral_max']:.0f}", c["stops"], f"{100.0 * c.get('suspended_fraction', 0.0):.0f}"] for c in cycles]
    ui.table(f"learning run {path} ({summary.get('align')} alignment, seed {summary.get('seed')})", COLUMNS, rows)
    ui.info(LEGEND)
    f = summary.get("final", {})
    seg = f.get("stiffness_lateral_n_per_m", {})
    ui.table("after the last cycle", ["result", "value"], [
        ["max deviation from the intended path (mm)", _r(f.get("deviation_max_mm"), 3)],
        ["mean deviation (mm)", _r(f.get("deviation_mean_mm"), 3)],
        ["distance measure", _r(f.get("distance_measure"), 1)],
        ["lateral stiffness start / middle / end (N/m)", " / ".join(f"{seg.get(k, float('nan')):.0f}" for k in ("start", "middle", "end"))],
        ["stiffness ratio ends : middle", _r(f.get("stiffness_ratio_ends_to_middle"), 2)],
        ["speed profile error, middle 80 % (max)", _r(f.get("speed_profile_error_max"), 3)],
        ["speed error, whole path (max, of peak speed)", _r(f.get("speed_error_whole_max"), 3)],
        ["stops detected", f.get("stops_detected")],
        *([[f"Fig. 4 distance measure: {' / '.join(f['alignment'])}",
            " / ".join(f"{v:.1f}" for v in f["alignment"].values())]] if "alignment" in f else []),
        *([["effort, last cycle: mean |F| (N) / int |F| dt (N s)",
            f"{f['effort_mean_n'][-1]:.2f} / {f['effort_impulse_ns'][-1]:.1f}"]] if f.get("effort_mean_n") else []),
        *([["hand stiffness, measured by the dither (N/m)", _r(f["hand_stiffness"], 0)]] if f.get("hand_stiffness") else []),
    ])
    pairing = cycles[-1].get("alignment") if cycles else None
    figures = _figures(arr, [c["cycle"] for c in cycles], out, pairing)
    if cycles and not any(p.name == "fig4_alignment.png" for p in figures):
        ui.warn("no Fig. 4 alignment figure: this run's learning.npz has no saved alignments (a run written "
                "before hrc kept them); run hrc collaborate again to draw it")
    ui.info(f"figures: {', '.join(str(p) for p in figures)}")
    return {"mode": "learning", "run": str(path), "align": summary.get("align"), "cycles": cycles, "final": f,
            "figures": [str(p) for p in figures]}


def _fig4_alignment(arr: Any, c: int, out: Path, save: Any, plt: Any, pairing: dict[str, float] | None = None) -> None:
    """Fig. 4: one cycle averaged with the three alignments the session computed (``cNN_kappa_<method>``),
    in the y-z plane of the rod's arch. ``pairing``: the session's Fig. 4 distance measure of each method on
    this cycle (no ground truth), shown beside the averaged path's distance from the intended one."""
    from hrc_cli.learn.align import sample_at
    from hrc_cli.learn.metrics import distance_measure

    ref = arr[f"c{c - 1:02d}_grid_pos"] if c > 1 else arr["demo_grid_pos"] if "demo_grid_pos" in arr.files else None
    # the paper's three in its colours and names; a method added to ALIGNERS gets the next colour
    paper = {"phase": ("tab:green", "avg (same phase)"), "dtw": ("tab:purple", "dtw-avg"), "projection": ("k", "pp-avg")}
    methods = [m for m in ALIGNERS if f"c{c:02d}_kappa_{m}" in arr.files]
    if ref is None or not methods:
        return  # a run written before the session kept its alignments
    styles = {m: paper.get(m, (None, m)) for m in methods}
    meas = arr[f"c{c:02d}_pos"]
    fig, (ax, gap) = plt.subplots(2, 1, figsize=(7, 6), height_ratios=(2, 1))
    ax.plot(ref[:, 1], ref[:, 2], color="tab:blue", lw=1.0, label="reference p_l")
    ax.plot(meas[:, 1], meas[:, 2], ":", color="tab:red", lw=1.0, label=f"measured, cycle {c}")
    u = np.linspace(0.0, 1.0, len(ref))
    for method, (col, name) in styles.items():
        paired = sample_at(meas, arr[f"c{c:02d}_kappa_{method}"])
        avg = ref + 0.5 * (paired - ref)
        dm = f", DM {distance_measure(avg, arr['intended']):.1f}" if "intended" in arr.files else ""
        if pairing and method in pairing:
            dm += f", pairing {pairing[method]:.1f}"
        ax.plot(avg[:, 1], avg[:, 2], color=col, lw=0.9, label=f"{name}{dm}")
        # where the methods differ: how far each pairs a measured point from its reference point
        gap.plot(u, 1e3 * np.linalg.norm(paired - ref, axis=1), color=col, lw=0.9, label=name)
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"average of cycle {c} by alignment method (Fig. 4)")
    ax.legend(fontsize=7)
    gap.set_xlabel("normalised path length of the reference (1)")
    gap.set_ylabel("paired distance (mm)")
    gap.set_title("distance between each reference point and the measured point paired with it", fontsize=9)
    gap.legend(fontsize=7)
    fig.tight_layout()
    save(fig, "fig4_alignment.png")


def _r(v: Any, digits: int) -> Any:
    return round(v, digits) if isinstance(v, float) else v


def _figures(arr: Any, cycles: list[int], out: Path, pairing: dict[str, float] | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = arr.files
    cmap = plt.get_cmap("viridis")
    colour = {c: cmap(i / max(len(cycles) - 1, 1)) for i, c in enumerate(cycles)}
    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        p = out / name
        fig.tight_layout()
        written.append(save_figure(fig, p))

    # Fig. 5: positional part of the repetitions
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for c in cycles:
        pos = arr[f"c{c:02d}_pos"]
        u = normalised_path_length(pos)
        for k, ax in enumerate(axes):
            ax.plot(u, pos[:, k], color=colour[c], lw=0.8, label=f"cycle {c}" if k == 0 else None)
    if "final_pos" in files:
        fp = arr["final_pos"]
        for k, ax in enumerate(axes):
            ax.plot(normalised_path_length(fp), fp[:, k], "k--", lw=1.2, label="learned policy" if k == 0 else None)
    if "intended" in files:
        ip = arr["intended"]
        for k, ax in enumerate(axes):
            ax.plot(normalised_path_length(ip), ip[:, k], color="tab:red", lw=0.8, alpha=0.7,
                    label="intended" if k == 0 else None)
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"{'xyz'[k]} (m)")
    axes[-1].set_xlabel("normalised path length (1)")
    axes[0].legend(fontsize=6, ncol=3)
    axes[0].set_title("positional part of the repetitions (Fig. 5)")
    save(fig, "fig5_positions.png")

    # Fig. 6: speed factor
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for c in cycles:
        pos, nu = arr[f"c{c:02d}_pos"], arr[f"c{c:02d}_nu"]
        ax.plot(normalised_path_length(pos), nu, color=colour[c], lw=0.8, label=f"cycle {c}")
    if "final_nu_c" in files:
        ax.plot(arr["final_u"], arr["final_nu_c"], "k--", lw=1.2, label="learned nu_c")
        pref = arr["final_nu_pref"]
        if np.any(np.isfinite(pref)):
            sel = (arr["final_u"] > 0.05) & (arr["final_u"] < 0.95)
            ax.plot(arr["final_u"][sel], pref[sel], color="tab:red", lw=0.8, label="operator's preferred")
    ax.set_xlabel("normalised path length (1)")
    ax.set_ylabel("speed factor nu (1)")
    ax.set_title("speed scaling factor (Fig. 6)")
    ax.legend(fontsize=6, ncol=3)
    save(fig, "fig6_speed_factor.png")

    # Fig. 7: variances in the path frame
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for c in cycles:
        u, sig = arr[f"c{c:02d}_grid_u_path"], arr[f"c{c:02d}_grid_sigma_diag"]
        axes[0].plot(u, 1e6 * sig[:, 1], color=colour[c], lw=0.8, label=f"cycle {c}")
        axes[1].plot(u, 1e6 * sig[:, 2], color=colour[c], lw=0.8)
    axes[0].set_ylabel("Sigma_nn (mm^2)")
    axes[1].set_ylabel("Sigma_bb (mm^2)")
    axes[1].set_xlabel("normalised path length (1)")
    axes[0].set_title("positional variances in the Frenet-Serret frame (Fig. 7)")
    axes[0].legend(fontsize=6, ncol=4)
    save(fig, "fig7_variances.png")

    # Fig. 8: learned gains
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for c in cycles:
        u, kd = arr[f"c{c:02d}_grid_u_path"], arr[f"c{c:02d}_grid_kdiag"]
        for k, ax in enumerate(axes):
            ax.plot(u, kd[:, k], color=colour[c], lw=0.8, label=f"cycle {c}" if k == 0 else None)
    for k, name in enumerate(("tangent", "normal", "binormal")):
        axes[k].set_ylabel(f"K {name} (N/m)")
    axes[-1].set_xlabel("normalised path length (1)")
    axes[0].set_title("learned controller gains (Fig. 8)")
    axes[0].legend(fontsize=6, ncol=4)
    save(fig, "fig8_gains.png")

    if cycles and "grid_phase" in files:
        _fig4_alignment(arr, cycles[-1], out, save, plt, pairing)

    # deviation per cycle
    if "intended" in files:
        from hrc_cli.learn.metrics import deviation_along

        fig, ax = plt.subplots(figsize=(7, 3.2))
        for c in cycles:
            gp = arr[f"c{c:02d}_grid_pos"]
            ax.plot(arr[f"c{c:02d}_grid_u_path"], 1000 * deviation_along(gp, arr["intended"]), color=colour[c], lw=0.8,
                    label=f"cycle {c}")
        ax.set_xlabel("normalised path length (1)")
        ax.set_ylabel("learned - intended (mm)")
        ax.set_title("distance of the learned path from the operator's intended path")
        ax.legend(fontsize=6, ncol=4)
        save(fig, "fig4_deviation.png")
    return written


def print_summary(ui: Any, summary: dict[str, Any]) -> None:
    """The final table of a learning run (80 columns) and where its files are."""
    f = summary["final"]
    rows = [
        ["max deviation of the learned path from the intended one (mm)", _fmt(f.get("deviation_max_mm"))],
        ["distance measure (learned vs intended)", _fmt(f.get("distance_measure"))],
        ["lateral stiffness start / middle / end (N/m)",
         " / ".join(_fmt(f["stiffness_lateral_n_per_m"][k]) for k in ("start", "middle", "end"))],
        ["stiffness ratio ends : middle", _fmt(f.get("stiffness_ratio_ends_to_middle"))],
        ["speed profile error, middle 80 % (max, relative)", _fmt(f.get("speed_profile_error_max"))],
        ["speed error, whole path (max, of peak speed)", _fmt(f.get("speed_error_whole_max"))],
        ["stops detected (temporal learning suspended)", str(f.get("stops_detected"))],
        [f"Fig. 4 distance measure: {' / '.join(ALIGNERS)}", " / ".join(_fmt(f["alignment"][m]) for m in ALIGNERS)],
        [f"align time p50 (ms): {' / '.join(ALIGNERS)}", " / ".join(_fmt(f["align_ms_p50"][m]) for m in ALIGNERS)],
        ["effort, last cycle: mean |F| (N) / int |F| dt (N s)",
         f"{_fmt(f['effort_mean_n'][-1])} / {_fmt(f['effort_impulse_ns'][-1])}" if f["effort_mean_n"] else "n/a"],
        ["hand stiffness, measured by the dither (N/m)", _fmt(f.get("hand_stiffness"))],
    ]
    ui.table(f"after {summary['cycles']} cycles ({summary['align']} alignment)", ["result", "value"], rows)
    ui.info(f"policy: {summary['files']['policy']}   summary: {Path(summary['files']['policy']).parent / 'summary.json'}")


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.4g}" if isinstance(v, float) else str(v)
