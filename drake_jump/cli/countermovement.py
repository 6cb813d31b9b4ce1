"""``drake-jump countermovement``: countermovement jumps from upright standing.

Three actions, all with the heel contact switched on:

- ``simulate``: one countermovement jump with given switch-off and switch-on times;
- ``optimize``: the twelve times of maximal apex height (CMA-ES / NLopt, workers or a
  Dask scheduler, checkpoints), as ``drake-jump optimize`` does for the squat jump;
- ``study``: the built-in study ``countermovement`` (squat jump versus countermovement
  jump for a series of dSTIM/dt values), written to a report folder.
"""

from __future__ import annotations

import argparse
import math
import sys

from drake_jump.cli.common import (
    add_json_argument,
    emit_json,
    format_summary,
    load_initial_state,
    parse_ramp_rate,
    parse_switch_times,
)
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.util.errors import InputError

EXIT_INTERRUPTED = 130


def _parse_rates(text: str) -> list[float]:
    out = []
    for part in text.split(","):
        try:
            out.append(parse_ramp_rate(part.strip()))
        except argparse.ArgumentTypeError as err:
            raise argparse.ArgumentTypeError(f"dSTIM/dt {part!r}: {err}") from None
    return out


def _parse_interval(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI in s, got {text!r}") from None


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        default="revised",
        metavar="NAME|PATH",
        help="parameter set: revised (default), original, or a YAML file; the heel "
        "contact is switched on",
    )
    p.add_argument(
        "--posture",
        default=None,
        metavar="NAME|P1,P2,P3,P4",
        help="standing posture: a name of the set or four segment angles, rad (default: standing)",
    )
    p.add_argument(
        "--initial-state",
        default=None,
        metavar="FILE",
        help="YAML with posture_phi, stim0, lce_rel0, gamma0 (default: the standing "
        "equilibrium of the posture)",
    )
    p.add_argument(
        "--rate",
        type=parse_ramp_rate,
        default=math.inf,
        metavar="R|inf",
        help="dSTIM/dt after a switch-off and a switch-on, 1/s (default inf: instant)",
    )
    p.add_argument(
        "--rise-rate",
        type=parse_ramp_rate,
        default=None,
        metavar="R|inf",
        help="dSTIM/dt after the switch-on, if it differs from --rate",
    )
    p.add_argument(
        "--minimum-stimulation",
        type=float,
        default=0.0,
        metavar="STIM",
        help="STIM level after a switch-off (default 0)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    from drake_jump.ocp.optimize import DEFAULT_MAX_EVALUATIONS, METHODS, CmaesSettings

    p = sub.add_parser(
        "countermovement",
        help="countermovement jumps from standing (heel contact on): simulate, optimise, study",
        description="Countermovement jumps: from upright standing at rest each MTC is "
        "switched off (STIM drops) and later on (STIM rises to maximal).",
    )
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")

    s = actions.add_parser("simulate", help="simulate one countermovement jump")
    _common(s)
    s.add_argument(
        "--off-times",
        type=parse_switch_times,
        required=True,
        metavar="T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM",
        help="switch-off time of each MTC, s",
    )
    s.add_argument(
        "--on-times",
        type=parse_switch_times,
        required=True,
        metavar="T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM",
        help="switch-on time of each MTC, s (not before its switch-off)",
    )
    s.add_argument("--max-time", type=float, default=2.0, help="give up after this many s")
    add_json_argument(s)
    s.set_defaults(handler=run_simulate)

    o = actions.add_parser("optimize", help="the twelve times of maximal apex height")
    _common(o)
    o.add_argument("--optimizer", choices=METHODS, default="cmaes")
    o.add_argument("--seed", type=int, default=0)
    where = o.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=1, metavar="N")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS")
    o.add_argument("--max-evaluations", type=int, default=DEFAULT_MAX_EVALUATIONS, metavar="N")
    o.add_argument("--popsize", type=int, default=CmaesSettings.popsize)
    o.add_argument(
        "--off-bounds",
        type=_parse_interval,
        default=None,
        metavar="LO:HI",
        help="bounds of every switch-off time, s (default 0:0.3)",
    )
    o.add_argument(
        "--on-delay-bounds",
        type=_parse_interval,
        default=None,
        metavar="LO:HI",
        help="bounds of every on-delay (switch-on minus switch-off), s (default 0:0.6)",
    )
    o.add_argument(
        "--bounds",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="bounds of one variable (repeatable), e.g. GAS.on_delay=0.1:0.4",
    )
    o.add_argument("--engine", choices=("compiled", "diagram"), default=None)
    _depth_argument(o)
    o.add_argument("--checkpoint", default=None, metavar="FILE")
    o.add_argument("--resume", action="store_true")
    o.add_argument("--no-progress", action="store_true")
    add_json_argument(o)
    o.set_defaults(handler=run_optimize)

    t = actions.add_parser("study", help="the built-in study: squat vs countermovement jump")
    t.add_argument("--out", required=True, metavar="DIR", help="report folder to write")
    t.add_argument("--model", default="revised", metavar="NAME|PATH")
    t.add_argument(
        "--rates",
        type=_parse_rates,
        default=None,
        metavar="R1,R2,...",
        help="dSTIM/dt values, 1/s, inf for instant (default inf,10,5,2.5; fast: inf,5)",
    )
    t.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="N",
        help="jumps per optimisation (default 6000; fast: 16)",
    )
    t.add_argument("--popsize", type=int, default=None)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--workers", type=int, default=1, metavar="N")
    t.add_argument(
        "--squat-start",
        choices=("lowest", "squat"),
        default="lowest",
        help="SJ start: the CMJ's lowest posture (default) or the squat posture",
    )
    t.add_argument(
        "--fast", action="store_true", help="small budgets and two rates (also: DRAKE_JUMP_FAST=1)"
    )
    t.add_argument("--formats", default="png", metavar="png,svg,pdf")
    _depth_argument(t)
    t.set_defaults(handler=run_study)


