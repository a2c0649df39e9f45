"""``hrc collaborate`` learning cycles (seed 001): demonstrate once, then learn path, speed and stiffness.

Cycle 0 is the demonstration: the robot is compliant (teach mode), the operator moves the object
slowly, the recording is fitted with a Cartesian DMP (the skill; or ``--skill`` gives one). Cycles
1..N run the policy on the control loop with speed scaling (Eqs. 2-4) and variable impedance
(Eq. 20); after each cycle the measured motion is aligned (``--align``) and the policy updated
(Eqs. 5-21, :mod:`hrc_cli.learn.learner`). Writes into ``out_dir``: ``cycle-NN.mcap`` per cycle,
``policy.json`` (``"format": "hrc-policy"``), ``learning.npz`` (per-cycle arrays for the report) and
``summary.json`` with ``"mode": "learning"``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.config import Profile, Section, Settings, setting
from hrc_cli.control.admittance import Admittance
from hrc_cli.control.loop import ControlLoop, StepContext
from hrc_cli.control.payload import Payload
from hrc_cli.control.safety import SafetyLimits
from hrc_cli.drivers import World, open_world, paced
from hrc_cli.drivers.world import UnknownScenario
from hrc_cli.errors import HrcError, InputError
from hrc_cli.io.recording import RecordingWriter, portable_path, time_base_for
from hrc_cli.learn import ALIGNERS, hand
from hrc_cli.learn.learner import LearningRates, align_all, learn_cycle
from hrc_cli.learn.metrics import distance_measure, max_deviation, normalised_path_length, point_to_polyline
from hrc_cli.learn.policy import FORMAT as POLICY_FORMAT
from hrc_cli.learn.policy import Policy, load_policy, skill_id
from hrc_cli.learn.stiffness import StiffnessBounds
from hrc_cli.motion.trajectory import Trajectory
from hrc_cli.sessions import SessionArgs
from hrc_cli.sessions.learning_control import CompliantDemo, LearningHooks, PolicyReference, SpeedScaling
from hrc_cli.sessions.population import Headline
from hrc_cli.ui import to_json

MODE = "learning"
SEGMENTS = {"start": (0.0, 0.1), "middle": (0.4, 0.6), "end": (0.9, 1.0)}  # of normalised path length
#: what ``hrc collaborate --operators N`` reports per person (``hrc_cli.sessions.population``)
HEADLINE = (
    Headline("final.deviation_max_mm", "learned path, max deviation from the intended (mm)", "dev (mm)"),
    Headline("final.stiffness_ratio_ends_to_middle", "stiffness ratio ends : middle", "K ratio"),
    Headline("final.alignment.projection", "Fig. 4 distance measure, projection", "DM proj."),
    Headline("final.alignment.dtw", "Fig. 4 distance measure, DTW", "DM DTW"),
    Headline("final.alignment.phase", "Fig. 4 distance measure, same phase", "DM phase"),
    Headline("final.speed_error_whole_max", "speed error, whole path (max, of peak speed)", "speed err."),
    Headline("final.nu_c_max", "learned speed factor nu_c, max", "nu_c max"),
    Headline("final.effort_mean_n", "effort, last cycle: mean |F| (N)", "|F| (N)"),
    Headline("final.hand_stiffness", "hand stiffness measured by the dither (N/m)", "K_h (N/m)"),
    Headline("final.stops_detected", "stops detected", "stops"),
)
COLUMNS = ("cycle", "T (s)", "nu mean", "nu max", "dev (mm)", "DM", "K lateral (N/m)", "stops")


@dataclass(frozen=True)
class LearningConfig(Settings, table="learning"):
    """``[learning]`` keys of the session (grid, RBFs, initial variances, the demonstration), with the
    ``[learning]`` rates, ``[speed_scaling]`` and ``[stiffness]`` of the learner."""

    grid: int = setting(300, min=20, max=5000, help="phases on which a cycle is aligned and learned")
    n_basis: int = setting(40, min=3, max=500, help="RBFs of the phase per learned signal (seed 001 Eq. 3)")
    initial_variance: float = setting(2.5e-5, unit="m^2", min=0.0, max=1.0, help="starting positional variance (the robot starts compliant)")
    initial_rot_variance: float = setting(0.01, unit="rad^2", min=0.0, max=10.0, help="starting rotational variance")
    settle: float = setting(0.3, unit="s", min=0.0, max=10.0, help="time a cycle runs on after the reference ends")
    max_cycle_time: float = setting(60.0, unit="s", min=1.0, max=3600.0, help="a cycle longer than this is stopped")
    demo_speed_threshold: float = setting(0.003, unit="m/s", min=0.0, max=1.0, help="the demonstration starts and ends at this speed")
    demo_damping: float = setting(30.0, unit="N·s/m", min=1.0, max=1e4, help="Cartesian damping of the compliant demonstration")
    demo_deadband: float = setting(0.25, unit="N", min=0.0, max=100.0,
                                   help="force dead band of the compliant demonstration (a hand of stiffness K stops deadband / K short)")
    rates: LearningRates = field(default_factory=LearningRates)
    scaling: SpeedScaling = field(default_factory=SpeedScaling)
    bounds: StiffnessBounds = field(default_factory=StiffnessBounds)

    @classmethod
    def build(cls, values: dict[str, Any], section: Section) -> LearningConfig:
        p = section.profile
        return cls(**values, rates=LearningRates.from_profile(p), scaling=SpeedScaling.from_profile(p),
                   bounds=StiffnessBounds.from_profile(p))


@dataclass(frozen=True)
class CycleScenario(Settings, table="collaborate"):
    """``[collaborate] kind``: whom the simulation puts at the handle in the learning cycles."""

    kind: str = setting("rod-cycles", help="the simulated operator of the learning cycles (a registered scenario kind)")


def run(args: SessionArgs) -> dict[str, Any]:
    """Run the demonstration and ``args.cycles`` learning cycles; returns (and writes) the summary."""
    profile, ui = args.profile, args.ui
    cfg = LearningConfig.from_profile(profile)
    ALIGNERS.get(args.align)  # an unknown method fails before anything moves
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    world = _world(args)
    kind = world.scenario or "real"
    if kind == "rod-cycles" and world.task != "rod":
        raise InputError(
            f"{profile.path}: the rod-cycles collaboration needs the rod task, the profile's task is {world.task!r}",
            hint="use --profile rod-groove, or set [collaborate] kind to a scenario of this task",
        )
    arm = world.arm(realtime=args.realtime, view=args.view)
    limits = SafetyLimits.from_profile(profile)
    wall0 = time.perf_counter()
    rows: list[list[Any]] = []
    per_cycle: list[dict[str, Any]] = []
    arrays: dict[str, Any] = {}
    with arm:
        tcp_site = getattr(getattr(arm, "task", None), "tcp", "tool")
        intended = world.intended_path(tcp_site)
        policy, demo_info = _initial_policy(args, arm, limits, cfg, kind, out)
        demo_grid_pos = policy.tables().pos  # the reference of cycle 1
        arrays["demo_pos"] = demo_info.get("pos", np.zeros((0, 3)))
        with _LiveTable(ui) as live:
            for cycle in range(1, args.cycles + 1):
                policy, row, info, arr = _cycle(args, arm, limits, cfg, policy, cycle, intended, out, kind)
                rows.append(row)
                per_cycle.append(info)
                for k, v in arr.items():
                    arrays[f"c{cycle:02d}_{k}"] = v
                policy.history.append(info)
                policy.save(out / "policy.json")
                live.add(row)
    final = _final_metrics(world, policy, intended, per_cycle)
    learned_skill = _save_replay_skill(policy, profile, out, ui)
    arrays["final_u"] = final.pop("_u")
    arrays["final_nu_c"] = final.pop("_nu_c")
    arrays["final_nu_pref"] = final.pop("_nu_pref")
    arrays["final_kdiag"] = final.pop("_kdiag")
    arrays["final_pos"] = policy.tables().pos
    arrays["grid_phase"] = policy.phase
    arrays["demo_grid_pos"] = demo_grid_pos
    if intended is not None:
        arrays["intended"] = intended
    np.savez_compressed(out / "learning.npz", **arrays)
    summary = {
        "mode": MODE,
        "driver": args.driver,
        "profile": str(profile.path),
        "scenario": kind,
        "align": args.align,
        "seed": args.seed,
        "cycles": args.cycles,
        "tcp_site": tcp_site,
        "skill": {k: v for k, v in policy.skill.items() if k != "dmp"},
        "demonstration": {k: v for k, v in demo_info.items() if k != "pos"},
        "per_cycle": per_cycle,
        "final": final,
        "files": {
            "policy": str(out / "policy.json"),
            "learned_skill": learned_skill,
            "recordings": [str(out / f"cycle-{c:02d}.mcap") for c in range(0 if demo_info.get("recorded") else 1, args.cycles + 1)],
            "arrays": str(out / "learning.npz"),
        },
        "wall_s": time.perf_counter() - wall0,
    }
    (out / "summary.json").write_text(to_json(summary))
    return summary


# --- set-up ----------------------------------------------------------------------------------------


def _world(args: SessionArgs) -> World:
    """The run's world; in the simulation, the scenario of ``[collaborate] kind`` (its person)."""
    kind = CycleScenario.from_profile(args.profile).kind
    try:
        return open_world(args.driver, args.profile, seed=args.seed, task=args.task, scenario=kind,
                          host=args.host, ft=args.ft)
    except UnknownScenario as exc:
        raise args.profile.section("collaborate").error("kind", str(exc)) from None


