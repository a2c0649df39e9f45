"""Operator intention from force, force impulse and TCP speed (seed paper 000, Section 3.3, Eq. 11, Fig. 4).

A streaming classifier, ``update(sample) -> Intention``, usable inside the control loop and offline on
a recording (:func:`classify_series`, :func:`classify_recording`).

Eq. 11 (with ``v`` the TCP velocity, ``f_H`` the operator force, ``df_H`` its derivative, the impulse)::

    v·df_H >  +eps  and v·f_H > 0   -> accelerate  (+1)
    v·df_H >  +eps  and v·f_H <= 0  -> decelerate  (-1)
    v·df_H <  -eps                  -> decelerate  (-1)
    |v·df_H| <= eps                 -> constant     (0)

Choices where the paper is silent (also in docs/intent-impulse.md):

* The products are taken with the **unit** velocity ``v/|v|``, so the thresholds are a force rate
  (``impulse_threshold``, N/s) and a force (``force_threshold``, N) independent of speed. Below
  ``direction_speed`` the direction of motion is undefined; the classifier then projects on the
  caller's ``direction`` (the path tangent at the current progress, which the stitcher knows) or,
  offline, on the last direction of motion, or before any motion on the direction of the filtered
  force itself.
* Phases of Fig. 4: ``standstill`` (speed below ``stop_speed``; intention 0 unless the operator
  pushes: a force above ``start_force`` that is still rising starts the motion) → ``initiation``
  (Eq. 11, expected +1) until the speed passes ``operation_speed`` (paper: 0.25 m/s) →
  ``operation`` (Eq. 11) → ``termination`` once the speed falls below ``operation_speed`` again
  (Eq. 11, expected −1) → ``standstill`` once speed, force and impulse are below ``stop_speed``,
  ``start_force`` and ``impulse_threshold`` (the paper: "when the robot's end-movement speed and applied force are below a
  threshold, the system defines this period as either the start or end stage").
* A new intention is reported only after Eq. 11 has given it for ``hold_s`` without interruption
  (debouncing against sensor noise); the delay this adds is part of the measured detection delay.
* Non-finite or saturated samples (any force axis beyond ``saturation_force`` or torque axis beyond
  ``saturation_torque``) are rejected and counted; the filter does not see them and the last
  intention is held with ``valid=False``.
* A missing channel (a wrench that is not six values, a velocity that is not three) fails on the
  first sample with :class:`~hrc_cli.errors.DeviceError`; offline, a recording without the wrench or
  twist topic fails with :class:`~hrc_cli.errors.InputError` before anything is classified.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hrc_cli.config import Section, Settings, setting
from hrc_cli.errors import DeviceError, InputError
from hrc_cli.intent import RULES
from hrc_cli.intent.kalman import KalmanParams, WrenchKalman
from hrc_cli.intent.pulse_level import ACCELERATE, CONSTANT, DECELERATE, LevelRule, LevelRuleParams
from hrc_cli.intent.pulse_template import TemplateRuleParams

NAMES = {ACCELERATE: "accelerate", CONSTANT: "constant", DECELERATE: "decelerate"}
PHASES = ("standstill", "initiation", "operation", "termination")
PHASE_CODE = {name: i for i, name in enumerate(PHASES)}


def eq11(v_df: float, v_f: float, impulse_threshold: float, force_threshold: float = 0.0) -> int:
    """Eq. 11: intention code from ``v·df_H`` (N/s) and ``v·f_H`` (N) against the thresholds."""
    if v_df > impulse_threshold:
        return ACCELERATE if v_f > force_threshold else DECELERATE
    if v_df < -impulse_threshold:
        return DECELERATE
    return CONSTANT


@dataclass(frozen=True)
class ImpulseParams(Settings, table="intent"):
    """``[intent]`` thresholds of the classifier (SI units) and the ``[intent.kalman]`` noise parameters."""

    rule: str = setting("template", choices=RULES.names(),
                        help="paper: Eq. 11 as written; level: the speed level from push / pull pulses "
                             "(hrc_cli.intent.pulse_level); template: the same, read against a template of "
                             "the person's pulse (hrc_cli.intent.pulse_template)")
    operation_speed: float = setting(0.25, unit="m/s", min=0.0, help="initiation ends when the TCP speed passes this (paper)")
    stop_speed: float = setting(0.005, unit="m/s", min=0.0, help="below this the arm is standing still")
    direction_speed: float = setting(0.01, unit="m/s", min=0.0, help="below this v/|v| is replaced by the path tangent")
    start_force: float = setting(2.0, unit="N", min=0.0, help="a push above this (and rising) starts the motion")
    impulse_threshold: float = setting(6.0, unit="N/s", min=0.0, help="|v̂·df_H| above this is an impulse (Eq. 11)")
    force_threshold: float = setting(0.0, unit="N", help="v̂·f_H above this counts as force along the motion (Eq. 11)")
    hold_s: float = setting(0.01, unit="s", min=0.0, max=1.0, help="a new intention must persist this long before it is reported")
    saturation_force: float = setting(290.0, unit="N", min=1e-6, help="|F_i| at or above this is a saturated sample (FT 300: ±300 N)")
    saturation_torque: float = setting(29.0, unit="N·m", min=1e-6, help="|T_i| at or above this is saturated (FT 300: ±30 N·m)")
    force_sign: float = setting(1.0, help="+1: the sensor reads the force the operator applies; -1: its reaction")
    kalman: KalmanParams = setting(kind="table", factory=KalmanParams, help="[intent.kalman]")
    level: LevelRuleParams = setting(kind="table", factory=LevelRuleParams, help="[intent.level]")
    template: TemplateRuleParams = setting(kind="table", factory=TemplateRuleParams, help="[intent.template]")

    def check(self, section: Section) -> None:
        if self.force_sign not in (1.0, -1.0):
            raise section.error("force_sign", f"must be 1 or -1, got {self.force_sign}")
        if self.stop_speed > self.operation_speed:
            raise section.error("stop_speed", f"must be <= operation_speed ({self.operation_speed})")


@dataclass(frozen=True, slots=True)
class Intention:
    """One estimate: code (+1/0/−1), phase name, and the quantities Eq. 11 used (N, N/s, m/s)."""

    code: int
    phase: str
    valid: bool
    force: float      # v̂·f_H, N
    impulse: float    # v̂·df_H, N/s
    speed: float      # |v|, m/s
    raw: int          # Eq. 11 before debouncing

    @property
    def name(self) -> str:
        return NAMES[self.code]


class ImpulseClassifier:
    """Streaming intention estimator. ``update(sample)`` takes anything with ``t`` (s), ``lin_vel``
    (3, m/s) and ``wrench`` (6, N and N·m) — e.g. :class:`~hrc_cli.drivers.base.ArmState`."""

    def __init__(self, params: ImpulseParams | None = None) -> None:
        self.params = params or ImpulseParams()
        self.kf = WrenchKalman(self.params.kalman)
        self.reset()

    def reset(self) -> None:
        self.kf.reset()
        self.samples = 0
        self.rejected_nan = 0
        self.rejected_saturated = 0
        self.phase = "standstill"
        self.code = CONSTANT
        self._cand = CONSTANT
        self._cand_t = 0.0
        self._checked = False
        self._last: Intention | None = None
        self._dir: tuple[float, float, float] | None = None
        #: the Kalman filter's last (force, force rate) state (wrench and its rate, 6 each)
        self.filtered: tuple[Any, Any] = ((0.0,) * 6, (0.0,) * 6)

    @property
    def rejected(self) -> int:
        return self.rejected_nan + self.rejected_saturated

    def counters(self) -> dict[str, int]:
        return {"samples": self.samples, "rejected": self.rejected, "rejected_nan": self.rejected_nan,
                "rejected_saturated": self.rejected_saturated}

    @staticmethod
    def check_channels(wrench: Any, lin_vel: Any) -> None:
        """Fail with a clear DeviceError unless the sample has 6 wrench and 3 velocity channels."""
        n_w = _length(wrench)
        if n_w != 6:
            got = "no wrench" if n_w is None else f"{n_w} wrench values"
            raise DeviceError(f"missing F/T channel: got {got}, need Fx Fy Fz Tx Ty Tz",
                              hint="check the F/T sensor (--ft) and its connection")
        n_v = _length(lin_vel)
        if n_v != 3:
            got = "no TCP velocity" if n_v is None else f"{n_v} velocity values"
            raise DeviceError(f"missing TCP velocity channel: got {got}, need vx vy vz")

    def update(self, sample: Any, direction: Any = None) -> Intention:
        """Classify one sample; ``direction`` (unit 3-vector, optional) is the path tangent used while
        the arm is too slow for v/|v| to mean anything."""
        p = self.params
        w, v = sample.wrench, sample.lin_vel
        if not self._checked:
            self.check_channels(w, v)
            self._checked = True
        self.samples += 1
        t = float(sample.t)
        w0, w1, w2, w3, w4, w5 = (float(x) for x in w)
        v0, v1, v2 = (float(x) for x in v)
        if not math.isfinite(w0 + w1 + w2 + w3 + w4 + w5 + v0 + v1 + v2 + t):
            self.rejected_nan += 1
            return self._held()
        fs, ts = p.saturation_force, p.saturation_torque
        if abs(w0) >= fs or abs(w1) >= fs or abs(w2) >= fs or abs(w3) >= ts or abs(w4) >= ts or abs(w5) >= ts:
            self.rejected_saturated += 1
            return self._held()
        s = p.force_sign
        x, d = self.filtered = self.kf.update(t, (s * w0, s * w1, s * w2, s * w3, s * w4, s * w5))
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if speed > p.direction_speed:
            u0, u1, u2 = v0 / speed, v1 / speed, v2 / speed
            self._dir = (u0, u1, u2)
        elif direction is not None and (direction[0] or direction[1] or direction[2]):
            u0, u1, u2 = (float(c) for c in direction)
        elif self._dir is not None:
            u0, u1, u2 = self._dir
        else:
            fn = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
            u0, u1, u2 = (x[0] / fn, x[1] / fn, x[2] / fn) if fn > 1e-9 else (0.0, 0.0, 0.0)
        f_par = u0 * x[0] + u1 * x[1] + u2 * x[2]
        df_par = u0 * d[0] + u1 * d[1] + u2 * d[2]
        raw = eq11(df_par, f_par, p.impulse_threshold, p.force_threshold)
        phase = self.phase
        if phase == "standstill":
            if speed > p.stop_speed or (f_par > p.start_force and raw == ACCELERATE):
                phase = "initiation"
            else:
                raw = CONSTANT  # standing still and not pushed: no intention to move
        if phase == "initiation" and speed > p.operation_speed:
            phase = "operation"
        elif phase == "operation" and speed < p.operation_speed:
            phase = "termination"
        elif phase == "termination":
            if speed > p.operation_speed:
                phase = "operation"
            elif speed < p.stop_speed and abs(f_par) < p.start_force and abs(df_par) < p.impulse_threshold:
                phase = "standstill"
        self.phase = phase
        # debounce: report a new code once Eq. 11 has held it for hold_s
        if raw == self.code:
            self._cand = raw
        elif raw != self._cand:
            self._cand, self._cand_t = raw, t
        if raw != self.code and t - self._cand_t >= p.hold_s - 1e-9:
            self.code = raw
        out = Intention(self.code, phase, True, f_par, df_par, speed, raw)
        self._last = out
        return out

    def _held(self) -> Intention:
        last = self._last
        if last is None:
            return Intention(self.code, self.phase, False, math.nan, math.nan, math.nan, CONSTANT)
        return Intention(last.code, last.phase, False, last.force, last.impulse, last.speed, last.raw)


def _length(x: Any) -> int | None:
    if x is None:
        return None
    try:
        return len(x)
    except TypeError:
        return None


@dataclass(frozen=True)
class _Row:
    t: float
    wrench: Any
    lin_vel: Any


def classify_series(
    t: np.ndarray, wrench: np.ndarray, lin_vel: np.ndarray, params: ImpulseParams | None = None,
    direction: np.ndarray | None = None,
) -> dict[str, np.ndarray | dict[str, int]]:
    """Offline: run the streaming classifier over arrays (N,), (N, 6), (N, 3).

    ``direction`` (N, 3), optional: the path tangent per sample (used while the arm is slow). With
    ``params.rule`` ``"level"`` or ``"template"`` and a tangent, the intention is that rule's
    (:func:`make_level_rule`, on the force and impulse along the tangent, as in the loop); otherwise
    Eq. 11's.

    Returns arrays ``t, intention, raw, phase`` (index into :data:`PHASES`), ``valid``, ``force``,
    ``impulse``, ``speed`` and the ``counters`` dict.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    w = np.asarray(wrench, dtype=float)
    v = np.asarray(lin_vel, dtype=float)
    if w.ndim != 2 or w.shape[1] != 6:
        raise InputError(f"missing F/T channel: wrench has shape {w.shape}, need (N, 6)")
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"missing TCP velocity channel: twist has shape {v.shape}, need (N, 3)")
    if not (w.shape[0] == v.shape[0] == t.size):
        raise InputError("wrench, velocity and time have different lengths")
    clf = ImpulseClassifier(params)
    n = t.size
    code = np.zeros(n, dtype=np.int8)
    raw = np.zeros(n, dtype=np.int8)
    phase = np.zeros(n, dtype=np.int8)
    valid = np.zeros(n, dtype=bool)
    force = np.full(n, np.nan)
    impulse = np.full(n, np.nan)
    speed = np.full(n, np.nan)
    wl, vl, tl = w.tolist(), v.tolist(), t.tolist()
    dl = np.asarray(direction, float).reshape(n, 3).tolist() if direction is not None else [None] * n
    level = make_level_rule(clf.params) if direction is not None else None
    moving = False
    for i in range(n):
        e = clf.update(_Row(tl[i], wl[i], vl[i]), direction=dl[i])
        code[i], raw[i], phase[i], valid[i] = e.code, e.raw, PHASE_CODE[e.phase], e.valid
        force[i], impulse[i], speed[i] = e.force, e.impulse, e.speed
        if level is not None:  # the loop's level rule, along the path tangent (hrc_cli.sessions.impulse)
            code[i], force[i], impulse[i] = level.read(tl[i], clf.filtered, dl[i], moving)
            moving = moving or level.level == ACCELERATE
    return {"t": t, "intention": code, "raw": raw, "phase": phase, "valid": valid, "force": force,
            "impulse": impulse, "speed": speed, "counters": clf.counters()}


