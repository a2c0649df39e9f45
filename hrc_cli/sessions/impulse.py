"""`hrc collaborate --intent impulse`: the robot reads accelerate / constant / decelerate from the
operator's force impulse and follows the matching speed-generalised trajectory (seed paper 000,
Secs. 3.3 and 4.3).

Per run: approach the start, begin the episode (the simulated operator draws its intention timeline),
then one control loop in which, every period,

    state → ImpulseClassifier.update (Kalman, Eq. 11, Fig. 4 phases) → Stitcher.step (tau 0.7/1.0/1.3)
          → servo to the stitched reference → record (+ /intent/estimate)

and score it: intention accuracy per segment and per sample, detection delay (mean, p50, p95, max),
standstill false accelerations and the Hausdorff distance of Eq. 13 from the executed TCP path to
the trajectory the person intended (:func:`intended_trajectory`) — only where the driver knows the
truth: the sim — and, as a check of the stitching, Eq. 13 to the generalised (tau = 1.0) path the
robot executes (exact by construction: every stitched point lies on it). Writes ``run-NN.mcap``,
``run-NN-intent.png``, ``run-NN-path.png`` and ``summary.json`` (``"mode": "impulse"``).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.config import Section, Settings, setting
from hrc_cli.drivers.world import World
from hrc_cli.errors import HrcError, InputError
from hrc_cli.intent.impulse import ACCELERATE, PHASE_CODE, ImpulseClassifier, ImpulseParams, make_level_rule
from hrc_cli.intent.pulse_level import LevelRule
from hrc_cli.intent.scoring import delay_stats, score
from hrc_cli.motion.stitch import CONSTANT, Stitcher, StitchParams, speed_trajectories
from hrc_cli.sessions import SessionArgs
from hrc_cli.sessions.population import Headline

ESTIMATE_TOPIC = "/intent/estimate"
#: what ``hrc collaborate --operators N`` reports per person (``hrc_cli.sessions.population``)
HEADLINE = (
    Headline("segment_accuracy", "segments recognised (%)", "segments (%)", 100.0),
    Headline("sample_accuracy", "samples recognised (%)", "samples (%)", 100.0),
    Headline("detection_delay_p50_s", "delay p50 (ms)", "p50 (ms)", 1e3),
    Headline("detection_delay_p95_s", "delay p95 (ms)", "p95 (ms)", 1e3),
    Headline("detection_delay_max_s", "delay max (ms)", "max (ms)", 1e3),
    Headline("hausdorff_intended_max_m", "Hausdorff to the intended path, max (mm)", "H (mm)", 1e3),
    Headline("standstill_false_accel", "false accelerations at standstill", "false acc."),
)


@dataclass(frozen=True)
class IntentAdmittance(Settings, table="intent.admittance"):
    """``[intent.admittance]``: the arm is compliant around the stitched reference, so the person's
    force moves the panel (:class:`~hrc_cli.control.admittance.Admittance`, translation only)."""

    stiffness: float = setting(100.0, unit="N/m", min=0.0, max=1e5, help="spring back to the stitched reference")
    damping: float = setting(60.0, unit="N·s/m", min=1.0, max=1e4, help="damping of the compliance")
    mass: float = setting(2.0, unit="kg", min=0.05, max=100.0, help="apparent mass of the compliance")
    deadband: float = setting(0.0, unit="N", min=0.0, max=20.0, help="force deadband")
    max_offset: float = setting(0.1, unit="m", min=0.0, max=1.0, help="bound of the compliance displacement (0: rigid)")

    def make(self) -> Any:
        """The :class:`~hrc_cli.control.admittance.Admittance` (no rotational compliance)."""
        from hrc_cli.control.admittance import Admittance

        return Admittance(self.stiffness, self.damping, self.mass, deadband=self.deadband,
                          max_offset=self.max_offset, max_rot_offset=0.0)


@dataclass(frozen=True)
class IntentConfig(Settings, table="intent"):
    """``[intent]`` keys of the session: the stitched trajectories, scoring and start/goal."""

    settle_s: float = setting(0.15, unit="s", min=0.0, max=2.0, help="reaction time excluded when scoring each intention segment")
    start: np.ndarray | None = setting(None, kind="array", size=3, unit="m",
                                       help="start of the generalised trajectory (base frame; unset: the scenario's)")
    goal: np.ndarray | None = setting(None, kind="array", size=3, unit="m", help="goal of the generalised trajectory (unset: the scenario's)")
    admittance: IntentAdmittance = setting(kind="table", factory=IntentAdmittance, help="[intent.admittance]")
    stitch: StitchParams = field(default_factory=StitchParams)

    @classmethod
    def build(cls, values: dict[str, Any], section: Section) -> IntentConfig:
        return cls(**values, stitch=StitchParams.from_section(section))

    @property
    def taus(self) -> dict[int, float]:
        return self.stitch.taus

    @property
    def duration(self) -> float:
        return self.stitch.duration

    @property
    def blend_s(self) -> float:
        return self.stitch.blend_s


def load_dmp(args: SessionArgs, world: World) -> tuple[Any, str]:
    """The skill: ``--skill FILE``, else a DMP fitted to the world's demonstration (the simulation's)."""
    from hrc_cli.motion.dmp import CartesianDMP, DmpParams

    if args.skill is not None:
        from hrc_cli.io.skillfile import load_skill

        return load_skill(args.skill), str(args.skill)
    demo = world.demonstration()
    if demo is None:
        raise InputError(f"--driver {args.driver}: give the skill to run with --skill FILE",
                         hint="teach it with `hrc teach`, then `hrc fit`")
    return CartesianDMP.fit(demo, DmpParams.from_profile(args.profile)), demo.meta["source"]


def endpoints(cfg: IntentConfig, world: World, dmp: Any) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal (m): ``[intent] start/goal``, else the world's scenario's, else the skill's own."""
    start, goal = cfg.start, cfg.goal
    fixed = world.endpoints() if start is None or goal is None else None
    if fixed is not None:
        start = fixed[0] if start is None else start
        goal = fixed[1] if goal is None else goal
    start = dmp.start_pos if start is None else start
    goal = dmp.goal_pos if goal is None else goal
    return np.asarray(start, float), np.asarray(goal, float)


