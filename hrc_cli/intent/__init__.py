"""intent layer: intention from force impulses (seed 000) and from hand motion (seed 002)."""

from __future__ import annotations

from hrc_cli.registry import Registry

#: how ``--intent impulse`` reads the force: ``[intent] rule`` and ``hrc collaborate --rule``
#: (``hrc_cli.sessions.impulse.make_rule`` builds it)
RULES: Registry[str] = Registry("intention rule")
RULES.add("paper", "paper", help="Eq. 11 of seed 000 as written: the sign of the force impulse")
RULES.add("level", "level", help="the speed level, one step per push / pull pulse (relaxation is not the opposite)")
RULES.add("template", "template", help="the speed level, pulses read against a template of the person's pulse fitted to their first push")
