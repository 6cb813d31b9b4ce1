"""``drake-jump optimize``: the switch times of maximal jump height."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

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
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.util.errors import InputError

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (the best result so far is still written)."""


def register(sub: argparse._SubParsersAction) -> None:
    from drake_jump.ocp.optimize import (
        DEFAULT_LOWER_S,
        DEFAULT_MAX_EVALUATIONS,
        DEFAULT_REFERENCE_MUSCLE,
        DEFAULT_SCALE_S,
        DEFAULT_UPPER_S,
        METHODS,
        CmaesSettings,
        NloptSettings,
    )
    from drake_jump.ocp.parallel import DEFAULT_CONNECT_TIMEOUT_S

    p = sub.add_parser(
        "optimize",
        help="find the switch times that maximise the apex height",
        description="Maximise the apex height of the CM over the six switch times (one MTC, "
        "the reference, stays fixed: from an equilibrium start only differences matter). "
        "Writes a checkpoint after every generation; Ctrl-C stops with the best result.",
    )
    add_model_arguments(p)
    add_manipulation_argument(p)
    p.add_argument(
        "--optimizer",
        choices=METHODS,
        default="cmaes",
        help="back end: CMA-ES (default), Drake's NLopt, or CMA-ES polished by NLopt",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of CMA-ES (default 0)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="evaluate each population on N processes of this machine "
        "(default 1: in this process, fastest with the compiled engine)",
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="evaluate on the Dask cluster of this scheduler (tcp://host:8786)",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=DEFAULT_CONNECT_TIMEOUT_S,
        metavar="S",
        help="give up on an unreachable --scheduler after S seconds "
        f"(default {DEFAULT_CONNECT_TIMEOUT_S:g})",
    )
    p.add_argument(
        "--max-evaluations",
        type=int,
        default=DEFAULT_MAX_EVALUATIONS,
        metavar="N",
        help=f"budget of jumps (default {DEFAULT_MAX_EVALUATIONS})",
    )
    p.add_argument(
        "--popsize",
        type=int,
        default=CmaesSettings.popsize,
        help=f"CMA-ES population (default {CmaesSettings.popsize})",
    )
    p.add_argument(
        "--tolfun",
        type=float,
        default=CmaesSettings.tolfun_m,
        metavar="M",
        help=f"CMA-ES stops when recent apexes agree within M metres, or the best "
        f"gains less than that over its history (default {CmaesSettings.tolfun_m:g})",
    )
    p.add_argument(
        "--nlopt-algorithm",
        default=NloptSettings.algorithm,
        metavar="NAME",
        help=f"derivative-free NLopt algorithm (default {NloptSettings.algorithm})",
    )
    p.add_argument(
        "--initial-switch-times",
        type=parse_switch_times,
        default=list(PUBLISHED_RUN_A_SWITCH_TIMES),
        metavar="T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM",
        help="starting switch times, s (default: those of the published run A); "
        "the reference MTC stays at its value here",
    )
    p.add_argument(
        "--reference",
        default=DEFAULT_REFERENCE_MUSCLE,
        choices=MUSCLE_NAMES,
        help=f"the MTC whose switch time is fixed (default {DEFAULT_REFERENCE_MUSCLE})",
    )
    p.add_argument(
        "--lower",
        type=float,
        default=DEFAULT_LOWER_S,
        metavar="S",
        help=f"lower bound of every free switch time, s (default {DEFAULT_LOWER_S:g})",
    )
    p.add_argument(
        "--upper",
        type=float,
        default=DEFAULT_UPPER_S,
        metavar="S",
        help=f"upper bound of every free switch time, s (default {DEFAULT_UPPER_S:g})",
    )
    p.add_argument(
        "--bounds",
        action="append",
        default=[],
        metavar="MUSCLE=LO:HI",
        help="bounds of one MTC's switch time, s (repeatable), e.g. GAS=0.05:0.3",
    )
    p.add_argument(
        "--scale",
        type=float,
        default=DEFAULT_SCALE_S,
        metavar="S",
        help=f"scale of every switch time, s: CMA-ES's initial standard deviation "
        f"(default {DEFAULT_SCALE_S:g})",
    )
    p.add_argument(
        "--absolute-times",
        action="store_true",
        help="simulate the switch times as they are (default: shift each candidate "
        "so that its first switch is at t = 0, right for an equilibrium start)",
    )
    p.add_argument(
        "--engine",
        choices=("compiled", "diagram"),
        default=None,
        help="evaluator of the optimiser (default: compiled if available); the "
        "optimal jump is always re-simulated on the Diagram",
    )
    p.add_argument(
        "--checkpoint",
        default=None,
        metavar="FILE",
        help="write the optimiser's state here after every generation",
    )
    p.add_argument("--resume", action="store_true", help="continue the run saved in --checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_json_argument(p)
    p.set_defaults(handler=run)


def parse_bounds(items: list[str]) -> dict[str, tuple[float, float]]:
    """``["GAS=0.05:0.3", ...]`` as ``{"GAS": (0.05, 0.3)}``, else InputError."""
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        name, sep, rest = item.partition("=")
        lo_text, sep2, hi_text = rest.partition(":")
        if not sep or not sep2:
            raise InputError(f"--bounds {item!r}: expected MUSCLE=LO:HI, e.g. GAS=0.05:0.3")
        if name not in MUSCLE_NAMES:
            raise InputError(f"--bounds {item!r}: unknown muscle {name!r}")
        try:
            out[name] = (float(lo_text), float(hi_text))
        except ValueError:
            raise InputError(f"--bounds {item!r}: LO and HI must be numbers (s)") from None
    return out


def _check_destination(destination: str | None) -> None:
    if destination is None or destination == "-":
        return
    path = Path(destination)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a file path for --json")
    if not path.parent.is_dir():
        raise InputError(f"{path.parent}: folder does not exist (for --json)")


def run(args: argparse.Namespace) -> int:
    from drake_jump.ocp.optimize import (
        CmaesSettings,
        NloptSettings,
        OptimizerSettings,
        SwitchTimeProblem,
        SwitchTimeVariables,
        optimize,
        result_record,
    )

    if args.resume and args.checkpoint is None:
        raise InputError("--resume needs --checkpoint FILE")
    _check_destination(args.json)
    settings = OptimizerSettings(
        method=args.optimizer,
        seed=args.seed,
        max_evaluations=args.max_evaluations,
        cmaes=CmaesSettings(popsize=args.popsize, tolfun_m=args.tolfun, stall_tol_m=args.tolfun),
        nlopt=NloptSettings(algorithm=args.nlopt_algorithm),
    )
    variables = SwitchTimeVariables.create(
        initial_switch_times=args.initial_switch_times,
        reference_muscle=args.reference,
        lower_s=args.lower,
        upper_s=args.upper,
        bounds=parse_bounds(args.bounds),
        scale_s=args.scale,
        first_switch_at_zero=not args.absolute_times,
    )
    initial_state = load_initial_state(args.initial_state)
    model, posture, ramp_rate = manipulated_model(args)
    problem = SwitchTimeProblem.create(
        model,
        initial_state=initial_state,
        posture=posture,
        ramp_rate=ramp_rate,
        variables=variables,
        engine=args.engine,
    )
    if args.optimizer == "nlopt" and (args.workers != 1 or args.scheduler):
        print(
            "drake-jump optimize: note: NLopt evaluates serially in this process", file=sys.stderr
        )
    result = optimize(
        problem,
        settings,
        workers=args.workers,
        scheduler=args.scheduler,
        checkpoint=args.checkpoint,
        resume=args.resume,
        progress=not args.no_progress,
        connect_timeout_s=args.connect_timeout,
    )
    record = result_record(result)
    if args.json is not None:
        emit_json(record, args.json)
    if args.json != "-":
        print(format_summary(record))
        print(format_optimization(record))
    if result.status == "interrupted":
        print(
            "drake-jump optimize: interrupted; best result so far written"
            + (f", resume with --resume --checkpoint {args.checkpoint}" if args.checkpoint else ""),
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0


def format_optimization(record: dict) -> str:
    """The optimiser's lines of the printed summary."""
    o = record["optimization"]
    rel = o["switch_times_relative_to_first_s"]
    ramp = record["ramp_rate_per_s"]
    lines = [
        f"optimizer           {o['method']} on the {o['engine']} engine ({o['backend']}): "
        f"{o['status']}, {record['evaluations']} jumps in {record['wall_time_s']:.1f} s",
        "relative to first   " + "".join(f"{rel[m]:8.4f}" for m in MUSCLE_NAMES),
        "switch order        " + " -> ".join(o["switch_order"]),
        f"stop reason         {o['stop_reason']}",
    ]
    if ramp != "inf" and not math.isinf(float(ramp)):
        lines.append(f"ramp rate           {ramp} 1/s")
    return "\n".join(lines)