class IntentDriver:
    """The classifier + stitcher as the loop's reference source (``next``) and hooks.

    The loop calls ``speed_scaling(ctx)`` after reading the state and before asking for the
    reference: that is where the sample is classified (returns nu = 1, the stitcher sets the speed).
    """

    def __init__(self, classifier: ImpulseClassifier, stitcher: Stitcher,
                 rule: LevelRule | None = None) -> None:
        self.clf = classifier
        self.st = stitcher
        self.rule = rule  # None: Eq. 11 as written (the paper's rule)
        self.started = False
        self.est: Any = None
        self.cost_ns: list[int] = []
        self.rows: dict[str, list[Any]] = {k: [] for k in (
            "t", "pos", "vel", "force", "impulse", "speed", "est", "raw", "phase", "valid", "truth", "segment",
            "progress", "tau", "intended")}

    def observe(self, ctx: Any) -> float:
        tangent = self.st.tangent()
        t0 = time.perf_counter_ns()
        est = self.clf.update(ctx.state, direction=tangent)
        if self.rule is not None:
            code, f, df = self.rule.read(float(ctx.state.t), self.clf.filtered, tangent, self.started)
            if self.rule.level == ACCELERATE:  # the push that starts the motion (Fig. 4 initiation)
                self.started = True
            est = replace(est, code=code, force=f, impulse=df)
        self.cost_ns.append(time.perf_counter_ns() - t0)
        if est.phase != "standstill":
            self.started = True
        self.est = est
        return 1.0

    def next(self, dt: float, nu: float) -> Any:
        from hrc_cli.control.loop import Reference

        code = self.est.code if self.est is not None else CONSTANT
        p = self.st.step(dt, code, go=self.started)
        return Reference(np.array(p.pos), np.array(p.quat), np.array(p.vel), np.zeros(3), p.progress / self.st.end, p.done)

    def after_step(self, ctx: Any) -> None:
        e, s, gt = self.est, ctx.state, ctx.ground_truth or {}
        r = self.rows
        r["t"].append(float(s.t))
        r["pos"].append(np.asarray(s.pos, float))
        r["vel"].append(np.asarray(s.lin_vel, float))
        r["force"].append(e.force)
        r["impulse"].append(e.impulse)
        r["speed"].append(e.speed)
        r["est"].append(e.code)
        r["raw"].append(e.raw)
        r["phase"].append(PHASE_CODE[e.phase])
        r["valid"].append(e.valid)
        r["truth"].append(float(gt.get("intention", math.nan)))
        r["segment"].append(float(gt.get("segment", math.nan)))
        r["intended"].append(np.asarray(gt.get("pos", (math.nan,) * 3), float))
        r["progress"].append(self.st.progress)
        r["tau"].append(self.st.taus.get(e.code, math.nan))
        rec = ctx.loop.recorder
        if rec is not None:
            rec.scalars(ESTIMATE_TOPIC, float(s.t), {
                "intention": float(e.code), "raw": float(e.raw), "phase": float(PHASE_CODE[e.phase]),
                "valid": float(e.valid), "force": e.force, "impulse": e.impulse, "speed": e.speed,
                "progress": self.st.progress, "tau": self.st.taus.get(e.code, math.nan)})

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.rows.items()}


