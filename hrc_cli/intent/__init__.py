"""intent layer: intention from force impulses (seed 000) and from hand motion (seed 002)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hrc_cli.registry import Registry

#: how ``--intent impulse`` reads the force (``[intent] rule``, ``hrc collaborate --rule``): each entry
#: builds the rule from the ``[intent]`` table (``ImpulseParams``); None is Eq. 11 itself
#: (:func:`hrc_cli.intent.impulse.make_level_rule`)
RULES: Registry[Callable[[Any], Any]] = Registry("intention rule")
RULES.add("paper", lambda params: None, help="Eq. 11 of seed 000 as written: the sign of the force impulse")
RULES.lazy("level", "hrc_cli.intent.pulse_level:level_rule",
           help="the speed level, one step per push / pull pulse (relaxation is not the opposite)")
RULES.lazy("template", "hrc_cli.intent.pulse_template:template_rule",
           help="the speed level, pulses read against a template of the person's pulse fitted to their first push")
