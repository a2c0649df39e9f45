"""The ``level`` rule: the person's speed level from their push and pull pulses (seed 000 Sec. 3.3, Fig. 4).

Seed paper 000 reads the intention from the sign of the force impulse (Eq. 11,
:mod:`hrc_cli.intent.impulse`): ``v·df_H > 0`` accelerate, ``< 0`` decelerate, ``≈ 0`` constant. A
person who *expresses* a new speed with a push (Fig. 4: force and impulse along the motion) and then
relaxes as the robot complies makes a rising edge (Eq. 11: accelerate) followed by a falling one
(Eq. 11: decelerate, the opposite of what they meant) and a hold in between (constant). This rule
keeps the level (-1 / 0 / +1, the tau 1.3 / 1.0 / 0.7 trajectory) as a state and reads each pulse as
one or two steps of it:

* The force ``f = t·f_H`` and impulse ``df = t·df_H`` are taken along the path tangent ``t``
  (the Kalman filter's state, :class:`~hrc_cli.intent.kalman.WrenchKalman`), not along the
  velocity: a pull that slows the panel must not flip its own sign.
* **Onset.** A pulse begins when ``|df|`` exceeds the rate threshold with the force on the same
  side of its baseline ``F_b`` (a slow average of ``f`` between pulses, frozen during one):
  ``df > thr`` and ``f - F_b > max(onset_force, onset_share A)`` is a push (level + 1), the mirror
  image a pull (- 1).
  The threshold is ``max(min_rate, rate_sigmas x sigma)``, ``sigma`` the rate noise measured
  (a robust SD: 1.4826 x median |df - median|) over the first ``calibrate_s`` of motion outside pulses.
* **Relaxation is not the opposite intention.** After a push the force falls back with ``df < 0``;
  that is read as a pull only once the force is below the pre-pulse baseline by ``opposite_force``.
  A second pulse of the same sign counts once the first has relaxed below ``same_share`` of its
  peak and ``df`` rises again (the signal-dependent noise of a held push is not a new push).
* **Two steps.** The first pulse (the initiation push from rest, one step) sets the person's push
  per step ``A`` (its peak above the baseline); a pulse whose force passes ``two_step`` x ``A`` is
  two steps (-1 to +1 in one push). ``A`` follows each later pulse's peak per step (an average of
  those that reach half of it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hrc_cli.config import Settings, setting

ACCELERATE, CONSTANT, DECELERATE = 1, 0, -1


@dataclass(frozen=True)
class LevelRuleParams(Settings, table="intent.level"):
    """``[intent.level]``: the ``level`` rule (``[intent] rule = "level"``)."""

    min_rate: float = setting(12.0, unit="N/s", min=0.0, max=1e4, help="the rate threshold is never below this")
    rate_sigmas: float = setting(4.0, min=0.0, max=100.0, help="rate threshold in SDs of the rate noise measured in motion")
    calibrate_s: float = setting(1.0, unit="s", min=0.0, max=60.0, help="motion time over which the rate noise is measured")
    onset_force: float = setting(0.3, unit="N", min=0.0, max=100.0, help="a pulse's force must be this far past the baseline")
    onset_share: float = setting(0.15, min=0.0, max=1.0, help="... and this share of the person's push per step (once known)")
    start_force: float = setting(2.0, unit="N", min=0.0, max=100.0, help="the push that starts the motion must reach this")
    rest_s: float = setting(0.2, unit="s", min=0.0, max=60.0, help="rest time over which the rate noise is first measured")
    opposite_force: float = setting(1.0, unit="N", min=0.0, max=100.0,
                                    help="after a pulse, the opposite one needs the force this far past the pre-pulse baseline")
    opposite_share: float = setting(0.3, min=0.0, max=2.0, help="... and at least this share of the pulse's peak")
    same_share: float = setting(0.7, min=0.0, max=1.0,
                                help="a second pulse of the same sense counts once the force has relaxed below this share of the peak")
    baseline_s: float = setting(0.3, unit="s", above=0.0, max=10.0, help="time constant of the force baseline between pulses")
    two_step: float = setting(1.5, above=1.0, max=10.0, help="a pulse this many times the push per step is two steps")
    max_pulse_s: float = setting(1.5, unit="s", above=0.0, max=10.0, help="a pulse not relaxed after this long ends")


def robust_sd(values: list[float]) -> float:
    """1.4826 x the median absolute deviation (the SD of normal noise, robust to a few pulses)."""
    if not values:
        return math.nan
    s = sorted(values)
    med = s[len(s) // 2]
    dev = sorted(abs(v - med) for v in s)
    return 1.4826 * dev[len(dev) // 2]


class LevelRule:
    """What every rule that keeps the speed level as a state shares: the level, its one-step move, and
    :meth:`read` (the filtered wrench along the path, then :meth:`update`, which each rule defines)."""

    level: int
    started: bool
    _steps: int

    @property
    def code(self) -> int:
        return self.level

    def _step(self, sign: int) -> None:
        self.level = max(DECELERATE, min(ACCELERATE, self.level + sign))
        self._steps += 1

    def update(self, t: float, force: float, impulse: float, moving: bool) -> int:
        raise NotImplementedError

    def read(self, t: float, filtered: tuple[Any, Any], tangent: Any, moving: bool) -> tuple[int, float, float]:
        """One sample from the Kalman filter's ``(wrench, rate)`` (``ImpulseClassifier.filtered``), projected
        on the path ``tangent`` (a pull that slows the panel keeps its sign): ``(code, force, impulse)``.
        The loop (``hrc_cli.sessions.impulse``) and the offline replay (``classify_series``) both call this."""
        (x, d), u = filtered, tangent
        f = u[0] * x[0] + u[1] * x[1] + u[2] * x[2]
        df = u[0] * d[0] + u[1] * d[1] + u[2] * d[2]
        return self.update(t, f, df, moving), f, df


class PulseLevelRule(LevelRule):
    """Streaming: ``update(t, force, impulse, moving) -> intention code`` (see the module)."""

    def __init__(self, params: LevelRuleParams | None = None) -> None:
        self.p = params or LevelRuleParams()
        self.reset()

    def reset(self) -> None:
        self.level = CONSTANT
        self.started = False
        self.baseline = math.nan
        self.threshold = self.p.min_rate
        self.step_force = math.nan   # A: the person's push per step (N)
        self._calib: list[float] = []
        self._moving_t = 0.0
        self._rest: list[float] = []
        self._rest_t = 0.0
        self._t: float | None = None
        self._pulse = 0              # sign of the pulse in progress (0: none)
        self._pulse_t = 0.0
        self._pulse_base = 0.0
        self._peak = 0.0
        self._steps = 0
        self._rising = False

    def _begin(self, t: float, sign: int) -> None:
        self._pulse, self._pulse_t, self._pulse_base = sign, t, self.baseline
        self._peak, self._steps, self._rising = 0.0, 0, True
        self._step(sign)

    def _end(self, f: float) -> None:
        a = self.step_force
        if self._steps and self._peak > 0.0 and (not math.isfinite(a) or self._peak >= 0.5 * a * self._steps):
            per = self._peak / self._steps
            self.step_force = per if not math.isfinite(self.step_force) else 0.5 * (self.step_force + per)
        self._pulse = 0
        self.baseline = f

    def update(self, t: float, force: float, impulse: float, moving: bool) -> int:
        """One sample: time (s), ``force`` t·f_H (N), ``impulse`` t·df_H (N/s) along the path tangent,
        ``moving``: the robot is on its way (the level is reported once it is)."""
        p = self.p
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        if not math.isfinite(self.baseline):
            self.baseline = force
        if moving and not self.started:
            self.started = True
            self.level = max(self.level, ACCELERATE)  # Fig. 4 initiation: from rest the person accelerates
        if self._pulse == 0:
            # the baseline follows the force between pulses; the noise is measured in motion
            self.baseline += (force - self.baseline) * min(dt / p.baseline_s, 1.0)
            if not self.started and self._rest_t < p.rest_s:  # the person holds the handle at rest
                self._rest_t += dt
                self._rest.append(impulse)
                if self._rest_t >= p.rest_s:
                    self.threshold = max(p.min_rate, p.rate_sigmas * robust_sd(self._rest))
            if moving and self._moving_t < p.calibrate_s:  # ... then in motion, between pulses
                self._moving_t += dt
                self._calib.append(impulse)
                if self._moving_t >= p.calibrate_s:
                    self.threshold = max(self.threshold, p.rate_sigmas * robust_sd(self._calib))
            dev = force - self.baseline
            margin = max(p.onset_force, p.onset_share * self.step_force) if math.isfinite(self.step_force) else p.onset_force
            if not self.started:
                # at rest only the push that starts the motion counts (its peak is the push per step)
                if impulse > self.threshold and dev > p.start_force and self._rest_t >= p.rest_s:
                    self._begin(t, ACCELERATE)
            elif impulse > self.threshold and dev > margin:
                self._begin(t, ACCELERATE)
            elif impulse < -self.threshold and dev < -margin:
                self._begin(t, DECELERATE)
            return self.code if self.started else CONSTANT
        s = self._pulse
        dev = (force - self._pulse_base) * s   # how far past the pre-pulse baseline, in the pulse's sense
        if self._rising:
            self._peak = max(self._peak, dev)
            a = self.step_force
            if self._steps == 1 and math.isfinite(a) and dev > p.two_step * a:
                self._step(s)                  # a push (pull) of two steps
            if impulse * s < -0.5 * self.threshold:
                self._rising = False           # past the peak: relaxing
        elif impulse * s > self.threshold and dev < p.same_share * self._peak:
            self._end(force)                   # a new rise of the same sense, once relaxing: the next pulse
            self.baseline = self._pulse_base
            self._begin(t, s)
            return self.code if self.started else CONSTANT
        if -dev > max(p.opposite_force, p.opposite_share * self._peak) and impulse * s < -self.threshold:
            base = self._pulse_base
            self._end(force)                   # past the baseline the other way: the opposite pulse
            self.baseline = base
            self._begin(t, -s)
        elif ((not self._rising and dev < 0.5 * self._peak and abs(impulse) < 0.5 * self.threshold)
              or t - self._pulse_t > p.max_pulse_s):
            self._end(force)                   # relaxed and settled (or never relaxes): a new baseline
        return self.code if self.started else CONSTANT


def level_rule(params: Any) -> PulseLevelRule:
    """The ``level`` rule of an ``[intent]`` table (``ImpulseParams``): :data:`hrc_cli.intent.RULES`."""
    return PulseLevelRule(params.level)