def _initial_policy(args: SessionArgs, arm: Any, limits: SafetyLimits, cfg: LearningConfig, kind: str,
                    out: Path) -> tuple[Policy, dict[str, Any]]:
    """From ``--skill`` (a policy to continue, or a skill file) or a demonstration in cycle 0."""
    if args.skill is not None:
        return _policy_from_file(Path(args.skill), args, kind, cfg)
    from hrc_cli.motion.dmp import CartesianDMP, DmpParams

    traj, info = _demonstrate(args, arm, limits, cfg, out)
    try:
        dmp = CartesianDMP.fit(traj, DmpParams.from_profile(args.profile))
    except ValueError as exc:
        raise HrcError(f"the demonstration could not be fitted: {exc}") from None
    nominal = dmp.rollout(dt=0.005)
    dmp_dict = dmp.to_dict()
    skill = {"name": f"{kind}-demo", "id": skill_id(dmp_dict), "task": kind, "source": "demonstration (cycle 0)",
             "dmp": dmp_dict}
    pol = Policy.initial(skill, nominal, alpha_x=dmp.params.alpha_x, n_basis=cfg.n_basis, grid=cfg.grid,
                         bounds=cfg.bounds, initial_variance=cfg.initial_variance,
                         initial_rot_variance=cfg.initial_rot_variance)
    info["fit_rmse_mm"] = 1000.0 * float(np.sqrt(np.mean(np.sum(
        (np.column_stack([np.interp(traj.t - traj.t[0], nominal.t, nominal.pos[:, k]) for k in range(3)]) - traj.pos) ** 2,
        axis=1))))
    return pol, info


