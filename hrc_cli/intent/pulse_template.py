"""The ``template`` rule: the speed level from pulses read against a model of the person's pulse (seed 000 Sec. 3.3, Fig. 4).

Like the ``level`` rule (:mod:`hrc_cli.intent.pulse_level`) it keeps the level (-1 / 0 / +1) as a
state and moves it one or two steps per push / pull pulse. It differs in how it sees overlapping
pulses: the force along the path is modelled as a baseline plus a sum of pulses of one
person-specific shape (issue 15: "a filter model fitted to their force")::

    f(t) ~ b + sum_k a_k phi_k(t),   a_k = s_k n_k A  (s_k = +-1, n_k = 1 or 2 steps)

``phi`` rises, holds, then relaxes by minimum jerk, ``1 - mj(u)`` with the relaxation's progress
``u`` advancing at ``1 / L``. The first pulse (the push from rest that starts the motion, one step,
nothing before it) calibrates ``A`` (its held force), the steepest rate of a one-step rise, the rise
``R`` and the hold ``H``; ``L`` is timed on the middle of each fall that relaxes alone (the first
such fall sets it, later ones within -30 / +50 % of it refine it: a fall that another pulse steepens
is shorter). ``A`` and the one-step rate follow later pulses within +-40 % of them.

* **One active pulse, the others predicted.** The newest pulse is *active*: its force is the
  **residual** ``r = f - b - model``, ``model`` the sum of the older pulses' templates continued into
  the future (their relaxation included), passed through a scalar copy of the force Kalman filter
  (:class:`~hrc_cli.intent.kalman.WrenchKalman`'s gains; the filter is linear, so this is the
  filtered contribution of the model); its rate is ``dr = df - d model``.
* **Onset.** With no active pulse, one begins when ``|dr|`` passes the rate threshold (``max(min_rate,
  rate_sigmas x`` the robust SD of the rate noise at rest and then in motion, as the ``level`` rule)
  with ``r`` on the same side, by ``max(onset_force, onset_share A)`` past where it stood before its
  rate rose (a slow coupling offset is not a pulse), or by half that when the rate passes ``steep``
  x the one-step rise's steepest (a fast push is read early). The first pulse calibrates
  however the motion began (the loop may start it on the classifier's own phase).
* **What a relaxation can explain is never the opposite pulse.** Once the active pulse falls
  ``relax_drop`` below its held force it relaxes: its progress ``u`` follows the data
  (``u = mj^-1(1 - r / a)``, never backwards). A monotone fall towards the baseline at no more than
  ``fast`` x the template's rate ``a mj'(u) / L`` (``a`` at least its steps x ``A``: the coupling
  force may hide part of a pulse) is its relaxation; once relaxed, the filter's state of it passes to
  the model (the filter's overshoot is not a new pulse). An opposite pulse is read when the data
  leaves what the relaxation can explain: the force passes the baseline by the onset margin while
  still falling past the rate threshold, or falls faster than the template allows (then the active pulse is frozen where its fall was last
  explained, its template continues from there, and the opposite pulse is the new active one). A new
  rise by the onset margin while holding or relaxing is the next pulse of the same sense.
* **Two steps.** A pulse whose residual *rate* passes ``two_step`` x the one-step rise's steepest
  while it rises is two steps: a two-step change pushes twice as hard over the same rise, and the
  hand's coupling force, which adds to a pulse's size, hardly adds to its rate.

Plain Python per sample (a few pulses are alive at once); nothing here allocates numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hrc_cli.config import Settings, setting
from hrc_cli.intent.kalman import KalmanParams, SharedCovariance
from hrc_cli.intent.pulse_level import ACCELERATE, CONSTANT, DECELERATE, LevelRule, robust_sd

RISING, HOLDING, RELAXING = 0, 1, 2


@dataclass(frozen=True)
class TemplateRuleParams(Settings, table="intent.template"):
    """``[intent.template]``: the ``template`` rule (``[intent] rule = "template"``)."""

    min_rate: float = setting(12.0, unit="N/s", min=0.0, max=1e4, help="the rate threshold is never below this")
    rate_sigmas: float = setting(4.0, min=0.0, max=100.0, help="rate threshold in SDs of the rate noise")
    rest_s: float = setting(0.2, unit="s", min=0.0, max=60.0, help="rest time over which the rate noise is first measured")
    calibrate_s: float = setting(1.0, unit="s", min=0.0, max=60.0,
                                 help="motion time (no pulse alive) over which the residual rate noise is measured")
    quiet_s: float = setting(0.15, unit="s", min=0.0, max=10.0,
                             help="the rate noise in motion is measured this long after the last pulse has ended")
    start_force: float = setting(2.0, unit="N", min=0.0, max=100.0, help="the push that starts the motion must reach this")
    onset_force: float = setting(0.3, unit="N", min=0.0, max=100.0, help="a pulse's residual must be this far past zero")
    onset_share: float = setting(0.5, min=0.0, max=2.0, help="... and this share of the person's push per step A")
    steep: float = setting(0.7, min=0.0, max=10.0,
                           help="a rise this steep (share of a one-step rise's steepest rate) needs half the onset margin")
    two_step: float = setting(1.5, above=1.0, max=10.0,
                              help="a pulse whose residual rate passes this many times a one-step rise's steepest is two steps")
    relax_drop: float = setting(0.15, above=0.0, max=0.9, help="an active pulse relaxes once it falls this share below its held force")
    fast: float = setting(1.5, above=1.0, max=10.0,
                          help="a fall faster than this many times the template's relaxation is an opposite pulse")
    rise_s: float = setting(0.2, unit="s", above=0.0, max=2.0, help="template rise time until the first pulse sets it (a choice)")
    hold_s: float = setting(0.2, unit="s", min=0.0, max=2.0, help="template hold until the first pulse sets it (a choice)")
    relax_s: float = setting(0.3, unit="s", above=0.0, max=2.0, help="template relaxation until the first pulse sets it (a choice)")
    learn: bool = setting(True, help="calibrate the template (A, rise, hold, relaxation) on the first pulse; false: keep the settings")
    baseline_s: float = setting(0.3, unit="s", above=0.0, max=10.0, help="time constant of the baseline (residual between pulses)")
    max_pulse_s: float = setting(1.5, unit="s", above=0.0, max=10.0, help="an active pulse not relaxed after this long joins the baseline")


def min_jerk(u: float) -> float:
    """Minimum-jerk blend 0 -> 1 over ``u`` in [0, 1] (clamped)."""
    u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def min_jerk_rate(u: float) -> float:
    """d min_jerk / du (0 outside [0, 1]; 1.875 at the middle)."""
    if u <= 0.0 or u >= 1.0:
        return 0.0
    v = u * (1.0 - u)
    return 30.0 * v * v


def _inverse_table(n: int = 200) -> list[float]:
    out = []
    for i in range(n + 1):
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if min_jerk(mid) < i / n else (lo, mid)
        out.append(0.5 * (lo + hi))
    return out


_INV = _inverse_table()


def min_jerk_inverse(y: float) -> float:
    """The ``u`` in [0, 1] with ``min_jerk(u) = y`` (a table, linear in between)."""
    n = len(_INV) - 1
    f = (0.0 if y < 0.0 else 1.0 if y > 1.0 else y) * n
    i = min(int(f), n - 1)
    return _INV[i] + (f - i) * (_INV[i + 1] - _INV[i])


class _Frozen:
    """A pulse no longer active: held at ``a`` (N, signed) until ``t_r``, then relaxed from progress
    ``u0`` at ``1 / relax``."""

    __slots__ = ("a", "relax", "t_r", "u0")

    def __init__(self, a: float, t_r: float, u0: float, relax: float) -> None:
        self.a, self.t_r, self.u0, self.relax = a, t_r, u0, relax

    def progress(self, t: float) -> float:
        return self.u0 if t <= self.t_r else self.u0 + (t - self.t_r) / self.relax

    def value_rate(self, t: float) -> tuple[float, float]:
        u = self.progress(t)
        if t <= self.t_r:
            return self.a * (1.0 - min_jerk(u)), 0.0
        return self.a * (1.0 - min_jerk(u)), -self.a * min_jerk_rate(u) / self.relax


class PulseTemplateRule(LevelRule):
    """Streaming: ``update(t, force, impulse, moving) -> intention code`` (see the module)."""

    def __init__(self, params: TemplateRuleParams | None = None, kalman: KalmanParams | None = None) -> None:
        self.p = params or TemplateRuleParams()
        k = kalman or KalmanParams()
        self._cov = SharedCovariance(k.q_force, k.r_force, k.p0_force, k.p0_rate)
        self.reset()

    def reset(self) -> None:
        p = self.p
        self.level = CONSTANT
        self.started = False
        self.baseline = math.nan
        self.threshold = p.min_rate
        self.step_force = math.nan          # A (N)
        self.step_rate = math.nan           # the steepest rate of a one-step rise (N/s)
        self.rise, self.hold, self.relax = p.rise_s, p.hold_s, p.relax_s
        self.lag = 0.0                      # onset detection after the pulse's start (s), from the first pulse
        self._cov.reset()
        self._mx = self._md = 0.0           # the model's filtered force and rate
        self._frozen: list[_Frozen] = []
        self._t: float | None = None
        self._rest: list[float] = []
        self._rest_t = 0.0
        self._calib: list[float] = []
        self._moving_t = 0.0
        self._s = 0                         # sign of the active pulse (0: none)
        self._first: list[tuple[float, float]] | None = None   # (t, force) of the calibrating pulse
        self._pulses = 0
        self._busy_t = -math.inf            # the last time a pulse was alive
        self._clean = 0                     # clean relaxations that timed L
        self._r_ref = 0.0

    # --- the active pulse -------------------------------------------------------------------------

    def _begin(self, t: float, sign: int) -> None:
        self._s, self._t0, self._phase, self._steps = sign, t, RISING, 0
        self._peak = self._held = self._rate_peak = 0.0
        self._trough = math.inf
        self._u, self._u_ok, self._t_ok = 0.0, 0.0, t
        if self._pulses == 0:
            self._first = []                # the first pulse calibrates the template (however the motion began)
        self._pulses += 1
        self._step(sign)

    def _freeze(self, t: float, u0: float, t_r: float, filtered: tuple[float, float] | None = None) -> None:
        """The active pulse stops following the data: its template from progress ``u0`` at ``t_r`` on.
        The model's filter takes its force and rate now: ``filtered`` (what the filter made of it so far,
        so its lag and overshoot stay in the model) or else the template's."""
        a = self._s * self._held
        self._learn()
        fz = _Frozen(a, t_r, u0, self.relax)
        if u0 < 1.0:
            self._frozen.append(fz)
        v, dv = fz.value_rate(t) if filtered is None else filtered
        self._mx += v
        self._md += dv
        n = max(self._steps, 1)
        per, per_rate = self._held / n, self._rate_peak / n
        if math.isfinite(self.step_force) and 0.6 * self.step_force < per < 1.4 * self.step_force:
            self.step_force += 0.2 * (per - self.step_force)
        if math.isfinite(self.step_rate) and 0.6 * self.step_rate < per_rate < 1.4 * self.step_rate:
            self.step_rate += 0.2 * (per_rate - self.step_rate)
        self._s = 0

    def _learn(self) -> None:
        """The first pulse: ``A`` its held force, ``R`` from its 10-90 % rise, ``H`` to its relaxation's
        start, ``L`` from the progress its relaxation made (when it got far enough alone)."""
        pts, self._first = self._first, None
        if pts is None:
            return
        if not math.isfinite(self.step_force):
            self.step_force, self.step_rate = self._held, self._rate_peak
        if not self.p.learn or not pts:
            return
        peak = self._peak
        lo = next((ti for ti, v in pts if v >= 0.1 * peak), None)
        hi = next((ti for ti, v in pts if v >= 0.9 * peak), None)
        if lo is not None and hi is not None and hi > lo:
            self.rise = min(max((hi - lo) / (min_jerk_inverse(0.9) - min_jerk_inverse(0.1)), 0.05), 1.0)
            t0 = lo - min_jerk_inverse(0.1) * self.rise
            self.lag = min(max(pts[0][0] - t0, 0.0), self.rise)
        else:
            t0 = pts[0][0] - self.lag
        if self._phase == RELAXING:
            self.hold = min(max(self._t_in - self._u_in * self.relax - t0 - self.rise, 0.0), 1.0)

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
            raw, alive = 0.0, []
            for fz in self._frozen:   # the older pulses' templates, through the Kalman filter's own gains
                if fz.progress(t) < 1.0:
                    raw += fz.value_rate(t)[0]
                    alive.append(fz)
            self._frozen = alive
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
        a_step = self.step_force
        margin = max(p.onset_force, p.onset_share * a_step) if math.isfinite(a_step) else p.start_force
        steep = max(p.steep * self.step_rate, thr) if math.isfinite(self.step_rate) else math.inf
        s = self._s
        if s:
            self._busy_t = t
        else:
            if abs(dr) < thr:
                self.baseline += r * min(dt / p.baseline_s, 1.0)
            if not self.started and self._rest_t < p.rest_s:
                self._rest_t += dt
                self._rest.append(impulse)
                if self._rest_t >= p.rest_s:
                    self.threshold = max(p.min_rate, p.rate_sigmas * robust_sd(self._rest))
            if self._frozen:
                self._busy_t = t
            if moving and self._moving_t < p.calibrate_s and t - self._busy_t > p.quiet_s:  # nothing alive: noise alone
                self._moving_t += dt
                self._calib.append(dr)
                if self._moving_t >= p.calibrate_s:
                    self.threshold = max(self.threshold, p.rate_sigmas * robust_sd(self._calib))
            if not self.started:
                if impulse > thr and force - self.baseline > p.start_force and self._rest_t >= p.rest_s:
                    self._begin(t, ACCELERATE)
            elif dr > thr and (r - self._r_ref > margin or (dr > steep and r - self._r_ref > 0.5 * margin)):
                self._begin(t, ACCELERATE)
            elif dr < -thr and (r - self._r_ref < -margin or (dr < -steep and r - self._r_ref < -0.5 * margin)):
                self._begin(t, DECELERATE)
            elif abs(dr) < 0.5 * thr:
                self._r_ref = r   # where the residual stood before its rate rose (a slow offset is not a pulse)
            return self.code if self.started else CONSTANT
        v, rate = r * s, dr * s            # the active pulse's force and rate, in its own sense
        if self._first is not None:
            self._first.append((t, v))
        phase = self._phase
        if phase == RISING:
            self._peak = max(self._peak, v)
            self._held = self._peak
            self._rate_peak = max(self._rate_peak, rate)
            d1 = self.step_rate
            if self._steps == 1 and math.isfinite(d1) and rate > p.two_step * d1:
                self._step(s)   # twice as steep as one step (the coupling force adds to the size, hardly to the rate)
            if rate < 0.0:
                self._phase, self._trough = HOLDING, v
        elif phase == HOLDING:
            self._peak = max(self._peak, v)
            if rate > -0.5 * thr:   # the held force (after the filter's overshoot), not the start of the fall
                self._held += (v - self._held) * min(dt / 0.05, 1.0)
            self._trough = min(self._trough, v)
            if rate > thr and v > self._trough + margin and self._first is None:
                # a new rise while holding: the next pulse of the same sense; this one holds to its template's end
                self._freeze(t, 0.0, max(self._t0 - self.lag + self.rise + self.hold, t))
                self._begin(t, s)
            elif v < (1.0 - p.relax_drop) * self._held and rate < -thr:
                self._phase = RELAXING
                self._u = self._u_ok = self._u_in = min_jerk_inverse(1.0 - v / self._held)
                self._t_ok = self._t_in = t
                self._t35 = self._t75 = -math.inf
                self._trough = v
        else:
            a = self._held
            u = max(self._u, min_jerk_inverse(1.0 - v / a))
            if self._u < 0.35 <= u:     # the middle of the fall: the filter distorts its ends
                self._t35 = t
            if self._u < 0.75 <= u:
                self._t75 = t
            self._u = u
            size = max(a, self._steps * a_step) if math.isfinite(a_step) else a   # the coupling force may hide part of it
            bound = size * min_jerk_rate(min(u, 0.5)) / self.relax
            fast = p.fast if self._pulses > 1 else 2.0 * p.fast    # the first relaxation's L is not known yet
            self._trough = min(self._trough, v)
            if -rate <= fast * bound + thr:
                self._u_ok, self._t_ok = u, t                      # still what its relaxation explains
            if v < -margin and rate < -thr:
                self._freeze(t, 1.0, t)                            # relaxed past the baseline: the opposite pulse
                self._begin(t, -s)
            elif -rate > fast * bound + thr:
                self._freeze(t, self._u_ok, self._t_ok)            # faster than it relaxes: the opposite pulse
                self._begin(t, -s)
            elif rate > thr and v > self._trough + margin:
                self._freeze(t, self._u_ok, self._t_ok)            # a new rise: the next pulse of the same sense
                self._begin(t, s)
            elif u >= 0.98:
                # relaxed alone (the filter's overshoot stays in the model): a clean relaxation times L
                if self.p.learn and self._u_in < 0.35 and self._t75 > self._t35:
                    est = min(max((self._t75 - self._t35) / 0.4, 0.05), 1.5)
                    if self._clean == 0:
                        self.relax, self._clean = est, 1
                    elif 0.7 * self.relax < est < 1.5 * self.relax:   # another pulse's fall shortens it: not clean
                        self.relax += (est - self.relax) / min(self._clean + 1, 5)
                        self._clean += 1
                self._freeze(t, 1.0, t, (r, dr))
        if self._s and t - self._t0 > p.max_pulse_s:
            # never relaxes: not a pulse of the template; what is left of it joins the baseline
            self.baseline += r
            self._freeze(t, 1.0, t)
        return self.code if self.started else CONSTANT


def template_rule(params: Any) -> PulseTemplateRule:
    """The ``template`` rule of an ``[intent]`` table (``ImpulseParams``): :data:`hrc_cli.intent.RULES`."""
    return PulseTemplateRule(params.template, params.kalman)
