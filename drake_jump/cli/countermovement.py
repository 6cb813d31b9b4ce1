"""``drake-jump countermovement simulate|optimize|study``: an alias of ``drake-jump
simulate|optimize --control countermovement`` and ``drake-jump study countermovement``.

Each action is the command it stands for, with the options of the countermovement family
only (the heel contact is switched on, the jump starts from upright standing).
"""

from __future__ import annotations

import argparse

from drake_jump.cli import optimize, simulate, study
from drake_jump.control.countermovement import CountermovementControl

FAMILY = CountermovementControl
"""The family this alias stands for."""


def register(sub: argparse._SubParsersAction) -> None:
    name = FAMILY.family
    p = sub.add_parser(
        name,
        help=f"countermovement jumps from standing: simulate and optimize --control {name}, "
        f"study {name}",
        description="Countermovement jumps: from upright standing at rest each MTC is "
        "switched off (STIM drops) and later on (STIM rises to maximal); the heel contact "
        f"is switched on. The same as 'drake-jump simulate|optimize --control {name}' and "
        f"'drake-jump study {name}'.",
    )
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    s = actions.add_parser(
        "simulate", help=f"simulate one countermovement jump (simulate --control {name})"
    )
    simulate.add_arguments(s, [FAMILY])
    s.set_defaults(control=name)
    o = actions.add_parser(
        "optimize",
        help=f"the switch-off and switch-on times of maximal apex height (optimize --control "
        f"{name})",
    )
    optimize.add_arguments(o, [FAMILY])
    o.set_defaults(control=name)
    t = actions.add_parser(
        "study", help=f"the built-in study {name}: squat vs countermovement jump (study {name})"
    )
    study.add_builtin_arguments(t, name)