def _policy_from_file(path: Path, args: SessionArgs, kind: str, cfg: LearningConfig) -> tuple[Policy, dict[str, Any]]:
    if not path.exists():
        raise InputError(f"skill file not found: {path}")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a JSON skill or policy file ({exc})") from None
    if isinstance(data, dict) and data.get("format") == POLICY_FORMAT:
        pol = load_policy(path)
        if pol.skill.get("task") != kind:
            raise InputError(
                f"{path}: policy was learned for skill {pol.skill.get('name')!r} (task {pol.skill.get('task')!r}), "
                f"not for this profile's scenario {kind!r}"
            )
        return pol, {"source": str(path), "continued_from_cycle": pol.cycles}
    from hrc_cli.io.skillfile import skill_from_dict

    dmp = skill_from_dict(data, str(path))
    nominal = dmp.rollout(dt=0.005)
    skill = {"name": path.stem, "id": skill_id(dmp.to_dict()), "task": kind, "source": str(path), "dmp": dmp.to_dict()}
    pol = Policy.initial(skill, nominal, alpha_x=dmp.params.alpha_x, n_basis=cfg.n_basis, grid=cfg.grid,
                         bounds=cfg.bounds, initial_variance=cfg.initial_variance,
                         initial_rot_variance=cfg.initial_rot_variance)
    return pol, {"source": str(path)}


