"""The person's hand impedance from a small lateral dither of the robot (ours, issue 15).

The ``force`` variance rule (:func:`hrc_cli.learn.stiffness.hand_deviation`) needs the person's hand
stiffness ``K_h``; a fixed guess biases Eq. 13's input by ``K_h / K^`` (docs/operator.md). The robot
cannot tell ``K_h`` from its own closed loop: the person's force and the robot's deviation are both
caused by what the person intends. An external excitation can: over the middle of the path the
command gets a small sum of sinusoids across the path (:class:`Dither`, two frequencies above the
voluntary band and below the 8-12 Hz tremor), and the hand answers it as an impedance,
``F(w) = -(K - M w^2 + i w D) x(w)`` at the handle. The handle's displacement
at the dither's frequencies (a least-squares lock-in, :func:`fit`, in :func:`analyse`) is what the robot did to the hand,
and a least-squares fit of the force on it, ``F = -(K x + D x' + M x'')``, gives ``K``, ``D`` and ``M``
(the arm's inertia and the handle's mass beyond the sensor; with one frequency ``K`` and ``M`` are not
separable). Perturbation is how endpoint stiffness is measured in motor control (Mussa-Ivaldi, Hogan &
Bizzi 1985; stochastic perturbations: Perreault, Kirsch & Crago 2001). The learning step then takes
the positions and forces with the fitted dither parts subtracted (:class:`DitherFit`), so the dither
is neither learned as path nor as variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Dither:
    """``amplitude`` (m) per sinusoid at ``frequencies`` (Hz), on where the path phase ``u`` is inside
    ``span``, with raised-cosine ramps of ``ramp`` (in ``u``) at both ends."""

    amplitude: float
    frequencies: tuple[float, ...] = (3.0, 5.0)
    span: tuple[float, float] = (0.25, 0.75)
    ramp: float = 0.05

    def envelope(self, u: float) -> float:
        lo, hi = self.span
        if u <= lo or u >= hi:
            return 0.0
        edge = min(u - lo, hi - u)
        if edge >= self.ramp:
            return 1.0
        return 0.5 - 0.5 * math.cos(math.pi * edge / self.ramp)

    def offset(self, t: float, gain: float) -> float:
        """The dither (m) at time ``t`` (s) with ``gain`` (its :meth:`envelope`, times any fade)."""
        if gain == 0.0 or self.amplitude == 0.0:
            return 0.0
        return gain * self.amplitude * sum(math.sin(2.0 * math.pi * f * t) for f in self.frequencies)


def _highpass(t: np.ndarray, x: np.ndarray, corner: float) -> np.ndarray:
    """Zero-phase second-order Butterworth high-pass at ``corner`` Hz along ``t`` (the path's slow motion out)."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(2, corner * 2.0 * float(np.median(np.diff(t))), btype="high", output="sos")
    return sosfiltfilt(sos, x, axis=0)


def _regressors(t: np.ndarray, envelope: np.ndarray, frequencies: tuple[float, ...]) -> np.ndarray:
    """(n, 2F): ``envelope cos(w t)``, ``envelope sin(w t)`` per frequency."""
    cols = []
    for f in frequencies:
        w = 2.0 * math.pi * f
        cols += [envelope * np.cos(w * t), envelope * np.sin(w * t)]
    return np.column_stack(cols)


def fit(t: np.ndarray, x: np.ndarray, envelope: np.ndarray, frequencies: tuple[float, ...]) -> np.ndarray:
    """The dither's part of ``x`` (n,): its coefficients on :func:`_regressors` (a cosine and a sine per
    frequency), by least squares on the signal and the regressors, both high-passed alike (half the
    lowest frequency: the path's and the person's slow motion is out, the response at each frequency
    is kept; tremor and noise are not correlated with the regressors)."""
    t = np.asarray(t, dtype=float)
    reg = _regressors(t, np.asarray(envelope, dtype=float), frequencies)
    corner = 0.5 * min(frequencies)
    coef, *_ = np.linalg.lstsq(_highpass(t, reg, corner), _highpass(t, np.asarray(x, dtype=float), corner), rcond=None)
    return coef


def component(t: np.ndarray, coef: np.ndarray, envelope: np.ndarray, frequencies: tuple[float, ...]) -> np.ndarray:
    """The dither's part of a signal (n,) from its :func:`fit` coefficients."""
    return _regressors(np.asarray(t, dtype=float), np.asarray(envelope, dtype=float), frequencies) @ coef


@dataclass(frozen=True)
class DitherFit:
    """One cycle's dither, analysed: its part of the displacement and of the force along it ((n,) m
    and N, what :func:`analyse` fitted) and the hand's ``(K, D, M)`` (None when not measurable)."""

    displacement: np.ndarray
    force: np.ndarray
    impedance: tuple[float, float, float] | None


def analyse(t: np.ndarray, disp: np.ndarray, force: np.ndarray, envelope: np.ndarray,
            frequencies: tuple[float, ...]) -> DitherFit:
    """The dither's part of the handle's displacement and of the person's force along it (``disp``,
    ``force``: (n,) m and N; ``envelope``: the dither's, 0 outside its span), and the hand's impedance.

    The displacement's dither part ``x^`` (:func:`fit`, :func:`component`) is what the robot did to the
    hand, uncorrelated with what the person does; least squares of the force on it,
    ``F = -(K x^ + D x^' + M x^'')`` (N/m, N s/m, kg; both sides high-passed alike, as in :func:`fit`),
    so the ramps of the envelope are modelled too. The impedance is None with fewer than two
    frequencies (``K`` and ``M`` are then not separable), when the span is shorter than 3 periods of
    the lowest one, or when the displacement at a frequency is below 1 um (no dither reached the
    handle)."""
    t = np.asarray(t, dtype=float)
    env = np.asarray(envelope, dtype=float)
    f = np.asarray(force, dtype=float)
    coef = fit(t, disp, env, frequencies)
    x = component(t, coef, env, frequencies)
    f_part = component(t, fit(t, f, env, frequencies), env, frequencies)
    idx = np.flatnonzero(env > 0.0)
    if (len(frequencies) < 2 or idx.size < 8 or t[idx[-1]] - t[idx[0]] < 3.0 / min(frequencies)
            or np.min(np.hypot(coef[0::2], coef[1::2])) < 1e-6):  # each frequency's amplitude
        return DitherFit(x, f_part, None)
    xd = np.gradient(x, t)
    corner = 0.5 * min(frequencies)
    a = _highpass(t, np.column_stack([x, xd, np.gradient(xd, t)]), corner)
    (k, d, m), *_ = np.linalg.lstsq(a, -_highpass(t, f, corner), rcond=None)
    return DitherFit(x, f_part, (float(k), float(d), float(m)))


#: N/m: a measured hand stiffness outside this is not used (a contact or a push in the span; the
#: endpoint stiffness of a human arm is a few hundred N/m, Mussa-Ivaldi, Hogan & Bizzi 1985)
PLAUSIBLE_STIFFNESS = (50.0, 5000.0)


def stiffness_to_use(measured: tuple[float, float, float] | None, earlier: list[float | None], fallback: float) -> float:
    """The hand stiffness (N/m) the learning step takes: the median of this cycle's and the earlier cycles'
    plausible measurements (:data:`PLAUSIBLE_STIFFNESS`), else ``fallback`` (``variance_hand_stiffness``)."""
    lo, hi = PLAUSIBLE_STIFFNESS
    ks = [k for k in [*earlier, measured[0] if measured else None] if k is not None and lo <= k <= hi]
    return float(np.median(ks)) if ks else float(fallback)


def summary(measured: tuple[float, float, float] | None, used: float) -> dict[str, float | None]:
    """A cycle's ``"hand"`` entry: what the dither measured (N/m, N s/m, kg; null when it failed) and the
    stiffness the learning step took."""
    k, d, m = measured if measured else (None, None, None)
    return {"measured_stiffness": k, "measured_damping": d, "measured_mass": m, "stiffness_used": used}