def _approach(arm: Any, limits: Any, pos: np.ndarray, quat: np.ndarray, payload: Any = None) -> None:
    """Move to the start pose (minimum jerk at 0.1 m/s) unless already there (``payload``: the loop's
    gravity compensation, :class:`~hrc_cli.control.payload.Payload`)."""
    from hrc_cli.control.loop import ControlLoop, TrajectoryReference, min_jerk_move

    st = arm.state()
    if np.linalg.norm(st.pos - pos) < 1e-4:
        return
    move = min_jerk_move(st.pos, st.quat, pos, quat, speed=0.1, dt=arm.period)
    res = ControlLoop(arm, limits, mode="servo", record_ground_truth=False, payload=payload).run(
        TrajectoryReference(move), settle=0.3)
    if res.stop_reason:
        raise HrcError(f"approach to the start {np.round(pos, 4).tolist()} m stopped: {res.stop_reason}",
                       hint="a straight move from where the arm is; check [intent] start or use --profile curtain-wall-intent")


def intended_trajectory(stitcher: Stitcher, t: np.ndarray, truth: np.ndarray, segment: np.ndarray) -> np.ndarray | None:
    """Where the person meant the panel to be at each sample (m), or None when the truth is unknown.

    The skill's path (the one the three speed trajectories share, seed 000 Sec. 4.3) advanced at the
    tau of the person's *true* intention (``truth``, 1 / 0 / -1 per sample) from the sample on which
    their motion begins (``segment >= 0``), through a copy of ``stitcher`` (same blending): the
    trajectory a robot reading every intention at once and right would follow. (The simulated
    person pushes along the panel's motion and does not steer, so the path is the skill's; their
    plan's straight chord from start to goal lies up to ~45 mm off the curved skill path.)
    """
    t, truth, segment = (np.asarray(v, float).reshape(-1) for v in (t, truth, segment))
    if t.size == 0 or not (np.all(np.isfinite(truth)) and np.all(np.isfinite(segment))):
        return None
    st = copy.copy(stitcher)
    st.reset()
    dts = np.diff(t, prepend=t[0])
    if t.size > 1:
        dts[0] = float(np.median(dts[1:]))
    out = np.empty((t.size, 3))
    go = False
    for i in range(t.size):
        go = go or segment[i] >= 0
        out[i] = st.step(float(dts[i]), int(truth[i]), go=go).pos
    return out