def _demonstrate(args: SessionArgs, arm: Any, limits: SafetyLimits, cfg: LearningConfig, out: Path) -> tuple[Trajectory, dict[str, Any]]:
    """Cycle 0: robot compliant in translation (:class:`CompliantDemo`), the operator moves the object;
    returns the motion trimmed to where it moves."""
    arm.begin_episode(0)
    t_rows: list[float] = []
    p_rows: list[np.ndarray] = []
    q_rows: list[np.ndarray] = []
    v_rows: list[float] = []

    def collect(ctx: StepContext) -> None:
        st = ctx.state
        t_rows.append(float(st.t))
        p_rows.append(st.pos)
        q_rows.append(st.quat)
        v_rows.append(float(np.linalg.norm(st.lin_vel)))

    def finished(ctx: StepContext) -> bool:
        gt = ctx.ground_truth or {}
        return bool(gt.get("done", 0.0)) and v_rows[-1] < cfg.demo_speed_threshold

    meta = {"profile": portable_path(args.profile.path), "cycle": "0", "mode": "demonstration", "seed": str(args.seed)}
    st0 = arm.state()
    demo = CompliantDemo(st0.pos, st0.quat, cfg.demo_damping, deadband=cfg.demo_deadband)
    with RecordingWriter(out / "cycle-00.mcap", metadata=meta, background=paced(args.driver, args.realtime),
                         time_base=time_base_for(args.driver), live=args.live) as rec:
        loop = ControlLoop(arm, limits, mode="servo", recorder=rec, before_command=[demo.before_command],
                           payload=Payload.from_profile(args.profile),
                           after_step=[collect], realtime=args.realtime)
        res = loop.run(demo, duration=cfg.max_cycle_time, stop_when=finished)
    if res.interrupted:
        raise KeyboardInterrupt
    if res.stop_reason:
        raise HrcError(f"demonstration stopped: {res.stop_reason}")
    t = np.asarray(t_rows)
    pos = np.asarray(p_rows)
    v = np.asarray(v_rows)
    moving = np.flatnonzero(v > cfg.demo_speed_threshold)
    if moving.size < 10:
        raise HrcError("the demonstration did not move (no operator at the handle?)")
    a, b = int(moving[0]), int(moving[-1]) + 1
    traj = Trajectory(t[a:b] - t[a], pos[a:b], np.asarray(q_rows)[a:b], meta={"source": "demonstration"})
    info = {"duration_s": float(traj.duration), "samples": len(traj), "recorded": True, "pos": pos[a:b],
            "stop_reason": res.stop_reason}
    return traj, info


# --- one cycle -------------------------------------------------------------------------------------