def _depth_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--minimum-cm-height",
        default="squat",
        metavar="M|POSTURE|none",
        help="lowest CM height the countermovement may reach: metres, a posture name (its "
        "CM height at rest) or none (default: squat)",
    )


def _depth(text: str):
    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _model(args):
    from drake_jump.control.countermovement import load_countermovement_model

    return load_countermovement_model(args.model)


def _posture(text: str | None):
    if text is None or "," not in text:
        return text
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"--posture {text!r}: expected a name or four numbers (rad)") from None
    if len(values) != 4:
        raise InputError(f"--posture {text!r}: expected four segment angles, got {len(values)}")
    return values


def run_simulate(args: argparse.Namespace) -> int:
    from drake_jump.control.countermovement import CountermovementControl, simulate_countermovement

    control = CountermovementControl.create(
        args.off_times,
        args.on_times,
        drop_rate=args.rate,
        rise_rate=args.rise_rate,
        minimum_stimulation=args.minimum_stimulation,
    )
    initial_state = load_initial_state(args.initial_state)
    model = _model(args)
    result = simulate_countermovement(
        model,
        control,
        initial_state=initial_state,
        posture=_posture(args.posture),
        max_time=args.max_time,
    )
    if args.json is not None:
        emit_json(result.record(), args.json)
    if args.json != "-":
        print(format_summary(result.summary))
        print(format_countermovement(result.summary))
    return 0


def format_countermovement(summary: dict) -> str:
    """The countermovement lines of the printed summary."""
    c = summary["control"]
    q = summary["active_state_at_start_of_shortening"]
    return "\n".join(
        [
            "switch-off (s)      " + "".join(f"{c['off_times_s'][m]:8.4f}" for m in MUSCLE_NAMES),
            "switch-on (s)       " + "".join(f"{c['on_times_s'][m]:8.4f}" for m in MUSCLE_NAMES),
            "q at shortening     " + "".join(f"{q[m]:8.3f}" for m in MUSCLE_NAMES),
            f"lowest CM           {summary['lowest_cm_height_m']:.4f} m at "
            f"{summary['lowest_cm_time_s']:.4f} s "
            f"(depth {summary['countermovement_depth_m']:.4f} m)",
            f"heel                {summary['initial_heel_force_N']:.0f} N at the start, off at "
            + (
                f"{summary['heel_off_time_s']:.4f} s"
                if summary["heel_off_time_s"] is not None
                else "-"
            )
            + f", work {summary['heel_work_J']:.3f} J",
            f"dSTIM/dt            drop {c['drop_rate_per_s']}, rise {c['rise_rate_per_s']} 1/s",
        ]
    )


