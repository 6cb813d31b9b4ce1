"""``drake-jump fit``: a parameter set scaled to an athlete and fitted to their measured jump."""

from __future__ import annotations

import argparse
import itertools
import os
from pathlib import Path

from drake_jump.cli.common import add_json_argument, check_json_destination, model_input
from drake_jump.model.params import load_parameters
from drake_jump.model.scaling import BODY_MASS_RANGE_KG, REFERENCE_HEIGHT_M, write_scaled
from drake_jump.studies.athlete import CONTROLS, PROPERTY_SETS, TARGETS, fit_athlete
from drake_jump.util.errors import InputError
from drake_jump.util.files import (
    check_distinct,
    check_output_file,
    emit_json,
    temporary_folder_beside,
)
from drake_jump.util.records import provenance

MAX_BUDGET = 200
"""Most residual evaluations of one fit."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fit",
        help="scale the model to an athlete and fit a few properties to their measured jump",
        description=(
            "Read a measured trial (C3D or CSV), scale the reference set to the athlete "
            "(body mass from the trial unless given, height), then fit a small property set "
            "(one F_max factor, per joint, or F_max and SE compliance) so that the model's "
            "jump of the trial's kind (squat or countermovement) matches the measured jump "
            "height (and, with --match, time to take-off and peak force). Writes the fitted "
            "set (YAML + SDF, loadable with --model FILE) and prints the factors, residuals "
            "and sensitivities. Method: drake_jump/studies/athlete.py, docs/measured_data.md."
        ),
    )
    p.add_argument("trial", metavar="TRIAL", help="measured trial (.c3d, CSV)")
    p.add_argument(
        "--body-mass", type=float, default=None, metavar="KG", help="default: body weight / g"
    )
    p.add_argument(
        "--height",
        type=float,
        default=REFERENCE_HEIGHT_M,
        metavar="M",
        help=f"body height, m (default {REFERENCE_HEIGHT_M}, the reference's)",
    )
    p.add_argument("--jump", choices=("sj", "cmj"), default=None, help="default: detected")
    p.add_argument(
        "--properties",
        choices=tuple(PROPERTY_SETS),
        default="fmax",
        help="property set to fit (default fmax: one factor on every F_max)",
    )
    p.add_argument(
        "--match",
        default="height",
        metavar="NAME[,NAME]",
        help=f"targets, from {', '.join(TARGETS)} (default height)",
    )
    p.add_argument(
        "--control",
        choices=CONTROLS,
        default="optimised",
        help="the model's jump: re-optimised for every candidate (default; the studies' "
        "fast settings) or one fixed control (run A, or the countermovement default)",
    )
    p.add_argument(
        "--budget",
        type=int,
        default=30,
        metavar="N",
        help="most evaluations of the least-squares residuals (default 30; each "
        "finite-difference Jacobian adds one model jump per property)",
    )
    p.add_argument(
        "--model", default="revised", metavar="NAME|PATH", help="reference set (default revised)"
    )
    p.add_argument("--name", default="subject", help="name of the new set (default subject)")
    add_json_argument(p)
    p.add_argument(
        "--out", required=True, metavar="FILE.yaml", help="parameter file to write (SDF beside it)"
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    check_json_destination(args.json)
    out = Path(args.out)
    if out.suffix not in (".yaml", ".yml"):
        raise InputError(f"--out {out}: the parameter file's name must end in .yaml or .yml")
    check_output_file(out, "--out", stdout=False)
    sdf = out.with_suffix(".sdf")
    check_output_file(sdf, "--out's SDF", stdout=False)
    outputs = [("--out", out), ("--out's SDF", sdf), ("--json", args.json)]
    check_distinct(outputs, [("TRIAL", args.trial), model_input(args.model)])
    if args.body_mass is not None:
        low, high = BODY_MASS_RANGE_KG
        if not low <= args.body_mass <= high:
            raise InputError(
                f"--body-mass: must lie in {low:g}-{high:g} kg, got {args.body_mass:g}"
            )
    if not 1 <= args.budget <= MAX_BUDGET:
        raise InputError(f"--budget: must lie in 1-{MAX_BUDGET}, got {args.budget}")
    match = [m.strip() for m in args.match.split(",") if m.strip()]
    unknown = [m for m in match if m not in TARGETS]
    if not match or unknown:
        raise InputError(f"--match: choose from {', '.join(TARGETS)}, got {args.match!r}")
    reference = load_parameters(args.model)
    with temporary_folder_beside(out) as folder:
        counter = itertools.count()

        def loadable(scaled):
            return write_scaled(scaled, folder / f"candidate{next(counter)}.yaml")

        fitted = fit_athlete(
            args.trial,
            reference,
            body_mass=args.body_mass,
            height=args.height,
            kind=args.jump,
            properties=args.properties,
            match=match,
            control=args.control,
            scaled_parameters=loadable,
            max_evaluations=args.budget,
        )
        parameters = write_scaled(fitted.fitted_set(args.name), folder / out.name)
        os.replace(folder / sdf.name, sdf)
        os.replace(folder / out.name, out)
    fit = fitted.fit
    if args.json is not None:
        emit_json(
            {
                "trial": str(args.trial),
                "out": str(out),
                "jump": fitted.measured.kind,
                "body_mass_kg": fitted.subject.body_mass,
                "height_m": fitted.subject.height,
                "control": fitted.control,
                **fit.to_dict(),
                "provenance": provenance("fitted subject"),
            },
            args.json,
        )
    if args.json == "-":
        return 0
    kind = "countermovement jump" if fitted.measured.kind == "cmj" else "squat jump"
    print(
        f"{args.trial}: {kind}, body mass {fitted.subject.body_mass:.1f} kg, height "
        f"{fitted.subject.height:.2f} m; {fit.evaluations} model jumps ({fitted.control} "
        f"control, each {'an optimisation' if fitted.control == 'optimised' else 'one simulation'}"
        f"); {fit.message}"
    )
    for prop in fit.properties:
        print(f"  {prop.name:14s} x{fit.factors[prop.name]:.4f}  ({', '.join(prop.paths)})")
    for target in fit.targets:
        name = target.name
        print(
            f"  {name:26s} measured {target.value:.4g}, model {fit.predictions[name]:.4g} "
            f"(residual {100 * fit.residuals[name]:+.2f} %); elasticity "
            + ", ".join(f"{p} {v:+.2f}" for p, v in fit.elasticities[name].items())
        )
    for prop, row in fit.target_sensitivity.items():
        print(
            f"  1 % on a target moves {prop} by "
            + ", ".join(f"{v:+.2f} % ({t})" for t, v in row.items())
        )
    print(f"{out} (skeleton {sdf}): {parameters.description}")
    return 0
