"""``drake-jump simulate``: one jump of any stimulation family to take-off, summarised."""

from __future__ import annotations

import argparse
from collections.abc import Iterable

from drake_jump.cli.common import (
    add_json_argument,
    add_model_arguments,
    check_json_destination,
    format_summary,
    jump_model,
    load_initial_state,
    model_input,
)
from drake_jump.cli.families import (
    SIMULATE,
    add_control_argument,
    add_family_arguments,
    command_line,
    describe_control,
)
from drake_jump.control.base import Control
from drake_jump.control.registry import FAMILIES
from drake_jump.sim.simulation import simulate
from drake_jump.util.files import check_distinct, emit_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one jump to take-off and print its summary",
        description="Simulate one jump from rest to take-off on the Drake Diagram: a squat "
        "jump (--control switch_time, the default) or a jump of another stimulation family.",
    )
    add_control_argument(p)
    add_arguments(p, FAMILIES.values())


def add_arguments(parser: argparse.ArgumentParser, families: Iterable[type[Control]]) -> None:
    """The options of ``simulate`` for jumps of ``families`` (and its handler)."""
    add_model_arguments(parser)
    parser.add_argument(
        "--max-time",
        type=float,
        default=None,
        metavar="S",
        help="give up after this many s (default: the family's; "
        + ", ".join(f"{cls.family} {cls.max_time_s:g} s" for cls in families)
        + ")",
    )
    add_json_argument(parser)
    add_family_arguments(parser, SIMULATE, families)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    line = command_line(args.control)
    check_json_destination(args.json)
    check_distinct(
        [("--json", args.json)],
        [model_input(args.model), ("--initial-state", args.initial_state)],
    )
    initial_state = load_initial_state(args.initial_state)
    model, posture, ramp_rate = jump_model(args, line.family)
    control = line.control(args, ramp_rate)
    result = simulate(
        model, control, initial_state=initial_state, posture=posture, max_time=args.max_time
    )
    if args.json is not None:
        emit_json(result.record(), args.json)
    if args.json != "-":
        print(format_summary(result.summary))
        for text in describe_control(result.summary["control"]):
            print(text)
    return 0