def _cycle(args: SessionArgs, arm: Any, limits: SafetyLimits, cfg: LearningConfig, policy: Policy, cycle: int,
           intended: np.ndarray | None, out: Path, kind: str) -> tuple[Policy, list[Any], dict[str, Any], dict[str, np.ndarray]]:
    arm.begin_episode(cycle)
    tab = policy.tables()
    ref = PolicyReference(tab, policy.tau, policy.alpha_x)
    start_gap = float(np.linalg.norm(arm.state().pos - tab.pos[0]))
    if start_gap > 0.005:
        args.ui.warn(f"cycle {cycle}: the arm is {1000 * start_gap:.1f} mm from the policy's start")
    meta = {"profile": portable_path(args.profile.path), "cycle": str(cycle), "mode": MODE, "align": args.align,
            "seed": str(args.seed), "scenario": kind}
    with RecordingWriter(out / f"cycle-{cycle:02d}.mcap", metadata=meta, background=paced(args.driver, args.realtime),
                         time_base=time_base_for(args.driver), live=args.live) as rec:
        dither = hand.Dither(cfg.rates.dither_amplitude) if cfg.rates.dithers else None
        hooks = LearningHooks(ref, cfg.scaling, stop_fraction=cfg.rates.stop_fraction, recorder=rec, bounds=cfg.bounds,
                              dither=dither)
        adm = Admittance.from_profile(args.profile)
        loop = ControlLoop(arm, limits, mode="servo", admittance=adm, recorder=rec, realtime=args.realtime,
                           payload=Payload.from_profile(args.profile),
                           speed_scaling=hooks.speed_scaling, before_command=[hooks.before_command],
                           after_step=[hooks.after_step])
        res = loop.run(ref, settle=cfg.settle, duration=min(cfg.max_cycle_time, 6.0 * policy.tau + 10.0))
    if res.interrupted:  # Ctrl+C: the recordings and the policy of the finished cycles are kept
        raise KeyboardInterrupt
    if res.stop_reason:
        where = ""
        if hooks.rows["pos"]:
            p = hooks.rows["pos"][-1]
            where = f" at {100.0 * ref.x / (ref.g - 1):.0f}% of the path, TCP ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m"
        raise HrcError(f"cycle {cycle} stopped{where}: {res.stop_reason}")
    if not res.finished:
        raise HrcError(f"cycle {cycle} did not reach the end of the path within {res.duration:.1f} s")
    samples = hooks.samples()
    measured = hooks.hand_impedance()
    k_hand = hand.stiffness_to_use(measured, [(c.get("hand") or {}).get("measured_stiffness") for c in policy.history],
                                   cfg.rates.hand_stiffness)
    rates = replace(cfg.rates, hand_stiffness=k_hand)
    aligned = align_all(tab, samples, rates)  # every method on the same data; the chosen one is learned
    new, diag = learn_cycle(policy, samples, args.align, rates, kappa=aligned[args.align].kappa)
    new_tab = new.tables()
    stops = _count_runs(diag["stopped_samples"])
    nu = samples.nu
    lateral = new_tab.kdiag[:, 1:].mean(axis=1)
    dev = max_deviation(new_tab.pos, intended) if intended is not None else float("nan")
    dm = distance_measure(new_tab.pos, intended) if intended is not None else float("nan")
    info = {
        "cycle": cycle,
        "duration_s": float(res.duration),
        "wall_s": float(res.wall_s),
        "mean_nu": float(np.mean(nu)),
        "max_nu": float(np.max(nu)),
        "deviation_max_mm": 1000.0 * dev,
        "distance_measure": dm,
        "k_lateral_min": float(lateral.min()),
        "k_lateral_max": float(lateral.max()),
        "stops": stops,
        "suspended_fraction": float(np.mean(diag["suspended"])),
        "hand": hand.summary(measured, k_hand) if cfg.rates.dithers else None,
        "alignment": {m: a.distance_mm for m, a in aligned.items()},
        "align_ms": {m: a.ms for m, a in aligned.items()},
        **_effort(samples.t, hooks.array("force")),
        "step_p99_us": res.step_stats()["p99_us"],
        "tracking_rms_mm": 1000.0 * res.tracking()["rms_m"],
    }
    row = [cycle, info["duration_s"], info["mean_nu"], info["max_nu"], info["deviation_max_mm"], dm,
           f"{info['k_lateral_min']:.0f}-{info['k_lateral_max']:.0f}", stops]
    arr = {
        "t": samples.t, "pos": samples.pos, "quat": samples.quat, "nu": samples.nu, "nu_c": samples.nu_c, "nu_h": samples.nu_h,
        "phase": samples.phase, "speed": np.linalg.norm(hooks.array("lin_vel"), axis=1), "force": samples.force,
        "ref_frame": tab.frame, "dp": diag["dp"], "d_var": diag["d_var"],  # the reference's R, what Eq. 13 took
        "stopped": diag["stopped_samples"], "suspended": diag["suspended"],
        "grid_nu_c": new_tab.nu_c, "grid_kdiag": new_tab.kdiag, "grid_sigma_diag": np.einsum("gii->gi", new_tab.sigma_path),
        "grid_sigma_nu": new_tab.sigma_nu, "grid_pos": new_tab.pos, "grid_u_path": normalised_path_length(new_tab.pos),
        **{f"kappa_{m}": a.kappa for m, a in aligned.items()},  # Fig. 4 of the report averages with these
    }
    if hooks.rows["gt_pos"]:
        arr["gt_pos"] = hooks.array("gt_pos")
    if hooks.rows["dither_env"]:
        arr["dither_env"] = hooks.array("dither_env")
        arr["dither_dir"] = hooks.array("dither_dir")
        arr["ref_pos"] = hooks.array("ref_pos")
        arr["measured_pos"] = hooks.array("pos")  # with the dither (pos, force: without)
        arr["measured_force"] = hooks.array("force")
    return new, row, info, arr