def make_level_rule(params: ImpulseParams) -> LevelRule | None:
    """``params.rule``'s rule (:data:`hrc_cli.intent.RULES`), which turns the force and impulse along
    the path into the level; None: Eq. 11 itself (``paper``)."""
    rule: LevelRule | None = RULES.get(params.rule)(params)
    return rule


def _resample(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_dst, t_src, values[:, j]) for j in range(values.shape[1])], axis=1)


def classify_recording(recording: Any, params: ImpulseParams | None = None,
                       wrench_topic: str = "/tcp/wrench", twist_topic: str = "/tcp/twist",
                       reference_topic: str = "/reference/pose") -> dict[str, Any]:
    """Offline: infer the intention timeline of a recording (``hrc_cli.io.recording.Recording``).

    Uses the wrench topic's time base; the TCP velocity is interpolated onto it; where the recording
    has a reference path, its tangent stands in for v/|v| at low speed (as in the loop). Fails before
    classifying anything if the wrench or twist topic is missing.
    """
    streams = getattr(recording, "streams", None) or {}
    for topic, what in ((wrench_topic, "F/T"), (twist_topic, "TCP velocity")):
        if topic not in streams:
            raise InputError(f"missing {what} channel: the recording has no {topic} topic",
                             hint=f"topics: {', '.join(sorted(streams)) or 'none'}")
    ws, vs = streams[wrench_topic], streams[twist_topic]
    t = np.asarray(_field(ws, "t"), dtype=float)
    wrench = np.column_stack([np.asarray(_field(ws, "force"), float).reshape(-1, 3),
                              np.asarray(_field(ws, "torque"), float).reshape(-1, 3)])
    tv = np.asarray(_field(vs, "t"), dtype=float)
    lin = np.asarray(_field(vs, "lin", "linear"), dtype=float).reshape(-1, 3)
    if t.size == 0 or tv.size == 0:
        raise InputError(f"the recording's {wrench_topic} or {twist_topic} topic is empty")
    vel = _resample(tv, lin, t) if (tv.size != t.size or not np.allclose(tv, t)) else lin
    direction = None
    if reference_topic in streams and len(streams[reference_topic].t) > 1:
        ref = streams[reference_topic]
        direction = path_tangents(_resample(np.asarray(ref.t, float), np.asarray(ref.pos, float).reshape(-1, 3), t))
    return classify_series(t, wrench, vel, params, direction=direction)


def path_tangents(pos: np.ndarray, lookahead: float = 0.001) -> np.ndarray:
    """Unit direction from each point of a path (N, 3) to the first one ``lookahead`` m further on
    (from the one that far back near the end); zero where the path does not move."""
    pos = np.asarray(pos, float)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    n = len(pos)
    ahead = np.minimum(np.searchsorted(arc, arc + lookahead), n - 1)
    back = np.maximum(np.searchsorted(arc, arc - lookahead) - 1, 0)
    d = pos[ahead] - pos
    short = np.linalg.norm(d, axis=1) < 0.5 * lookahead
    d[short] = (pos - pos[back])[short]
    norm = np.linalg.norm(d, axis=1)
    out = np.zeros_like(d)
    ok = norm > 1e-12
    out[ok] = d[ok] / norm[ok, None]
    return out


def _field(stream: Any, *names: str) -> Any:
    for name in names:
        if isinstance(stream, dict) and name in stream:
            return stream[name]
        if hasattr(stream, name):
            return getattr(stream, name)
    raise InputError(f"recording stream lacks field {names[0]!r}")
