"""``drake-jump study``: run a built-in or user study and write its folder."""

from __future__ import annotations

import argparse

from drake_jump.cli.common import add_json_argument, emit_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "study",
        help="run a study (conditions x control) and write its report folder",
        description="Run a study: each condition's manipulations, its control optimised, "
        "reused or given, the optimal jumps simulated, compared and reported. NAME is a "
        "built-in study (strengthening, gastrocnemius, compliance, squat-depth; and "
        "countermovement, which has its own runner: drake-jump countermovement study) or a "
        "YAML study file.",
    )
    p.add_argument("study", metavar="NAME|FILE")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="study folder to write (default: results/NAME)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes on this machine (default: all cores)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler (tcp://host:8786) instead of local processes",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of every optimisation")
    p.add_argument(
        "--max-evaluations",
        type=int,
        default=None,
        metavar="N",
        help="budget of jumps per optimisation",
    )
    p.add_argument(
        "--fast",
        action="store_true",
        help="small budgets, no animation or 3-D replay (also DRAKE_JUMP_FAST=1)",
    )
    p.add_argument("--no-animation", action="store_true", help="skip the GIF animation")
    p.add_argument("--no-replay", action="store_true", help="skip the Meshcat 3-D replay")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_json_argument(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import os
    from dataclasses import replace
    from pathlib import Path

    from drake_jump.studies.format import load_study
    from drake_jump.studies.runner import StudyOptions, fast_mode, findings, run_study
    from drake_jump.util.errors import InputError

    if args.workers is not None and args.scheduler is not None:
        raise InputError("give either --workers or --scheduler, not both")
    if args.study == "countermovement":  # SJ vs CMJ (issue 6): not a study file
        from drake_jump.cli.countermovement import run_builtin_study

        return run_builtin_study(args)
    study = load_study(args.study)
    options = StudyOptions.fast() if (args.fast or fast_mode()) else StudyOptions()
    optimizer = options.optimizer
    if args.max_evaluations is not None:
        optimizer = replace(optimizer, max_evaluations=args.max_evaluations)
    optimizer = replace(optimizer, seed=args.seed)  # validated by OptimizerSettings
    options = replace(
        options,
        optimizer=optimizer,
        workers=args.workers if args.workers is not None else (os.cpu_count() or 1),
        scheduler=args.scheduler,
        animation=options.animation and not args.no_animation,
        replay=options.replay and not args.no_replay,
        progress=not args.no_progress,
    )
    out = Path(args.out) if args.out is not None else Path("results") / study.name
    if out.parent.exists() and not out.parent.is_dir():
        raise InputError(f"{out.parent}: is not a folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    outcome = run_study(study, out, options)
    if args.json is not None:
        emit_json(outcome.summaries(), args.json)
    if args.json != "-":
        print((out / "summary.md").read_text())
        for line in findings(outcome):
            print("- " + line.replace("**", ""))
        print(f"\nstudy folder: {out}  (open {out / 'index.html'})")
    return 0
