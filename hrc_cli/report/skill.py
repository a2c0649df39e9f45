"""`hrc report SKILL.json [--cases CASES.csv] [-o DIR]`: fit summary, generalisation tables (seed 000
Tables 1-3, Eq. 12 at the nominal end time) and figures like Figs. 6-9.

Figures (PNG, in ``out_dir``, default beside the skill file):

- ``<stem>-demo-3d.png``, ``<stem>-demo-axes.png``: the demonstration (when its source file is still
  readable) against the skill's reproduction (Fig. 6);
- ``<stem>-table<N>-3d.png``, ``<stem>-table<N>-axes.png``: per group of cases (the ``table`` column;
  one group when absent), the demonstration against every generalised trajectory (Figs. 7-9).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hrc_cli.errors import HrcError
from hrc_cli.io.skillfile import load_skill
from hrc_cli.motion.trajectory import Trajectory
from hrc_cli.report import figures
from hrc_cli.report.generalization import TABLE_COLUMNS, load_cases, run_cases, table_rows
from hrc_cli.ui import Ui


def report(path: Path, *, ui: Ui, out_dir: Path | None, options: Mapping[str, Any]) -> dict[str, Any]:
    """Tables and figures for one skill file; returns the machine-readable result."""
    path = Path(path)
    dmp = load_skill(path)
    out = Path(out_dir) if out_dir is not None else path.parent
    stem = path.stem
    info = dmp.info
    ui.table(
        f"skill {path}",
        ["quantity", "value"],
        [
            ["demonstration", info.get("source") or "?"],
            ["samples", info.get("samples", "?")],
            ["duration tau (s)", dmp.tau],
            ["basis functions per DoF", dmp.params.n_basis],
            ["position RMSE (m)", info.get("pos_rmse", float("nan"))],
            ["position max error (m)", info.get("pos_max", float("nan"))],
            ["orientation RMSE (rad)", info.get("rot_rmse", float("nan"))],
            ["orientation max error (rad)", info.get("rot_max", float("nan"))],
        ],
    )
    reproduction = dmp.rollout()
    demo = _demo(info.get("source"), ui, path.parent)
    reference = demo if demo is not None else reproduction
    ref_label = "demonstration" if demo is not None else "skill reproduction"
    written = []
    with ui.progress("figures", total=None) as advance:
        curves = [(ref_label, reference)] + ([("reproduction", reproduction)] if demo is not None else [])
        written.append(figures.plot_3d(curves, out / f"{stem}-demo-3d.png", title=f"{stem}: teaching trajectory (Fig. 6)"))
        written.append(figures.plot_axes(curves, out / f"{stem}-demo-axes.png", title=f"{stem}: teaching trajectory per axis"))
        advance()
        rows: list[dict[str, Any]] = []
        cases_path = options.get("cases")
        if cases_path is not None:
            cases = load_cases(cases_path)
            rows, outs = run_cases(dmp, cases)
            ui.table(f"generalisation (Eq. 12 at the nominal end time T = {dmp.tau:g} s)", TABLE_COLUMNS, table_rows(rows))
            groups: dict[str, list[int]] = {}
            for k, r in enumerate(rows):
                groups.setdefault(r["table"] or "", []).append(k)
            for name, idx in groups.items():
                tag = f"table{name}" if name else "cases"
                curves = [(ref_label, reference)] + [(f"{_label(rows[k])}", outs[k]) for k in idx]
                targets = [rows[k]["target"] for k in idx]
                title = f"{stem}: generalisation, table {name}" if name else f"{stem}: generalisation"
                written.append(figures.plot_3d(curves, out / f"{stem}-{tag}-3d.png", title=title, targets=targets))
                written.append(figures.plot_axes(curves, out / f"{stem}-{tag}-axes.png", title=title))
                advance()
    for p in written:
        ui.info(f"figure: {p}")
    errs = [r["error_pct"] for r in rows if r["error_pct"] == r["error_pct"]]
    return {
        "kind": "skill",
        "skill": str(path),
        "demo": info.get("source"),
        "demo_found": demo is not None,
        "tau_s": dmp.tau,
        "n_basis": dmp.params.n_basis,
        "fit": {k: info[k] for k in ("pos_rmse", "pos_max", "rot_rmse", "rot_max") if k in info},
        "cases": str(options.get("cases")) if options.get("cases") is not None else None,
        "rows": rows,
        "max_error_pct": max(errs) if errs else None,
        "figures": [str(p) for p in written],
    }


def _label(row: Mapping[str, Any]) -> str:
    return f"{row['table']}.{row['serial']}" if row["table"] else str(row["serial"])


def _demo(source: Any, ui: Ui, skill_dir: Path | None = None) -> Trajectory | None:
    """The demonstration the skill was fitted to, when that file is still there (as given, or relative
    to the skill file's folder); else None."""
    if not source:
        return None
    p = Path(str(source))
    if not p.exists() and not p.is_absolute() and skill_dir is not None and (skill_dir / p).exists():
        p = skill_dir / p
    if not p.exists():
        ui.info(f"demonstration {p} not found: plotting the skill's reproduction instead")
        return None
    from hrc_cli.io.demo import load_demo

    try:
        return load_demo(p)
    except HrcError as exc:
        ui.warn(f"demonstration not readable ({exc}); plotting the skill's reproduction instead")
        return None
