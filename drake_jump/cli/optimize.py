"""``drake-jump optimize``: the control of maximal jump height, for any stimulation family."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable
from pathlib import Path

from drake_jump.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    add_json_argument,
    add_model_arguments,
    add_optimizer_options,
    add_run_options,
    check_json_destination,
    format_summary,
    jump_model,
    load_initial_state,
    model_input,
    optimizer_options,
    optimizer_settings_of,
    parse_bounds,
    parse_depth,
)
from drake_jump.cli.families import (
    OPTIMIZE,
    add_control_argument,
    add_family_arguments,
    command_line,
    describe_control,
)
from drake_jump.control.base import Control
from drake_jump.control.registry import FAMILIES
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp.checkpoint import check_file_kind
from drake_jump.ocp.engines import DEFAULT_ENGINE, ENGINES
from drake_jump.ocp.multistart import multistart, optima_table
from drake_jump.ocp.optimizer import optimize
from drake_jump.ocp.problem import DEFAULT, OptimalControlProblem
from drake_jump.ocp.records import result_record
from drake_jump.util.errors import InputError
from drake_jump.util.files import (
    atomic_write_text,
    check_distinct,
    check_output_file,
    emit_json,
)
from drake_jump.util.tables import csv_table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "optimize",
        help="find the control that maximises the apex height",
        description="Maximise the apex height of the CM over a stimulation family's decision "
        "variables: the six switch times of a squat jump (--control switch_time, the "
        "default; one MTC, the reference, stays fixed: from an equilibrium start only "
        "differences matter), or the variables of another family. Writes a checkpoint "
        "after every generation; Ctrl-C stops with the best result.",
    )
    add_control_argument(p)
    add_arguments(p, FAMILIES.values())


def add_arguments(parser: argparse.ArgumentParser, families: Iterable[type[Control]]) -> None:
    """The options of ``optimize`` for ``families`` (and its handler)."""
    families = tuple(families)
    add_model_arguments(parser)
    p = parser
    add_run_options(
        p,
        workers_default=1,
        workers_default_text="1: this process, whose threads evaluate each population on "
        "every core with the compiled engine",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        metavar="N",
        help="in this process, evaluate each population on N threads (default: one per "
        "core with the compiled engine, whose jumps release Python's lock; 1 with the "
        "Diagram's)",
    )
    add_optimizer_options(p)
    examples = ", ".join(command_line(cls).bounds_example for cls in families)
    p.add_argument(
        "--bounds",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help=f"bounds of one decision variable, s (repeatable), e.g. {examples}",
    )
    p.add_argument(
        "--scale",
        type=float,
        default=None,
        metavar="S",
        help="scale of every variable, s: CMA-ES's initial standard deviation (default: "
        + ", ".join(
            f"{cls.family} {command_line(cls).variables_type.create().scale[0]:g}"
            for cls in families
        )
        + ")",
    )
    p.add_argument(
        "--absolute-times",
        action="store_true",
        help="simulate the times as they are (default: shift each candidate so that its "
        "first switch is at t = 0, right for an equilibrium start)",
    )
    p.add_argument(
        "--minimum-cm-height",
        default=DEFAULT,
        metavar="M|POSTURE|none",
        help="lowest CM height the jump may reach (a soft limit): metres, a posture name "
        "(its CM height at rest) or none (default: the family's; "
        + ", ".join(
            f"{cls.family} {command_line(cls).variables_type.default_minimum_cm_height or 'none'}"
            for cls in families
        )
        + ")",
    )
    p.add_argument(
        "--engine",
        choices=tuple(ENGINES),
        default=None,
        help=f"evaluator of the optimiser (default {DEFAULT_ENGINE}); the optimal jump is "
        "always re-simulated on the Diagram",
    )
    p.add_argument(
        "--checkpoint",
        default=None,
        metavar="FILE",
        help="write the optimiser's state here after every generation",
    )
    p.add_argument("--resume", action="store_true", help="continue the run saved in --checkpoint")
    p.add_argument(
        "--starts",
        type=int,
        default=None,
        metavar="N",
        help="map the local optima instead: the gradient's local search (L-BFGS-B, or "
        "--gradient-solver's settings) from the initial values and N-1 space-filling "
        "starts around them; prints each optimum's apex, switch order and gradient norm",
    )
    p.add_argument(
        "--optima",
        default=None,
        metavar="FILE",
        help="with --starts: write the optima as CSV (apex, switch order, gradient norm, "
        "decision variables)",
    )
    add_json_argument(p)
    add_family_arguments(p, OPTIMIZE, families)
    p.set_defaults(handler=run, prog=p.prog)


def run(args: argparse.Namespace) -> int:
    line = command_line(args.control)
    if args.resume and args.checkpoint is None:
        raise InputError("--resume needs --checkpoint FILE")
    check_json_destination(args.json)
    if args.checkpoint is not None:
        check_file_kind(args.checkpoint)  # a FIFO or /dev/null cannot hold a checkpoint
        check_output_file(args.checkpoint, "--checkpoint", stdout=False)
    check_distinct(
        [("--checkpoint", args.checkpoint), ("--json", args.json)],
        [
            model_input(args.model),
            ("--initial-state", args.initial_state),
            ("--warm-start", getattr(args, "warm_start", None)),
        ],
    )
    settings = optimizer_settings_of(optimizer_options(args))
    initial_state = load_initial_state(args.initial_state)
    model, posture, ramp_rate = jump_model(args, line.family)
    shared = {} if args.scale is None else {"scale_s": args.scale}
    variables = line.variables(
        args,
        ramp_rate,
        bounds=parse_bounds(args.bounds, line.bounds_name, line.bounds_example),
        first_switch_at_zero=not args.absolute_times,
        **shared,
    )
    problem = OptimalControlProblem.create(
        model,
        variables=variables,
        initial_state=initial_state,
        posture=posture,
        engine=args.engine,
        minimum_cm_height=parse_depth(args.minimum_cm_height),
    )
    if args.starts is not None:
        return _map_optima(args, problem, settings)
    if args.optima is not None:
        raise InputError("--optima needs --starts N")
    if settings.method == "nlopt" and (args.workers != 1 or args.scheduler):
        print(f"{args.prog}: note: NLopt evaluates serially in this process", file=sys.stderr)
    result = optimize(
        problem,
        settings,
        workers=args.workers,
        scheduler=args.scheduler,
        checkpoint=args.checkpoint,
        resume=args.resume,
        progress=args.progress,
        connect_timeout_s=args.connect_timeout,
        threads=args.threads,
    )
    record = result_record(result)
    if args.json is not None:
        beside = Path(args.checkpoint).parent if args.checkpoint is not None else None
        emit_json(record, args.json, recover_in=beside)
    if args.json != "-":
        print(format_summary(record))
        for text in describe_control(record["control"]):
            print(text)
        print(format_optimization(record))
    if "cluster_lost" in result.stop_reason:  # one line, as every other cluster error
        print(
            f"{args.prog}: error: {result.stop_reason['cluster_lost']}; best result so far "
            "written"
            + (f", resume with --resume --checkpoint {args.checkpoint}" if args.checkpoint else ""),
            file=sys.stderr,
        )
        return EXIT_USAGE
    if result.status == "interrupted":
        print(
            f"{args.prog}: interrupted; best result so far written"
            + (f", resume with --resume --checkpoint {args.checkpoint}" if args.checkpoint else ""),
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0


def _map_optima(args: argparse.Namespace, problem, settings) -> int:
    """``--starts N``: the local optima (:func:`drake_jump.ocp.multistart.multistart`)."""
    if args.json is not None or args.checkpoint is not None or args.resume:
        raise InputError(
            "--starts maps local optima: use --optima FILE, not --json or --checkpoint"
        )
    if isinstance(args.starts, bool) or args.starts < 1:
        raise InputError(f"--starts: must be >= 1, got {args.starts}")
    if args.optima is not None:
        check_output_file(args.optima, "--optima")
        check_distinct([("--optima", args.optima)], [model_input(args.model)])

    def said(i: int, apex: float) -> None:
        if args.progress:
            print(f"start {i + 1}/{args.starts}: {apex:.5f} m", file=sys.stderr, flush=True)

    optima = multistart(problem, args.starts, settings.gradient, seed=settings.seed, on_start=said)
    table = optima_table(optima)
    print(table.markdown(title=True))
    if args.optima is not None:
        names = problem.variables.names
        rows = [(*row, *o.decision_vector) for row, o in zip(table.rows, optima, strict=True)]
        header = [c.csv_header for c in table.columns] + [f"{n}_s" for n in names]
        atomic_write_text(Path(args.optima), csv_table(header, rows))
    return 0


def format_optimization(record: dict) -> str:
    """The optimiser's lines of the printed summary."""
    o = record["optimization"]
    rel = o["switch_times_relative_to_first_s"]
    return "\n".join(
        [
            f"optimizer           {o['method']} on the {o['engine']} engine ({o['backend']}): "
            f"{o['status']}, {record['evaluations']} jumps in {record['wall_time_s']:.1f} s",
            "relative to first   " + "".join(f"{rel[m]:8.4f}" for m in MUSCLE_NAMES),
            "switch order        " + " -> ".join(o["switch_order"]),
            f"stop reason         {o['stop_reason']}",
        ]
    )
