"""Collaboration sessions: the iterative learning cycles and the intention-driven modes.

Each mode is a module with ``run(args: SessionArgs) -> dict`` returning the summary that is also
written to ``<out_dir>/summary.json``; the `collaborate` command only parses and dispatches.
Sessions write data and never render it: the mode's ``hrc_cli.report`` module (a layer above) prints
the final table (``print_summary``) and draws the figures, passed in as ``SessionArgs.run_figures``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hrc_cli.registry import Registry

if TYPE_CHECKING:  # light: `hrc collaborate --help` reads MODES without numpy
    from hrc_cli.config import Profile
    from hrc_cli.io.live import LiveSink
    from hrc_cli.ui import Ui

#: ``hrc collaborate --intent`` value -> the mode's module: ``hrc_cli.sessions.<mode>`` runs it,
#: ``hrc_cli.report.<mode>`` reports on it (``summary.json["mode"]``)
MODES: Registry[str] = Registry("collaboration mode")
MODES.add("none", "learning", help="learning cycles: speed, path and stiffness from the person's force (seed 001)")
MODES.add("impulse", "impulse", help="intention from force impulses: speed up, keep, slow down (seed 000)")
MODES.add("lstm", "slots", help="intention from hand motion: which of four slots (seed 002)")


@dataclass
class SessionArgs:
    profile: Profile
    driver: str
    out_dir: Path
    ui: Ui
    seed: int = 0
    cycles: int = 8
    align: str = "projection"
    task: str | None = None
    skill: Path | None = None
    model: Path | None = None
    net: str = "optinet"
    host: str | None = None
    ft: str | None = None
    realtime: bool = False
    runs: int = 1
    #: ``--rule`` of ``--intent impulse`` (None: the profile's ``[intent] rule``)
    rule: str | None = None
    #: draws one run's figures, ``(data, reference, out_dir, stem, taus, speeds) -> [paths]``: the report's
    #: ``run_figures`` of the mode, passed in by the caller (None: no figures)
    run_figures: Callable[..., list[Any]] | None = None
    #: ``--foxglove``: the live sink every recording of the session also writes to (``hrc_cli.io.live``)
    live: LiveSink | None = None
    #: ``--view``: MuJoCo's viewer on the simulated arm
    view: bool = False

