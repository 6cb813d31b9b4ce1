"""``drake-jump study``: run a built-in or user study and write its folder.

A study file names the stimulation family of each condition (``control: {optimise:
{family: countermovement, ...}}``); the built-in study ``countermovement`` (squat versus
countermovement jumps) is one such file, also run by ``drake-jump countermovement study``.
"""

from __future__ import annotations

import argparse
import sys

from drake_jump.cli.common import (
    COMMAND_LINE,
    EXIT_INTERRUPTED,
    add_json_argument,
    add_optimizer_options,
    add_run_options,
    flag_named,
    optimizer_options,
)
from drake_jump.studies.format import BUILTIN_STUDIES
from drake_jump.studies.runner import study_command
from drake_jump.studies.sweep import BUILTIN_SWEEPS, DEFAULT_MAX_POINTS, is_sweep, sweep_command
from drake_jump.util.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "study",
        help="run a study (conditions x control) and write its report folder",
        description="Run a study: each condition's manipulations, its control (of any "
        "stimulation family) optimised, reused or given, the optimal jumps simulated, "
        "compared and reported. NAME is a built-in study ("
        + ", ".join(BUILTIN_STUDIES)
        + "), a built-in sweep ("
        + ", ".join(BUILTIN_SWEEPS)
        + ") or a YAML study file; a file with a sweep: section is a sensitivity sweep, "
        "each point stored in DIR/sweep.sqlite as it finishes (run again to resume).",
    )
    p.add_argument("study", metavar="NAME|FILE")
    add_arguments(p)


def add_builtin_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    """The options of ``drake-jump study NAME`` for a parser of the built-in study
    ``name`` (an alias such as ``drake-jump countermovement study``)."""
    add_arguments(parser)
    parser.set_defaults(study=name)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``study`` (and its handler)."""
    p = parser
    p.add_argument(
        "--out", default=None, metavar="DIR", help="study folder to write (default: results/NAME)"
    )
    add_run_options(p, workers_default=None, workers_default_text="all cores; 1 with --fast")
    p.add_argument(
        "--fast",
        action="store_true",
        help="the study's small budgets, no animation or 3-D replay (also DRAKE_JUMP_FAST=1)",
    )
    p.add_argument("--no-animation", action="store_true", help="skip the GIF animation")
    p.add_argument("--no-replay", action="store_true", help="skip the Meshcat 3-D replay")
    p.add_argument(
        "--max-points",
        type=int,
        default=DEFAULT_MAX_POINTS,
        metavar="N",
        help=f"run a sweep of at most N points (default {DEFAULT_MAX_POINTS}; the count is "
        "printed before the first one)",
    )
    add_json_argument(p)
    add_optimizer_options(p, default_note="default: the study file's")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    shared = {
        "workers": args.workers,
        "scheduler": args.scheduler,
        "connect_timeout_s": args.connect_timeout,
        "settings": optimizer_options(args),
        "settings_where": COMMAND_LINE,
        "fast": True if args.fast else None,
        "progress": args.progress,
        "json": args.json,
    }
    try:
        if is_sweep(args.study):
            sweep_command(args.study, args.out, max_points=args.max_points, **shared)
            return 0
        outcome = study_command(
            args.study,
            args.out,
            animation=not args.no_animation,
            replay=not args.no_replay,
            **shared,
        )
    except InputError as err:
        raise flag_named(err) from None
    if outcome.interrupted:  # Ctrl-C or SIGTERM: the finished conditions are written
        print(
            f"drake-jump study: interrupted; the finished conditions written to {outcome.out_dir}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0
