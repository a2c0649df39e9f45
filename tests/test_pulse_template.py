"""The template rule (hrc_cli.intent.pulse_template): overlapping pulses read against the person's pulse shape."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hrc_cli.intent.kalman import filter_series
from hrc_cli.intent.pulse_template import PulseTemplateRule, TemplateRuleParams, min_jerk, min_jerk_inverse

DT = 0.002
RISE, HOLD, RELAX = 0.15, 0.2, 0.35


def _pulse(t: np.ndarray, t0: float, force: float, rise: float = RISE, hold: float = HOLD, relax: float = RELAX) -> np.ndarray:
    u = np.clip((t - t0) / rise, 0.0, 1.0)
    up = u**3 * (10 - 15 * u + 6 * u * u)
    v = np.clip((t - t0 - rise - hold) / relax, 0.0, 1.0)
    down = 1.0 - v**3 * (10 - 15 * v + 6 * v * v)
    return force * np.where(t < t0, 0.0, np.where(t < t0 + rise + hold, up, down))


def _run(force: np.ndarray, t: np.ndarray, params: TemplateRuleParams | None = None, noise: float = 0.0,
         seed: int = 0) -> tuple[np.ndarray, PulseTemplateRule]:
    """The rule's code per sample on a force along the path (N) after the classifier's Kalman filter."""
    w = np.zeros((t.size, 6))
    w[:, 0] = force + np.random.default_rng(seed).normal(0.0, noise, t.size)
    x, d = filter_series(t, w)
    rule, moving, out = PulseTemplateRule(params), False, []
    for ti, f, df in zip(t.tolist(), x[:, 0].tolist(), d[:, 0].tolist(), strict=True):
        out.append(rule.update(ti, f, df, moving))
        moving = moving or rule.level == 1
    return np.array(out), rule


def _at(codes: np.ndarray, t: np.ndarray, when: float) -> int:
    return int(codes[np.searchsorted(t, when)])


def _overlapping() -> tuple[np.ndarray, np.ndarray, list[tuple[float, int]]]:
    """0 -> +1 (the push from rest, relaxing alone), then a pull, a second pull, a two-step push, a pull
    and a push, each 0.55 s after the last: each of these begins while the one before still relaxes
    (a pulse lasts 0.7 s). Returns t, force and (time, level) checkpoints inside each segment."""
    t = np.arange(0.0, 6.0, DT)
    a, gap = 8.0, 0.55
    steps = [1, -1, -1, 2, -1, 1]
    starts = [0.6] + [1.6 + k * gap for k in range(len(steps) - 1)]   # the first relaxes alone
    f = np.zeros_like(t)
    checks, level = [], 0
    for k, (n, t0) in enumerate(zip(steps, starts, strict=True)):
        gap_k = (starts[k + 1] if k + 1 < len(steps) else t[-1]) - t0
        f += _pulse(t, t0, n * a)
        level = max(-1, min(1, level + n))
        checks.append((t0 + 0.2, level))   # read within 200 ms of the change ...
        checks.append((t0 + min(gap_k, 1.0) - 0.02, level))  # ... and held until the next one
    return t, f, checks


def test_min_jerk_inverse():
    for y in (0.0, 0.1, 0.5, 0.9, 1.0):
        assert min_jerk(min_jerk_inverse(y)) == pytest.approx(y, abs=2e-3)


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_overlapping_pulses_are_read_and_relaxations_are_not_the_opposite(noise):
    t, f, checks = _overlapping()
    codes, rule = _run(f, t, noise=noise)
    assert _at(codes, t, 0.55) == 0                      # at rest: nothing
    for when, level in checks:
        assert _at(codes, t, when) == level, f"at {when:.2f} s"
    assert _at(codes, t, 5.9) == 1                       # the last relaxation is not a pull
    # the first pulse calibrated the template
    assert rule.step_force == pytest.approx(8.0, rel=0.2)
    assert rule.rise == pytest.approx(RISE, rel=0.3)
    assert rule.relax == pytest.approx(RELAX, rel=0.3)


def test_a_wrong_template_misreads_the_same_pulses():
    """Not calibrated, with a relaxation four times too slow, the person's own relaxation is faster than
    the template allows: it is read as the opposite pulse."""
    t, f, checks = _overlapping()
    wrong = replace(TemplateRuleParams(), learn=False, relax_s=4 * RELAX)
    codes, _ = _run(f, t, wrong)
    assert sum(_at(codes, t, when) != level for when, level in checks) >= 2


def test_noise_alone_never_starts_the_motion():
    t = np.arange(0.0, 3.0, DT)
    codes, _ = _run(np.zeros_like(t), t, noise=0.5, seed=1)
    assert not codes.any()


def test_a_pulse_that_never_relaxes_joins_the_baseline():
    t = np.arange(0.0, 4.0, DT)
    f = _pulse(t, 0.5, 8.0) + 6.0 * np.clip((t - 1.5) / 0.2, 0.0, 1.0)   # a push, then the hand leans on
    codes, rule = _run(f, t)
    assert _at(codes, t, 3.9) in (0, 1)   # a step up once (at most: clamped), never a pull
    assert rule.baseline == pytest.approx(6.0, abs=1.5)


def test_the_rule_is_registered_and_built_with_its_table():
    from hrc_cli.intent import RULES
    from hrc_cli.intent.impulse import ImpulseParams, make_level_rule
    from hrc_cli.intent.pulse_level import PulseLevelRule

    assert "template" in RULES.names()
    params = replace(ImpulseParams(), template=replace(TemplateRuleParams(), relax_s=0.4))
    rule = make_level_rule(replace(params, rule="template"))
    assert isinstance(rule, PulseTemplateRule) and rule.relax == 0.4
    assert isinstance(make_level_rule(replace(params, rule="level")), PulseLevelRule)
    assert make_level_rule(replace(params, rule="paper")) is None