def score_run(data: dict[str, np.ndarray], reference: np.ndarray, settle_s: float, end: float,
              intended: np.ndarray | None = None) -> dict[str, Any]:
    """Intention scores (where the truth is known) and Eq. 13 Hausdorff distances (m).

    ``hausdorff_intended_m``: executed TCP path -> ``intended`` (:func:`intended_trajectory`), each
    executed sample matched to intended samples within ``settle_s`` of its time
    (:func:`~hrc_cli.motion.metrics.hausdorff_timed`; the reaction time the intention scores allow);
    NaN without ``intended`` (a real arm). ``hausdorff_reference_m``: plain Eq. 13 to ``reference``,
    the tau = 1.0 path the robot executes (exact by construction; a check of the stitching).
    """
    from hrc_cli.motion.metrics import hausdorff, hausdorff_timed

    t, est, truth, seg = data["t"] - (data["t"][0] if data["t"].size else 0.0), data["est"], data["truth"], data["segment"]
    moving_idx = np.flatnonzero(data["progress"] > 0)
    out: dict[str, Any] = {}
    nan = float("nan")
    if moving_idx.size:
        executed = data["pos"][moving_idx[0]:]
        out["hausdorff_reference_m"] = hausdorff(executed, reference)      # Eq. 13, executed -> generalised
        out["hausdorff_reference_symmetric_m"] = hausdorff(executed, reference, symmetric=True)
        out["goal_error_m"] = float(np.linalg.norm(data["pos"][-1] - reference[-1]))
    else:
        out["hausdorff_reference_m"] = out["hausdorff_reference_symmetric_m"] = out["goal_error_m"] = nan
    out["hausdorff_intended_m"] = out["hausdorff_intended_symmetric_m"] = nan
    if intended is not None and t.size:
        person = np.flatnonzero(np.isfinite(seg) & (seg >= 0))
        starts = [int(x[0]) for x in (moving_idx, person) if x.size]
        i0 = min(starts) if starts else 0  # from whichever began first: the arm or the person
        a, b, ts = data["pos"][i0:], np.asarray(intended, float)[i0:], t[i0:]
        out["hausdorff_intended_m"] = hausdorff_timed(a, ts, b, ts, settle_s)  # Eq. 13, executed -> intended
        out["hausdorff_intended_symmetric_m"] = hausdorff_timed(a, ts, b, ts, settle_s, symmetric=True)
    if np.all(np.isfinite(truth)) and truth.size:
        # the operator's motion segments, while the arm has not yet arrived at the goal
        in_motion = np.isfinite(seg) & (seg >= 0) & (data["progress"] < end - 1e-9)
        first_motion = int(np.argmax(in_motion)) if in_motion.any() else t.size
        standstill = np.zeros(t.size, bool)
        standstill[:first_motion] = True
        sc = score(t, truth.astype(int), est, in_motion, standstill=standstill, settle_s=settle_s)
        out.update(sc)
    return out


