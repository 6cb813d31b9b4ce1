"""``drake-jump simulate``: one squat jump to take-off, summarised."""

from __future__ import annotations

import argparse

from drake_jump.cli.common import (
    PUBLISHED_RUN_A_SWITCH_TIMES,
    add_json_argument,
    add_manipulation_argument,
    add_model_arguments,
    emit_json,
    format_summary,
    load_initial_state,
    manipulated_model,
    parse_switch_times,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one squat jump to take-off and print its summary",
        description="Simulate one squat jump from rest to take-off on the Drake Diagram.",
    )
    add_model_arguments(p)
    add_manipulation_argument(p)
    p.add_argument(
        "--switch-times",
        type=parse_switch_times,
        default=list(PUBLISHED_RUN_A_SWITCH_TIMES),
        metavar="T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM",
        help="switch time of each MTC, s (default: those of the published run A)",
    )
    p.add_argument("--max-time", type=float, default=1.0, help="give up after this many s")
    add_json_argument(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from drake_jump.sim.simulation import simulate

    initial_state = load_initial_state(args.initial_state)
    model, posture, ramp_rate = manipulated_model(args)
    result = simulate(
        model,
        args.switch_times,
        initial_state=initial_state,
        ramp_rate=ramp_rate,
        posture=posture,
        max_time=args.max_time,
    )
    if args.json is not None:
        emit_json(result.record(), args.json)
    if args.json != "-":
        print(format_summary(result.summary))
    return 0