def _save_replay_skill(policy: Policy, profile: Profile, out: Path, ui: Any) -> str | None:
    """The learned motion as an hrc-skill (``learned-skill.json``, and under ``"replay"`` in the policy)."""
    from hrc_cli.io.skillfile import save_skill, skill_to_dict
    from hrc_cli.motion.dmp import DmpParams

    try:
        dmp = policy.replay_skill(DmpParams.from_profile(profile))
    except ValueError as exc:
        ui.warn(f"the learned motion could not be fitted as a skill for replay: {exc}")
        return None
    save_skill(out / "learned-skill.json", dmp)
    policy.replay = skill_to_dict(dmp)
    policy.save(out / "policy.json")
    return str(out / "learned-skill.json")


def _effort(t: np.ndarray, force: np.ndarray) -> dict[str, float]:
    """The person's interaction effort in one cycle from the measured force: mean |F| (N) and the
    impulse of its magnitude, the integral of |F| dt (N s, trapezoidal)."""
    f = np.linalg.norm(np.asarray(force, dtype=float).reshape(-1, 3), axis=1)
    if f.size < 2:
        return {"effort_mean_n": float("nan"), "effort_impulse_ns": float("nan")}
    impulse = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(np.asarray(t, dtype=float))))
    return {"effort_mean_n": float(f.mean()), "effort_impulse_ns": impulse}


def _count_runs(mask: np.ndarray) -> int:
    m = np.asarray(mask, dtype=bool).astype(int)
    return int(np.sum(np.diff(np.concatenate([[0], m])) == 1))


# --- final metrics ---------------------------------------------------------------------------------


def _segment_mean(u: np.ndarray, values: np.ndarray, seg: tuple[float, float]) -> float:
    sel = (u >= seg[0]) & (u <= seg[1])
    return float(np.mean(values[sel])) if np.any(sel) else float("nan")