def speeds_arrays(speeds: Mapping[float, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """``speeds`` as .npz arrays: ``speed_t_<tau>``, ``speed_pos_<tau>``."""
    out: dict[str, np.ndarray] = {}
    for tau, (t, p) in speeds.items():
        out[f"speed_t_{tau:g}"], out[f"speed_pos_{tau:g}"] = np.asarray(t, float), np.asarray(p, float)
    return out


def speeds_from(data: Mapping[str, np.ndarray]) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """The speed-generalised trajectories saved with :func:`speeds_arrays` (empty for older runs)."""
    return {float(k[len("speed_t_"):]): (np.asarray(data[k]), np.asarray(data["speed_pos_" + k[len("speed_t_"):]]))
            for k in data if k.startswith("speed_t_") and "speed_pos_" + k[len("speed_t_"):] in data}


def run(args: SessionArgs) -> dict[str, Any]:
    """Run ``args.runs`` runs; write per-run MCAP and figures and ``summary.json``."""
    from hrc_cli.control.loop import ControlLoop
    from hrc_cli.control.payload import Payload
    from hrc_cli.control.safety import SafetyLimits
    from hrc_cli.drivers import open_world, paced
    from hrc_cli.io.recording import RecordingWriter, portable_path, time_base_for

    profile, ui = args.profile, args.ui
    if not profile.has("intent"):
        from rich.markup import escape

        ui.warn(escape(f"{profile.path} has no [intent] table: paper defaults (see profiles/curtain-wall-intent.toml)"))
    params = ImpulseParams.from_profile(profile)
    if args.rule is not None:  # --rule: the classifier, the loop and the recording's metadata all see it
        params = replace(params, rule=args.rule)
    rule = params.rule
    cfg = IntentConfig.from_profile(profile)
    world = open_world(args.driver, profile, seed=args.seed, task=args.task, host=args.host, ft=args.ft)
    dmp, skill_source = load_dmp(args, world)
    start, goal = endpoints(cfg, world, dmp)
    scenario = world.scenario or args.driver
    limits = SafetyLimits.from_profile(profile)
    out = Path(args.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create run directory {out}: {exc.strerror}") from None
    arm = world.arm(realtime=args.realtime, view=args.view)
    runs: list[dict[str, Any]] = []
    with arm:
        first = arm.state()
        ImpulseClassifier.check_channels(first.wrench, first.lin_vel)  # a missing F/T channel fails here
        period = float(arm.period)
        nominal = world.nominal_duration()
        nominal = cfg.duration if nominal is None else nominal  # the scenario's own, else [intent] duration
        trajs = speed_trajectories(dmp, start_pos=start, goal_pos=goal, taus=cfg.taus, tau0=nominal, dt=period)
        stitcher = Stitcher(trajs, blend_s=cfg.blend_s)
        reference = stitcher.arrays[CONSTANT]["pos"]
        start_quat = np.array(stitcher.point(CONSTANT, 0.0).quat)
        max_time = nominal * max(cfg.taus.values()) + 6.0
        payload = Payload.from_profile(profile)  # the F/T sensor's payload: its gravity and bias removed in every loop
        with ui.progress("impulse runs", total=args.runs) as advance:
            for i in range(args.runs):
                _approach(arm, limits, start, start_quat, payload)
                arm.begin_episode(i)  # the sim's operator grips the handle once the panel rests at the start
                _approach(arm, limits, start, start_quat, payload)  # again if the driver went home ([sim] reset_on_episode)
                clf = ImpulseClassifier(params)
                stitcher.reset()
                drv = IntentDriver(clf, stitcher, make_level_rule(params))
                path = out / f"run-{i:02d}.mcap"
                meta = {"mode": "impulse", "profile": portable_path(profile.path), "driver": args.driver, "seed": str(args.seed),
                        "run": str(i), "scenario": scenario, "skill": skill_source, "rule": rule}
                with RecordingWriter(path, metadata=meta, background=paced(args.driver, args.realtime),
                                     time_base=time_base_for(args.driver), live=args.live) as rec:
                    loop = ControlLoop(arm, limits, mode="servo", recorder=rec, speed_scaling=drv.observe,
                                       after_step=[drv.after_step], payload=payload, admittance=cfg.admittance.make())
                    res = loop.run(drv, settle=0.5, duration=max_time)
                data = drv.arrays()
                intended = data.pop("intended")
                if not np.all(np.isfinite(intended)):  # a person without a plan: the stitcher's replay of the truth
                    intended = intended_trajectory(stitcher, data["t"], data["truth"], data["segment"])
                sc = score_run(data, reference, cfg.settle_s, stitcher.end, intended)
                cost = np.asarray(drv.cost_ns, float) / 1e3
                entry = {
                    "run": i, "recording": path.name, "samples": res.samples, "duration_s": res.duration,
                    "finished": res.finished, "stop_reason": res.stop_reason, "interrupted": res.interrupted,
                    **{k: v for k, v in sc.items() if k != "per_segment"},
                    "classifier_us_p50": float(np.median(cost)) if cost.size else float("nan"),
                    "classifier_us_p99": float(np.percentile(cost, 99)) if cost.size else float("nan"),
                    "loop_step_us": res.step_stats(), "tracking": res.tracking(),
                    "rejected": clf.counters(), "per_segment": sc.get("per_segment", []),
                }
                speeds = {cfg.taus[k]: (trajs[k].t, trajs[k].pos) for k in trajs}
                with_intended = data if intended is None else {**data, "intended": intended}
                if args.run_figures is not None:  # the report layer draws (sessions never do)
                    entry["figures"] = [p.name for p in args.run_figures(with_intended, reference, out, f"run-{i:02d}",
                                                                          cfg.taus, speeds)]
                extra = {} if intended is None else {"intended": intended}
                np.savez_compressed(out / f"run-{i:02d}-intent.npz", **data, reference=reference, **extra,
                                    **speeds_arrays(speeds))
                runs.append(entry)
                advance(1)
                if res.interrupted or res.stop_reason:
                    ui.warn(f"run {i}: {'interrupted' if res.interrupted else res.stop_reason}")
                    break
    summary = summarize(runs)
    summary.update(mode="impulse", rule=rule, driver=args.driver, profile=str(profile.path), seed=args.seed, scenario=scenario,
                   skill=skill_source, start=start.tolist(), goal=goal.tolist(), taus={str(k): v for k, v in cfg.taus.items()},
                   duration_tau1_s=nominal, out_dir=str(out), runs=runs)
    from hrc_cli.ui import to_json

    (out / "summary.json").write_text(to_json(summary))
    return summary


def _finite(x: Any) -> bool:
    return x is not None and math.isfinite(float(x))


def _mean(runs: list[dict[str, Any]], key: str) -> float:
    vals = [float(r[key]) for r in runs if _finite(r.get(key))]
    return float(np.mean(vals)) if vals else float("nan")


def _max(runs: list[dict[str, Any]], key: str) -> float:
    return max((float(r[key]) for r in runs if _finite(r.get(key))), default=float("nan"))


def summarize(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Averages over the runs (the paper averages its five runs); delay percentiles over all changes."""
    seg_total = sum(int(r.get("segments", 0)) for r in runs)
    seg_ok = sum(int(r.get("segments_recognised", 0)) for r in runs)
    delays = [float(s["delay_s"]) for r in runs for s in r.get("per_segment", []) if _finite(s.get("delay_s"))]
    pooled = delay_stats(delays)
    return {
        "n_runs": len(runs),
        "segment_accuracy": seg_ok / seg_total if seg_total else float("nan"),
        "segments": seg_total,
        "segments_recognised": seg_ok,
        "sample_accuracy": _mean(runs, "sample_accuracy"),
        "detection_delay_mean_s": _mean(runs, "detection_delay_mean_s"),
        "detection_delay_p50_s": pooled["detection_delay_p50_s"],
        "detection_delay_p95_s": pooled["detection_delay_p95_s"],
        "detection_delay_max_s": pooled["detection_delay_max_s"],
        "changes_detected": len(delays),
        "standstill_false_accel": sum(int(r.get("standstill_false_accel", 0)) for r in runs),
        "hausdorff_intended_mean_m": _mean(runs, "hausdorff_intended_m"),
        "hausdorff_intended_max_m": _max(runs, "hausdorff_intended_m"),
        "hausdorff_reference_mean_m": _mean(runs, "hausdorff_reference_m"),
        "hausdorff_reference_max_m": _max(runs, "hausdorff_reference_m"),
        "classifier_us_p50": _mean(runs, "classifier_us_p50"),
        "rejected_samples": sum(int(r["rejected"]["rejected"]) for r in runs),
        "all_finished": all(bool(r["finished"]) for r in runs),
    }
