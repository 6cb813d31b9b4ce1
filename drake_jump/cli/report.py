"""``drake-jump report``: figures, work and energy tables and an index page from results."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from drake_jump.analysis.c3d import read_c3d
from drake_jump.analysis.figures import MIN_STICK_INTERVAL
from drake_jump.analysis.forceplate import (
    JointAngleTrial,
    analyse_trial,
    is_joint_angle_text,
    parse_joint_angles,
    parse_trial,
    read_text,
)
from drake_jump.analysis.report import FIGURES, MANIFEST, write_report
from drake_jump.analysis.results import load_result
from drake_jump.util.errors import InputError
from drake_jump.util.files import (
    check_distinct,
    check_folder_destination,
    resolved,
    write_folder_or_recover,
)

TRIAL_SUFFIXES = (".csv", ".txt", ".tsv", ".c3d")
"""File endings of force-plate trials among the report's arguments."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="write figures, work and energy tables and an index page for result files",
        description=(
            "Analyse one or more result files (from 'drake-jump simulate --json' or "
            "'drake-jump optimize', of any stimulation family) side by side: stick diagrams, "
            "per-MTC curves against CE length, time series aligned at take-off, work per "
            "MTC, energies and efficacy, an animation and a 3-D replay. A simulation is "
            "re-run from the file's inputs when its time series are not stored. The folder "
            "is written complete or not at all."
        ),
    )
    p.add_argument(
        "results",
        nargs="+",
        metavar="[NAME=]RESULT.json",
        help="result files; the condition's name is NAME or else the file's stem; a "
        "force-plate trial (NAME=FILE.c3d, or .csv, .txt, .tsv: time and vertical force) is "
        "shown beside the simulated jumps (GRF aligned at take-off, both sets of metrics); one "
        "with columns time, ankle, knee, hip (deg), or a C3D file with the minimal marker set "
        "(docs/measured_data.md), is overlaid on the joint angles",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="report folder to write")
    p.add_argument("--title", default="drake_jump report", help="title of the index page")
    p.add_argument(
        "--formats",
        default="png,svg",
        metavar="FMT[,FMT]",
        help="figure formats, comma-separated: png, svg, pdf (default png,svg)",
    )
    p.add_argument(
        "--figures",
        default=None,
        metavar="NAME[,NAME]",
        help="figures to draw: stick, muscles, time_series, work, energy (default all)",
    )
    p.add_argument("--no-animation", action="store_true", help="skip the GIF of the push-off")
    p.add_argument("--no-replay", action="store_true", help="skip the Meshcat 3-D replays")
    p.add_argument(
        "--interval",
        type=float,
        default=None,
        metavar="S",
        help="time between the stick figures, s (default 0.05)",
    )
    p.set_defaults(handler=run)


def condition_names(items: list[str]) -> list[tuple[str, str]]:
    """(name, path) per argument ``NAME=PATH`` or ``PATH``; repeated names get a suffix."""
    out, seen = [], set()
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or Path(item).exists():
            name, path = Path(item).stem, item
        base, k = name, 2
        while name in seen:
            name, k = f"{base}_{k}", k + 1
        seen.add(name)
        out.append((name, path))
    return out


def run(args: argparse.Namespace) -> int:
    if args.interval is not None and not MIN_STICK_INTERVAL <= args.interval < math.inf:
        raise InputError(
            f"--interval: must be at least {MIN_STICK_INTERVAL:g} s (one stick figure per "
            f"integrator step) and finite, got {args.interval:g}"
        )
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    figures = FIGURES if args.figures is None else [f.strip() for f in args.figures.split(",")]
    out = resolved(args.out)  # "." has no name for a recovered copy
    check_folder_destination(out, MANIFEST, "drake_jump report")
    names = condition_names(args.results)
    inputs = [(item, path) for item, (_, path) in zip(args.results, names, strict=True)]
    check_distinct([("--out", out)], inputs)
    measured = {}
    for name, path in names:
        if Path(path).suffix.lower() == ".c3d":
            c3d = read_c3d(path)
            measured[name] = analyse_trial(c3d.force)
            if c3d.angles is not None:
                measured[f"{name} angles"] = c3d.angles
        elif Path(path).suffix.lower() in TRIAL_SUFFIXES:
            text = read_text(path)
            measured[name] = (
                parse_joint_angles(text, path)
                if is_joint_angle_text(text)
                else analyse_trial(parse_trial(text, path))
            )
    loaded = {name: load_result(path) for name, path in names if name not in measured}
    if not loaded:
        raise InputError("a report needs at least one result file beside measured trials")
    report = write_folder_or_recover(
        out,
        lambda out: write_report(
            loaded,
            out,
            title=args.title,
            formats=formats,
            animation=not args.no_animation,
            replay=not args.no_replay,
            stick_interval=args.interval,
            figure_names=figures,
            measured=measured,
        ),
        "report folder",
    )
    for name, item in loaded.items():
        how = "re-simulated" if item.rerun else "stored time series"
        apex = item.result.summary["apex_height_m"]
        diff = item.apex_difference_m
        extra = f", {diff:+.2g} m from the file's" if diff is not None and item.rerun else ""
        print(f"{name}: {item.path} ({how}; apex {apex:.4f} m{extra})")
    for name, a in measured.items():
        if isinstance(a, JointAngleTrial):
            print(f"{name}: {a.source} (measured joint angles)")
            continue
        m = a.metrics
        print(
            f"{name}: {a.trial.source} (measured; height by impulse "
            f"{m.jump_height_impulse_m:.4f} m, "
            f"take-off velocity {m.takeoff_velocity_m_s:.3f} m/s)"
        )
    print(f"report: {report.index} ({len(report.files)} files)")
    return 0
