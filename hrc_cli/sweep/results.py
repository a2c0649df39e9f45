"""A sweep's files: ``cells/<key>/`` per cell, ``results.csv`` (+ ``.parquet``), ``sweep.json``, ``figures/``.

``cells/<key>/result.json`` is written last and atomically: a cell counts as done once it holds
``"ok": true``, so an interrupted sweep keeps every finished cell and loses none half-written.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.sweep.cells import Cell, CellResult
from hrc_cli.ui import to_json

RESULT = "result.json"


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def write_cell(cell_dir: Path, cell: Cell, result: CellResult, backend: str) -> dict[str, Any]:
    """Write what a worker sent back (its files, when remote) and the cell's ``result.json``; returns the record."""
    cell_dir.mkdir(parents=True, exist_ok=True)
    for rel, data in result.files.items():
        dest = cell_dir / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes(data)
    if result.ok and not (cell_dir / "summary.json").exists():
        (cell_dir / "summary.json").write_text(to_json(result.summary or {}))
    record = {
        "key": cell.key, "ok": result.ok, "error": result.error, "axes": cell.axes,
        "command": cell.settings["command"], "options": cell.settings["options"], "overrides": cell.settings["overrides"],
        "inputs": cell.inputs, "wall_s": result.wall_s, "backend": backend, "node": result.node,
        "worker_dir": result.worker_dir, "summary": result.summary,
    }
    _atomic_write(cell_dir / RESULT, to_json(record).encode())
    return record


def load_record(cell_dir: Path) -> dict[str, Any] | None:
    """A cell's record, or None when it has not finished (or its file is unreadable)."""
    try:
        return json.loads((cell_dir / RESULT).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def metric(summary: Any, dotted: str) -> Any:
    """``a.b.0.c`` into a summary (integers index lists, -1 the last); None when absent."""
    node = summary
    for part in dotted.split("."):
        if isinstance(node, Mapping) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.lstrip("-").isdigit() and -len(node) <= int(part) < len(node):
            node = node[int(part)]
        else:
            return None
    return node


def table(cells: Sequence[Cell], records: Mapping[str, dict[str, Any]], metrics: Sequence[str]) -> list[dict[str, Any]]:
    """One row per cell in the spec's order: key, status, axes' values, metrics (NaN when missing), error."""
    rows = []
    for cell in cells:
        rec = records.get(cell.key)
        status = "missing" if rec is None else "ok" if rec["ok"] else "failed"
        row: dict[str, Any] = {"cell": cell.key, "status": status}
        row.update({k: json.dumps(v) if isinstance(v, list) else v for k, v in cell.axes.items()})
        for m in metrics:
            v = metric(rec["summary"], m) if rec and rec["ok"] else None
            row[m] = float(v) if isinstance(v, int | float) and not isinstance(v, bool) else (
                float("nan") if v is None else json.dumps(v) if isinstance(v, list | dict) else v)
        row["wall_s"] = rec["wall_s"] if rec else float("nan")
        row["error"] = (rec or {}).get("error") or ""
        rows.append(row)
    return rows


def write_table(out: Path, rows: Sequence[dict[str, Any]]) -> list[Path]:
    """``results.csv`` always, ``results.parquet`` when pyarrow is installed."""
    paths = [out / "results.csv"]
    cols = list(rows[0]) if rows else ["cell", "status"]
    with paths[0].open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return paths
    pq.write_table(pa.Table.from_pylist(list(rows)), out / "results.parquet")
    return [*paths, out / "results.parquet"]


_SUFFIX_UNITS = {"_mm": "mm", "_m": "m", "_ms": "ms", "_s": "s", "_us": "µs", "_hz": "Hz"}


def axis_label(name: str) -> str:
    """``name`` with its unit: a profile setting's declared unit (``operator.stiffness (N/m)``), or a
    metric's from its name's suffix (``final.deviation_max_mm (mm)``); as it is when neither says."""
    from hrc_cli.sweep.spec import declared_setting

    d = declared_setting(name) if "." in name else None
    unit = d.spec.unit if d is not None else next((u for suf, u in _SUFFIX_UNITS.items() if name.endswith(suf)), "")
    return f"{name} ({unit})" if unit else name


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def write_figures(out: Path, axes: Mapping[str, Sequence[Any]], metrics: Sequence[str],
                  rows: Sequence[dict[str, Any]]) -> list[Path]:
    """One figure per metric and axis: the metric against the axis, the mean over seeds with their
    spread (min to max, and every seed as a dot), one line per combination of the other axes."""
    from hrc_cli.report.figures import _plt, save_figure

    done = [r for r in rows if r["status"] == "ok"]
    paths: list[Path] = []
    if not done:
        return paths
    plt = _plt()
    for m in metrics:
        ys = [r[m] for r in done]
        if not all(isinstance(y, float) for y in ys):
            continue  # not a number: only in the table
        for a, values in axes.items():
            others = [b for b in axes if b not in (a, "seed")]
            groups: dict[str, list[dict[str, Any]]] = {}
            for r in done:
                groups.setdefault(", ".join(f"{b}={r[b]}" for b in others), []).append(r)
            shown = [str(v) if not isinstance(v, list) else json.dumps(v) for v in values]
            numeric = _numeric(values)
            xs_of = {s: (float(v) if numeric else float(i)) for i, (s, v) in enumerate(zip(shown, values, strict=True))}
            fig, ax = plt.subplots(figsize=(6.4, 4.2))
            for label, grp in list(groups.items())[:10]:
                xs, mean, lo, hi = [], [], [], []
                for s in shown:
                    y = np.array([r[m] for r in grp if str(r[a]) == s], float)
                    y = y[np.isfinite(y)]
                    if y.size:
                        xs.append(xs_of[s])
                        mean.append(y.mean())
                        lo.append(max(y.mean() - y.min(), 0.0))  # equal values: the mean may be an ulp off
                        hi.append(max(y.max() - y.mean(), 0.0))
                        ax.plot([xs_of[s]] * y.size, y, ".", color="0.6", ms=4)
                if xs:
                    ax.errorbar(xs, mean, yerr=[lo, hi], marker="o", capsize=3, label=label or None)
            if not numeric:
                ax.set_xticks(list(xs_of.values()), shown)
            ax.set_xlabel(axis_label(a))
            ax.set_ylabel(axis_label(m))
            spread = "over seeds" if "seed" in axes and a != "seed" else "over the other cells"
            ax.set_title(f"{m} vs {a} (mean, min-max {spread})", fontsize=9)
            if any(groups) and len(groups) > 1:
                ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
            fig.tight_layout()
            safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in f"{m}--{a}")
            paths.append(save_figure(fig, out / "figures" / f"{safe}.png"))
    return paths


