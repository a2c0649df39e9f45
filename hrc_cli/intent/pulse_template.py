"""The ``template`` rule: the speed level from pulses read against a model of the person's pulse (seed 000 Sec. 3.3, Fig. 4).

Like the ``level`` rule (:mod:`hrc_cli.intent.pulse_level`) it keeps the level (-1 / 0 / +1) as a
state and moves it one or two steps per push / pull pulse. It differs in how it sees overlapping
pulses: the force along the path is modelled as a baseline plus a sum of pulses of one
person-specific shape (issue 15: "a filter model fitted to their force")::

    f(t) ~ b + sum_k a_k phi(t - t_k),   a_k = s_k n_k A  (s_k = +-1, n_k = 1 or 2 steps)

with ``phi`` a rise - hold - minimum-jerk relaxation template (rise ``R``, hold ``H``, relaxation
``L``; the first pulse, the push from rest that starts the motion, calibrates ``A``, ``R`` and ``H``
and, where nothing overlaps it, ``L``).

* **Prediction.** A pulse that has been read is *closed*: its template continues into the future
  (held at ``a_k`` until its relaxation start ``t_r``, then ``a_k (1 - mj((t - t_r) / L))``). The sum of
  the closed pulses' predictions goes through a scalar copy of the force Kalman filter
  (:class:`~hrc_cli.intent.kalman.WrenchKalman`'s gains: the filter is linear, so this is exactly the
  filtered contribution of the model), and the rule works on the **residual**
  ``r = f - b - model`` and its rate ``dr = df - d model``.
* **Onset.** A new pulse begins when ``|dr|`` passes the rate threshold (``max(min_rate,
  rate_sigmas x`` the robust SD of the rate noise, at rest and then in motion, as the ``level`` rule)
  with ``r`` on the same side by ``max(onset_force, onset_share A)``. It is *open* while it rises and
  holds: its force is the residual.
* **Relaxation or opposite pulse.** When an open pulse's force falls ``relax_drop`` of its peak, its
  relaxation has begun if the template says the hold is over (``t - t_k >= hold_share (R + H)``):
  it is closed with its relaxation anchored there (``t_r = t - mj^-1(relax_drop) L``), and what the
  template predicts is never read as the opposite pulse. Earlier than that, the fall is an opposite
  pulse: the open one is closed as held until ``t_k + R + H``. A new rise while an open pulse holds is
  the next pulse of the same sense.
* **Two steps.** A pulse whose residual passes ``two_step`` x ``A`` is two steps.

Plain Python per sample (a few closed pulses are alive at once); nothing here allocates numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hrc_cli.config import Settings, setting
from hrc_cli.intent.kalman import KalmanParams, _Cov
from hrc_cli.intent.pulse_level import robust_sd

ACCELERATE, CONSTANT, DECELERATE = 1, 0, -1


@dataclass(frozen=True)
class TemplateRuleParams(Settings, table="intent.template"):
    """``[intent.template]``: the ``template`` rule (``[intent] rule = "template"``)."""

    min_rate: float = setting(12.0, unit="N/s", min=0.0, max=1e4, help="the rate threshold is never below this")
    rate_sigmas: float = setting(4.0, min=0.0, max=100.0, help="rate threshold in SDs of the residual rate noise")
    rest_s: float = setting(0.2, unit="s", min=0.0, max=60.0, help="rest time over which the rate noise is first measured")
    calibrate_s: float = setting(1.0, unit="s", min=0.0, max=60.0, help="motion time over which the residual rate noise is measured")
    start_force: float = setting(2.0, unit="N", min=0.0, max=100.0, help="the push that starts the motion must reach this")
    onset_force: float = setting(0.3, unit="N", min=0.0, max=100.0, help="a pulse's residual must be this far past zero")
    onset_share: float = setting(0.3, min=0.0, max=2.0, help="... and this share of the person's push per step A")
    two_step: float = setting(1.5, above=1.0, max=10.0, help="a pulse whose residual passes this many times A is two steps")
    relax_drop: float = setting(0.3, above=0.0, max=0.9, help="an open pulse relaxes (or is opposed) once it falls this share of its peak")
    hold_share: float = setting(0.4, min=0.0, max=2.0,
                                help="a fall earlier than this share of the template's rise + hold is an opposite pulse")
    rise_s: float = setting(0.2, unit="s", above=0.0, max=2.0, help="template rise time until the first pulse sets it (a choice)")
    hold_s: float = setting(0.2, unit="s", min=0.0, max=2.0, help="template hold until the first pulse sets it (a choice)")
    relax_s: float = setting(0.3, unit="s", above=0.0, max=2.0, help="template relaxation until the first pulse sets it (a choice)")
    learn: bool = setting(True, help="calibrate the template (A, rise, hold, relaxation) on the first pulse; false: keep the settings")
    baseline_s: float = setting(0.3, unit="s", above=0.0, max=10.0, help="time constant of the baseline (residual between pulses)")
    max_pulse_s: float = setting(1.5, unit="s", above=0.0, max=10.0, help="an open pulse not relaxed after this long is closed")


def min_jerk(u: float) -> float:
    """Minimum-jerk blend 0 -> 1 over ``u`` in [0, 1] (clamped)."""
    u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def min_jerk_inverse(y: float) -> float:
    """The ``u`` in [0, 1] with ``min_jerk(u) = y`` (bisection; called once per setting)."""
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if min_jerk(mid) < y else (lo, mid)
    return 0.5 * (lo + hi)


class _Closed:
    """A pulse already read: amplitude ``a`` (N, signed), held until ``t_r``, relaxed over ``relax``."""

    __slots__ = ("a", "relax", "t_r")

    def __init__(self, a: float, t_r: float, relax: float) -> None:
        self.a, self.t_r, self.relax = a, t_r, relax

    def value(self, t: float) -> float:
        if t <= self.t_r:
            return self.a
        return self.a * (1.0 - min_jerk((t - self.t_r) / self.relax))


class PulseTemplateRule:
    """Streaming: ``update(t, force, impulse, moving) -> intention code`` (see the module)."""

    def __init__(self, params: TemplateRuleParams | None = None, kalman: KalmanParams | None = None) -> None:
        self.p = params or TemplateRuleParams()
        k = kalman or KalmanParams()
        self._cov = _Cov(k.q_force, k.r_force, k.p0_force, k.p0_rate)
        self.reset()

    def reset(self) -> None:
        p = self.p
        self.level = CONSTANT
        self.started = False
        self.baseline = math.nan
        self.threshold = p.min_rate
        self.step_force = math.nan          # A (N)
        self.rise, self.hold, self.relax = p.rise_s, p.hold_s, p.relax_s
        self.lag = 0.0                      # onset detection after the pulse's start (s), from the first pulse
        self._cov.reset()
        self._mx = self._md = 0.0           # the model's filtered force and rate
        self._closed: list[_Closed] = []
        self._t: float | None = None
        self._rest: list[float] = []
        self._rest_t = 0.0
        self._calib: list[float] = []
        self._moving_t = 0.0
        self._open = 0                      # sign of the open pulse (0: none)
        self._o_t = 0.0
        self._peak = 0.0
        self._steps = 0
        self._rising = False
        self._trough = math.inf
        self._first: list[tuple[float, float]] | None = None   # (t, force) of the calibrating pulse
        self._learn_l: _Closed | None = None                   # the calibrating pulse, closed, until its relaxation is timed

    @property
    def code(self) -> int:
        return self.level

    def read(self, t: float, filtered: tuple[Any, Any], tangent: Any, moving: bool) -> tuple[int, float, float]:
        """As :meth:`PulseLevelRule.read <hrc_cli.intent.pulse_level.PulseLevelRule.read>`: the Kalman
        filter's ``(wrench, rate)`` projected on the path ``tangent``; ``(code, force, impulse)``."""
        (x, d), u = filtered, tangent
        f = u[0] * x[0] + u[1] * x[1] + u[2] * x[2]
        df = u[0] * d[0] + u[1] * d[1] + u[2] * d[2]
        return self.update(t, f, df, moving), f, df

    # --- pulses -----------------------------------------------------------------------------------

    def _step(self, sign: int) -> None:
        self.level = max(DECELERATE, min(ACCELERATE, self.level + sign))
        self._steps += 1

    def _begin(self, t: float, sign: int) -> None:
        self._open, self._o_t, self._peak, self._steps, self._rising = sign, t, 0.0, 0, True
        self._trough = math.inf
        self._learn_l = None
        self._step(sign)

    def _close(self, t_r: float, amplitude: float, value: float, rate: float) -> _Closed:
        """Close the open pulse: its template from now on (the model's filter state takes its force
        ``value`` and ``rate`` as filtered so far, so the residual carries on without a jump)."""
        c = _Closed(amplitude, t_r, self.relax)
        self._closed.append(c)
        self._mx += value
        self._md += rate
        if self._steps and self._peak > 0.0:
            per = self._peak / self._steps
            a = self.step_force
            if not math.isfinite(a):
                self.step_force = per
            elif per >= 0.5 * a:
                self.step_force = 0.5 * (a + per)
        self._open = 0
        return c

    def _calibrate(self, t_r: float) -> None:
        """The first pulse (one step from rest, nothing before it): rise from its 10-90 % crossings, hold
        from its anchored relaxation start; its relaxation is timed afterwards (:meth:`update`)."""
        pts, self._first = self._first, None
        if not pts or not self.p.learn:
            return
        peak = max(v for _, v in pts)
        lo = next((ti for ti, v in pts if v >= 0.1 * peak), None)
        hi = next((ti for ti, v in pts if v >= 0.9 * peak), None)
        if lo is None or hi is None or hi <= lo:
            return
        u = min_jerk_inverse(0.9) - min_jerk_inverse(0.1)
        self.rise = min(max((hi - lo) / u, 0.05), 1.0)
        t0 = lo - min_jerk_inverse(0.1) * self.rise
        self.hold = min(max(t_r - t0 - self.rise, 0.0), 1.0)
        self.lag = min(max(pts[0][0] - t0, 0.0), self.rise)

    # --- the stream -------------------------------------------------------------------------------

    def update(self, t: float, force: float, impulse: float, moving: bool) -> int:
        """One sample: time (s), ``force`` t·f_H (N), ``impulse`` t·df_H (N/s) along the path tangent,
        ``moving``: the robot is on its way (the level is reported once it is)."""
        p = self.p
        if self._t is None:
            dt = 0.0
            self.baseline = force
        else:
            dt = max(t - self._t, 0.0)
            # the closed pulses' prediction, through the Kalman filter's own gains
            raw, alive = 0.0, []
            for c in self._closed:
                if t < c.t_r + c.relax:
                    raw += c.value(t)
                    alive.append(c)
            self._closed = alive
            k0, k1 = self._cov.gains(dt)
            pred = self._mx + dt * self._md
            y = raw - pred
            self._mx = pred + k0 * y
            self._md += k1 * y
        self._t = t
        if moving and not self.started:
            self.started = True
            self.level = max(self.level, ACCELERATE)   # Fig. 4 initiation
        r = force - self.baseline - self._mx
        dr = impulse - self._md
        thr = self.threshold
        out = self.code if self.started else CONSTANT
        lc = self._learn_l
        if lc is not None:   # the calibrating pulse relaxing alone: its half-way crossing times L
            if (force - self.baseline) * (1.0 if lc.a > 0 else -1.0) < 0.5 * abs(lc.a):
                self.relax = lc.relax = min(max(2.0 * (t - lc.t_r), 0.05), 1.5)
                self._learn_l = None
            elif t > lc.t_r + 1.5:
                self._learn_l = None
        s = self._open
        if s == 0:
            if abs(dr) < thr:
                self.baseline += r * min(dt / p.baseline_s, 1.0)
            if not self.started and self._rest_t < p.rest_s:
                self._rest_t += dt
                self._rest.append(impulse)
                if self._rest_t >= p.rest_s:
                    self.threshold = max(p.min_rate, p.rate_sigmas * robust_sd(self._rest))
            if moving and self._moving_t < p.calibrate_s and not self._closed:  # the model quiet: noise alone
                self._moving_t += dt
                self._calib.append(dr)
                if self._moving_t >= p.calibrate_s:
                    self.threshold = max(self.threshold, p.rate_sigmas * robust_sd(self._calib))
            a = self.step_force
            margin = max(p.onset_force, p.onset_share * a) if math.isfinite(a) else p.onset_force
            if not self.started:
                if impulse > thr and force - self.baseline > p.start_force and self._rest_t >= p.rest_s:
                    self._begin(t, ACCELERATE)
                    self._first = []
            elif dr > thr and r > margin:
                self._begin(t, ACCELERATE)
            elif dr < -thr and r < -margin:
                self._begin(t, DECELERATE)
            return self.code if self.started else CONSTANT
        att, rate = r * s, dr * s      # the open pulse's force and rate, in its own sense
        if self._first is not None:
            self._first.append((t, att))
        a = self.step_force
        if att > self._peak:
            self._peak = att
        if self._rising:
            if self._steps == 1 and math.isfinite(a) and att > p.two_step * a:
                self._step(s)
            if rate < 0.0:
                self._rising = False
                self._trough = att
            return out if self.started else CONSTANT
        age = t - self._o_t
        if att < self._trough:
            self._trough = att
        a = self.step_force
        margin = max(p.onset_force, p.onset_share * a) if math.isfinite(a) else p.start_force
        if rate > thr and att > self._trough + margin and self._first is None:
            # a new rise while holding: the next pulse of the same sense; this one holds to its template's end
            self._close(max(self._o_t + self.rise + self.hold, t), s * att, s * att, 0.0)
            self._first = None
            self._begin(t, s)
        elif att < (1.0 - p.relax_drop) * self._peak and rate < -thr:
            # when the template's relaxation would have fallen this far, counted from the onset's detection
            due = self.rise + self.hold + min_jerk_inverse(p.relax_drop) * self.relax - self.lag
            if age >= p.hold_share * due or self._first is not None:
                # its relaxation, anchored on the data: the template's relaxation where it has fallen to att
                t_r = t - min_jerk_inverse(1.0 - att / self._peak) * self.relax
                calibrating = self._first is not None
                if calibrating:
                    self._calibrate(t_r)
                c = self._close(t_r, s * self._peak, s * att, s * rate)
                if calibrating and p.learn:
                    self._learn_l = c
            else:
                # too early for its relaxation: an opposite pulse; this one holds to its template's end
                self._close(self._o_t + self.rise + self.hold, s * self._peak, s * self._peak, 0.0)
                self._begin(t, -s)
        elif age > p.max_pulse_s:
            # never relaxes: not a pulse of the template; what is left of it joins the baseline
            self._first = None
            self._close(t, 0.0, 0.0, 0.0)
            self.baseline += s * att
        return self.code if self.started else CONSTANT
