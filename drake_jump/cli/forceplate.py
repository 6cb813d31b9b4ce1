"""``drake-jump forceplate``: the metrics of a force-plate trial, or a simulated jump as one."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from drake_jump.analysis.c3d import is_c3d, read_c3d
from drake_jump.analysis.c3d_export import simulated_c3d_bytes
from drake_jump.analysis.cmj_metrics import PHASE_COLUMNS, countermovement_metrics
from drake_jump.analysis.forceplate import (
    FLIGHT_THRESHOLD_N,
    MAX_SAMPLE_RATE_HZ,
    METRIC_COLUMNS,
    MIN_SAMPLE_RATE_HZ,
    analyse_trial,
    read_trial,
    simulated_trial,
    write_trial,
)
from drake_jump.analysis.results import load_result
from drake_jump.cli.common import add_json_argument, check_json_destination
from drake_jump.control.spec import parse_interval
from drake_jump.model.scaling import BODY_MASS_RANGE_KG
from drake_jump.util.errors import InputError
from drake_jump.util.files import (
    atomic_write_bytes,
    check_distinct,
    check_output_file,
    emit_json,
)
from drake_jump.util.records import provenance

MAX_QUIET_S = 60.0
"""Longest quiet standing before a simulated trial, s (the analysis uses at most 1 s)."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "forceplate",
        help="jump metrics of a force-plate trial, or write a simulated jump as a trial",
        description=(
            "Read a measured trial (a C3D file: its force platforms, summed, and kept per "
            "plate; or a CSV or a C3D file's text export: a time column and one "
            "or more vertical force columns, N), take body weight from quiet standing, "
            "detect the onset, take-off and landing, and print the standard metrics (jump "
            "height by impulse-momentum and by flight time, take-off velocity, peak force, "
            "time to take-off, peak power, net impulse). With --export, FILE is a result "
            "file (simulate/optimize --json) and its jump is written as a force-plate "
            "trial instead (OUT.c3d: a C3D file with the model's joints as markers). "
            "Method: drake_jump/analysis/forceplate.py, docs/measured_data.md."
        ),
    )
    p.add_argument(
        "file", metavar="FILE", help="trial (.c3d, CSV/text), or a result JSON with --export"
    )
    p.add_argument(
        "--body-mass", type=float, default=None, metavar="KG", help="default: body weight / g"
    )
    p.add_argument(
        "--quiet-phase",
        default=None,
        metavar="T0:T1",
        help="quiet-standing phase, s (default the first 0.5 s)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="N",
        help=f"flight threshold, N (default the larger of {FLIGHT_THRESHOLD_N:g} N and 5 SD "
        "of the force in quiet standing)",
    )
    p.add_argument(
        "--jump",
        choices=("sj", "cmj"),
        default=None,
        help="the kind of jump: squat (sj) or countermovement (cmj); default detected from "
        "the CM velocity (a countermovement reaches below -0.1 m/s)",
    )
    add_json_argument(p)
    p.add_argument(
        "--export",
        default=None,
        metavar="OUT.csv|OUT.c3d",
        help="write the result's jump as a trial (CSV, or C3D with markers)",
    )
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="sampling rate (1000)")
    p.add_argument("--both-legs", action="store_true", help="two plates (left, right), half each")
    p.add_argument("--no-landing", action="store_true", help="end in flight, without a landing")
    p.add_argument("--noise", type=float, default=0.0, metavar="N", help="noise SD per plate, N")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise")
    p.add_argument(
        "--quiet", type=float, default=1.0, metavar="S", help="quiet standing before, s (1)"
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if args.export is not None:
        return export(args)
    check_json_destination(args.json)
    check_distinct([("--json", args.json)], [("FILE", args.file)])
    quiet = None
    if args.quiet_phase is not None:
        try:
            quiet = parse_interval(args.quiet_phase)
        except ValueError as err:
            raise InputError(f"--quiet-phase: {err}") from None
    if args.body_mass is not None:
        low, high = BODY_MASS_RANGE_KG
        if not low <= args.body_mass <= high:
            raise InputError(
                f"--body-mass: must lie in {low:g}-{high:g} kg (a child of 1.0 m to the "
                f"heaviest athletes), got {args.body_mass:g}"
            )
    c3d = read_c3d(args.file) if is_c3d(args.file) else None
    trial = read_trial(args.file) if c3d is None else c3d.force
    analysis = analyse_trial(trial, args.body_mass, quiet, args.threshold)
    phases = countermovement_metrics(analysis, args.jump)
    m = analysis.metrics.to_dict()
    if args.json is not None:
        emit_json(
            {
                **m,
                "jump": phases.kind,
                "phases": phases.to_dict(),
                "file": str(args.file),
                "provenance": provenance("measured trial"),
            },
            args.json,
        )
    if args.json == "-":  # standard output is the JSON alone
        return 0
    print(
        f"{args.file}: {analysis.trial.time.size} samples at {analysis.trial.sample_rate:.0f} Hz; "
        f"body weight {m['body_weight_n']:.1f} N (SD {m['quiet_sd_n']:.1f} N in quiet standing)"
    )
    if c3d is not None:
        plates = ", ".join(f"{p.number} (type {p.type})" for p in c3d.plates)
        markers = (
            "markers " + ", ".join(f"{k} {v}" for k, v in c3d.markers.items())
            if c3d.angles is not None
            else f"no joint angles ({c3d.marker_problem})"
        )
        print(f"C3D: plates {plates} at {c3d.analog_rate_hz:g} Hz; {markers}")
    print(
        f"onset {m['onset_time_s']:.3f} s, take-off {m['takeoff_time_s']:.4f} s, landing "
        + ("-" if m["landing_time_s"] is None else f"{m['landing_time_s']:.4f} s")
    )
    for key, label, spec in METRIC_COLUMNS:
        value = m[key]
        print(f"  {label:28s} " + ("-" if value is None else spec.format(value)))
    kind = "countermovement jump" if phases.kind == "cmj" else "squat jump"
    how = "given" if args.jump else "detected"
    print(f"{kind} ({how}); phases by the CM velocity (docs/measured_data.md):")
    values = phases.to_dict()
    for key, label, spec in PHASE_COLUMNS:
        value = values[key]
        if value is not None:
            print(f"  {label:28s} " + spec.format(value))
    return 0


def export(args: argparse.Namespace) -> int:
    out = Path(args.export)
    check_output_file(out, "--export", stdout=False)
    check_distinct([("--export", out)], [("FILE", args.file)])
    if not MIN_SAMPLE_RATE_HZ <= args.rate <= MAX_SAMPLE_RATE_HZ:
        raise InputError(
            f"--rate: must lie in {MIN_SAMPLE_RATE_HZ:g}-{MAX_SAMPLE_RATE_HZ:g} Hz (the "
            f"analysis needs {MIN_SAMPLE_RATE_HZ:g} Hz; plates sample at 0.5-10 kHz), "
            f"got {args.rate:g}"
        )
    for value, what in ((args.quiet, "--quiet"), (args.noise, "--noise")):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{what}: must be a finite number >= 0, got {value:g}")
    if args.quiet > MAX_QUIET_S:
        raise InputError(f"--quiet: must be at most {MAX_QUIET_S:g} s, got {args.quiet:g}")
    if args.seed < 0:
        raise InputError(f"--seed: must be an integer >= 0, got {args.seed}")
    loaded = load_result(args.file)
    simulated = simulated_trial(
        loaded.result,
        rate_hz=args.rate,
        quiet_s=args.quiet,
        landing=not args.no_landing,
        both_legs=args.both_legs,
        noise_n=args.noise,
        seed=args.seed,
    )
    comment = (
        f"drake_jump simulated force-plate trial of {args.file} (model {loaded.result.model}): "
        f"{args.rate:g} Hz, quiet standing {args.quiet:g} s at M g, push-off from t = 0, "
        f"take-off at {simulated.takeoff_time_s:.6f} s, flight 2 v_TO / g"
        + ("" if args.no_landing else ", landing")
        + (f", noise SD {args.noise:g} N (seed {args.seed})" if args.noise else "")
        + f"\nbody mass {simulated.body_mass_kg:.4f} kg; CM rise from take-off to apex "
        f"{simulated.rise_after_takeoff_m:.5f} m"
    )
    if out.suffix.lower() == ".c3d":
        options = {"quiet_s": args.quiet, "landing": not args.no_landing}
        options |= {"both_legs": args.both_legs, "noise_n": args.noise, "seed": args.seed}
        if args.rate % 5:
            raise InputError(f"--rate: a C3D export needs a multiple of 5 Hz, got {args.rate:g}")
        data = simulated_c3d_bytes(loaded.result, None, args.rate, args.rate / 5, **options)
        atomic_write_bytes(out, data)
    else:
        write_trial(simulated.trial, out, comment)
    print(
        f"{out}: {simulated.trial.time.size} samples at {args.rate:g} Hz "
        f"(take-off at {simulated.takeoff_time_s:.4f} s, rise after take-off "
        f"{simulated.rise_after_takeoff_m:.4f} m)"
    )
    return 0