def _variable_bounds(items: list[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for item in items:
        name, sep, rest = item.partition("=")
        if not sep:
            raise InputError(f"--bounds {item!r}: expected NAME=LO:HI, e.g. GAS.on_delay=0.1:0.4")
        try:
            out[name] = _parse_interval(rest)
        except argparse.ArgumentTypeError as err:
            raise InputError(f"--bounds {item!r}: {err}") from None
    return out


def run_optimize(args: argparse.Namespace) -> int:
    from drake_jump.ocp.countermovement import (
        DEFAULT_OFF_BOUNDS_S,
        DEFAULT_ON_DELAY_BOUNDS_S,
        CountermovementProblem,
        CountermovementVariables,
        countermovement_record,
        optimize_countermovement,
    )
    from drake_jump.ocp.optimize import CmaesSettings, OptimizerSettings

    if args.resume and args.checkpoint is None:
        raise InputError("--resume needs --checkpoint FILE")
    settings = OptimizerSettings(
        method=args.optimizer,
        seed=args.seed,
        max_evaluations=args.max_evaluations,
        cmaes=CmaesSettings(popsize=args.popsize),
    )
    variables = CountermovementVariables.create(
        off_bounds_s=args.off_bounds or DEFAULT_OFF_BOUNDS_S,
        on_delay_bounds_s=args.on_delay_bounds or DEFAULT_ON_DELAY_BOUNDS_S,
        bounds=_variable_bounds(args.bounds),
    )
    model = _model(args)
    problem = CountermovementProblem.create(
        model,
        initial_state=load_initial_state(args.initial_state),
        posture=_posture(args.posture),
        drop_rate=args.rate,
        rise_rate=args.rise_rate,
        minimum_stimulation=args.minimum_stimulation,
        variables=variables,
        engine=args.engine,
        minimum_cm_height=_depth(args.minimum_cm_height),
    )
    result = optimize_countermovement(
        problem,
        settings,
        workers=args.workers,
        scheduler=args.scheduler,
        checkpoint=args.checkpoint,
        resume=args.resume,
        progress=not args.no_progress,
    )
    record, jump = countermovement_record(result)
    if args.json is not None:
        emit_json(record, args.json)
    if args.json != "-":
        print(format_summary(jump.summary))
        print(format_countermovement(jump.summary))
        o = record["optimization"]
        print(
            f"optimizer           {o['method']} on the {o['engine']} engine "
            f"({o['backend']}): {o['status']}, {o['evaluations']} jumps in "
            f"{o['wall_time_s']:.1f} s"
        )
    if result.status == "interrupted":
        print(
            "drake-jump countermovement optimize: interrupted; best result so far written",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0


def run_study(args: argparse.Namespace) -> int:
    from drake_jump.studies.countermovement import (
        CountermovementStudySettings,
        run_countermovement_study,
    )

    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    if not formats or any(f not in ("png", "svg", "pdf") for f in formats):
        raise InputError(f"--formats: choose from png, svg, pdf; got {args.formats!r}")
    options = {
        "model": args.model,
        "workers": args.workers,
        "squat_start": args.squat_start,
        "formats": formats,
        "minimum_cm_height": _depth(args.minimum_cm_height),
    }
    if args.rates is not None:
        options["rates_per_s"] = tuple(args.rates)
    settings = CountermovementStudySettings.create(
        fast=True if args.fast else None,
        budget=args.budget,
        popsize=args.popsize,
        seed=args.seed,
        **options,
    )
    study = run_countermovement_study(
        args.out, settings, progress=lambda line: print(line, file=sys.stderr)
    )
    for c in study.comparisons:
        print(c.explanation())
    print(f"report: {study.folder / 'index.md'}")
    return 0


def run_builtin_study(args: argparse.Namespace) -> int:
    """``drake-jump study countermovement``: the study with the options of
    ``drake-jump study`` (--out, --workers, --seed, --max-evaluations, --fast, --json)."""
    import os
    from pathlib import Path

    from drake_jump.studies.countermovement import (
        CountermovementStudySettings,
        run_countermovement_study,
    )

    if args.scheduler is not None:
        raise InputError(
            "study countermovement: --scheduler is not supported; use --workers "
            "(or drake-jump countermovement optimize --scheduler for one optimisation)"
        )
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    settings = CountermovementStudySettings.create(
        fast=True if args.fast else None,
        budget=args.max_evaluations,
        seed=args.seed,
        workers=workers,
    )
    out = Path(args.out) if args.out is not None else Path("results") / "countermovement"
    out.parent.mkdir(parents=True, exist_ok=True)
    progress = None if args.no_progress else (lambda line: print(line, file=sys.stderr))
    study = run_countermovement_study(out, settings, progress=progress)
    if args.json is not None:
        emit_json({"study": "countermovement", "table": study.table()}, args.json)
    if args.json != "-":
        for c in study.comparisons:
            print("- " + c.explanation())
        print(f"\nstudy folder: {study.folder}  (open {study.folder / 'index.md'})")
    return 0