def _final_metrics(world: World, policy: Policy, intended: np.ndarray | None,
                   per_cycle: list[dict[str, Any]]) -> dict[str, Any]:
    """The issue's Must-show numbers after the last cycle (deviation, stiffness ratio, speed profile)."""
    tab = policy.tables()
    u = normalised_path_length(tab.pos)
    lateral = tab.kdiag[:, 1:].mean(axis=1)
    seg = {name: _segment_mean(u, lateral, rng) for name, rng in SEGMENTS.items()}
    ratio = min(seg["start"], seg["end"]) / seg["middle"] if seg["middle"] > 0 else float("nan")
    out: dict[str, Any] = {
        "stiffness_lateral_n_per_m": seg,
        "stiffness_ratio_ends_to_middle": ratio,
        "stops_detected": int(sum(c["stops"] for c in per_cycle)),
        # seed 001 Fig. 4's distance measure per alignment method (mm), mean over the cycles; no ground truth
        "alignment": {m: float(np.mean([c["alignment"][m] for c in per_cycle])) if per_cycle else float("nan")
                      for m in ALIGNERS},
        "align_ms_p50": {m: float(np.median([c["align_ms"][m] for c in per_cycle])) if per_cycle else float("nan")
                         for m in ALIGNERS},
        # the hand stiffness (N/m) the last cycle's Eq. 13 took (variance_hand_estimate; null when fixed)
        "hand_stiffness": (per_cycle[-1].get("hand") or {}).get("stiffness_used") if per_cycle else None,
        "effort_mean_n": [c["effort_mean_n"] for c in per_cycle],
        "effort_impulse_ns": [c["effort_impulse_ns"] for c in per_cycle],
        "_u": u, "_nu_c": tab.nu_c, "_kdiag": tab.kdiag, "_nu_pref": np.full(u.size, np.nan),
    }
    if intended is not None:
        out["deviation_max_mm"] = 1000.0 * max_deviation(tab.pos, intended)
        out["deviation_mean_mm"] = 1000.0 * float(np.mean(point_to_polyline(tab.pos, intended)))
        out["distance_measure"] = distance_measure(tab.pos, intended)
    v_pref = world.preferred_speed(per_cycle[-1]["cycle"], u) if per_cycle else None
    if v_pref is not None:
        v_nom = np.linalg.norm(tab.dpos_du, axis=1) / policy.tau  # m/s at nu = 1
        nu_pref = v_pref / np.maximum(v_nom, 1e-9)
        mid = (u >= 0.1) & (u <= 0.9)
        rel = np.abs(tab.nu_c[mid] - nu_pref[mid]) / nu_pref[mid]
        out["speed_profile_error_max"] = float(rel.max())  # of nu_c, middle 80 % (nu_pref is 0/0 at the ends)
        out["speed_profile_error_mean"] = float(rel.mean())
        # over the whole path: the learned speed nu_c v_nom (m/s) against the preferred one, per peak speed
        whole = np.abs(tab.nu_c * v_nom - v_pref) / max(float(v_pref.max()), 1e-9)
        out["speed_error_whole_max"] = float(whole.max())
        out["speed_error_whole_mean"] = float(whole.mean())
        out["nu_c_max"] = float(tab.nu_c.max())
        out["_nu_pref"] = nu_pref
    return out


# --- terminal output -------------------------------------------------------------------------------


class _LiveTable:
    """A rich table on stderr that grows one row per cycle (silent with --json)."""

    def __init__(self, ui: Any) -> None:
        self.ui = ui
        self.rows: list[list[Any]] = []
        self._live: Any = None

    def _table(self) -> Any:
        from rich.table import Table

        t = Table(title="learning cycles", title_justify="left",
                  caption="dev: max distance learned-intended path; DM: distance measure",
                  caption_justify="left")
        for c in COLUMNS:
            t.add_column(c, justify="right")
        for r in self.rows:
            t.add_row(*(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r))
        return t

    def __enter__(self) -> _LiveTable:
        if not self.ui.quiet:
            from rich.live import Live

            self._live = Live(self._table(), console=self.ui.err, refresh_per_second=4, transient=False)
            self._live.__enter__()
        return self

    def add(self, row: list[Any]) -> None:
        self.rows.append(row)
        if self._live is not None:
            self._live.update(self._table())

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.__exit__(None, None, None)
            self.ui.err.print()
