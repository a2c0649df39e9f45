"""`hrc collaborate`: run pHRC sessions (iterative learning, force-impulse or LSTM intention)."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Annotated

import typer

from hrc_cli import signals
from hrc_cli.commands.common import (
    DriverOpt,
    FoxgloveHostOpt,
    FoxgloveOpt,
    FoxglovePortOpt,
    FoxgloveRateOpt,
    FtOpt,
    HostOpt,
    JsonOpt,
    OperatorSeedOpt,
    ProfileOpt,
    RealtimeOpt,
    SeedOpt,
    ViewOpt,
    check_view,
    choice_option,
    live_view,
    person,
    simulated_person,
)
from hrc_cli.errors import InputError
from hrc_cli.intent import RULES
from hrc_cli.learn import ALIGNERS
from hrc_cli.sessions import MODES


def collaborate(
    driver: DriverOpt = "sim",
    profile: ProfileOpt = None,
    cycles: Annotated[int, typer.Option("--cycles", "-n", min=1, help="Learning cycles (repetitions).")] = 8,
    align: Annotated[str, choice_option(ALIGNERS, "--align", "Alignment of each cycle to the reference (seed 001 Eq. 22 or a baseline).")] = "projection",
    intent: Annotated[str, choice_option(MODES, "--intent", "Intention source: none (learning cycles), impulse (force), lstm (hand motion).")] = "none",
    task: Annotated[str | None, typer.Option(help="Task of the profile's scenario: rod | curtain-wall | slots.")] = None,
    skill: Annotated[Path | None, typer.Option(help="Skill file (JSON) to start from [default: the task's shipped demo].")] = None,
    model: Annotated[Path | None, typer.Option(help="Intention model (.pt) for --intent lstm.")] = None,
    net: Annotated[str, typer.Option(help="Network for --intent lstm: optinet | handnet.")] = "optinet",
    runs: Annotated[int, typer.Option(min=1, help="Independent runs (episodes) for the intention modes.")] = 1,
    rule: Annotated[str | None, choice_option(RULES, "--rule", "How --intent impulse reads the force [default: the profile's [intent] rule].")] = None,
    seed: SeedOpt = 0,
    operator_seed: OperatorSeedOpt = None,
    operators: Annotated[int | None, typer.Option(
        "--operators", min=1,
        help="Run N simulated people of the profile's [population] (persons K..K+N-1 with --operator-seed K, "
             "default 0; person K+i with --seed SEED+i), each into OUT/person-KKK/, and report the spread.")] = None,
    host: HostOpt = None,
    ft: FtOpt = None,
    realtime: RealtimeOpt = False,
    out: Annotated[Path, typer.Option("--out", "-o", help="Run directory for recordings, policy and summary.json.")] = Path("runs/collaborate"),
    foxglove: FoxgloveOpt = False,
    foxglove_port: FoxglovePortOpt = None,
    foxglove_host: FoxgloveHostOpt = None,
    foxglove_rate: FoxgloveRateOpt = None,
    view: ViewOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Work with the robot: it reads your intention and improves the skill cycle by cycle.

    Example: hrc collaborate --driver sim --profile rod-groove --cycles 8 --align projection -o runs/rod

    Twenty simulated people (docs/operator.md): hrc collaborate --profile rod-groove --operators 20 -o runs/rod-20

    Watch it live: add --realtime --foxglove (Foxglove: ws://127.0.0.1:8765; every cycle's recorded topics), or --view (MuJoCo's viewer).
    """
    from hrc_cli.io.paths import output_dir
    from hrc_cli.io.profiles import load_profile
    from hrc_cli.report import mode_modules
    from hrc_cli.sessions import SessionArgs
    from hrc_cli.ui import Ui
    check_view(view, driver)
    output_dir(out)
    ui = Ui(json_mode=json_out)
    session, report = mode_modules(intent)  # the session writes the run, its report module renders it
    prof = load_profile(profile)
    if operators is not None:
        simulated_person(driver, "--operators runs simulated people")
        if view:
            raise InputError("--view shows one run; it does not go with --operators", hint="drop --view, or run one --operator-seed")
    else:
        prof = person(prof, operator_seed, driver)
    args = SessionArgs(
        profile=prof, driver=driver, out_dir=out, ui=ui, seed=seed, cycles=cycles,
        align=align, task=task, skill=skill, model=model, net=net, host=host, ft=ft, realtime=realtime, runs=runs, rule=rule,
        run_figures=getattr(report, "run_figures", None),
        view=view,
    )
    # the server starts before anything moves; SIGTERM / SIGHUP end the session as Ctrl+C does
    with live_view(ui, foxglove, foxglove_host, foxglove_port, foxglove_rate) as live, signals.guard(hint=f"what finished is kept in {out}"):
        args.live = live
        if operators is None:
            summary = session.run(args)
        else:
            from hrc_cli.sessions import population

            summary = population.run(args, session, operators=operators, first=operator_seed or 0)
            report = importlib.import_module("hrc_cli.report.population")
    report.print_summary(ui, summary)
    ui.result(summary)


def register(app: typer.Typer) -> None:
    app.command("collaborate")(collaborate)
