"""``drake-jump scale``: a parameter set (YAML + SDF) scaled to a subject."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from drake_jump.cli.common import model_input, parameter_inputs
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES, SEGMENT_NAMES, load_parameters
from drake_jump.model.scaling import (
    HEIGHT_RANGE_M,
    REFERENCE_HEIGHT_M,
    Subject,
    agonist_moments,
    scale_parameters,
    write_scaled,
)
from drake_jump.sim.model import Model
from drake_jump.util.errors import InputError
from drake_jump.util.files import check_distinct, check_output_file, temporary_folder_beside


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "scale",
        help="scale the model's parameters to a subject (body mass, height, lengths, moments)",
        description=(
            "Write a parameter set (YAML and its skeleton SDF beside it, the schema of "
            "sdf/revised.yaml, loadable with --model FILE) scaled to a subject: segment "
            "masses with body mass, inertias with mass and length squared, lengths, l_OI "
            "polynomials, CE optimum and SE slack lengths with segment length, F_max by "
            "size (body mass / length) or from measured maximal isometric joint moments "
            "shared over the agonists in the reference model's proportions. Rules: "
            "drake_jump/model/scaling.py."
        ),
    )
    p.add_argument("--body-mass", type=float, required=True, metavar="KG", help="body mass, kg")
    p.add_argument(
        "--height",
        type=float,
        required=True,
        metavar="M",
        help=f"body height, m ({HEIGHT_RANGE_M[0]}-{HEIGHT_RANGE_M[1]}); every segment "
        f"scales with height / {REFERENCE_HEIGHT_M} unless --segment-lengths is given",
    )
    p.add_argument(
        "--segment-lengths",
        default=None,
        metavar="FOOT,SHANK,THIGH,HAT",
        help="measured segment lengths, m: toe-ankle, ankle-knee, knee-hip, hip-vertex",
    )
    p.add_argument(
        "--isometric-moments",
        default=None,
        metavar="ankle=NM,knee=NM,hip=NM",
        help="maximal isometric extension moments, N m (any of the three joints); F_max of "
        "the other joints' agonists by the size rule",
    )
    p.add_argument(
        "--model",
        default="revised",
        metavar="NAME|PATH",
        help="reference parameter set (default revised)",
    )
    p.add_argument(
        "--reference-height",
        type=float,
        default=REFERENCE_HEIGHT_M,
        metavar="M",
        help=f"height of the reference set's subject, m (default {REFERENCE_HEIGHT_M})",
    )
    p.add_argument("--name", default="subject", help="name of the new set (default subject)")
    p.add_argument(
        "--out", required=True, metavar="FILE.yaml", help="parameter file to write (SDF beside it)"
    )
    p.set_defaults(handler=run)


def parse_lengths(text: str | None) -> tuple[float, float, float, float] | None:
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 4:
        raise InputError(
            f"--segment-lengths {text!r}: expected 4 comma-separated lengths "
            f"({', '.join(SEGMENT_NAMES)}), got {len(parts)}"
        )
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise InputError(f"--segment-lengths {text!r}: lengths must be numbers (m)") from None
    return values  # type: ignore[return-value]


def parse_moments(text: str | None) -> dict[str, float]:
    if text is None:
        return {}
    out: dict[str, float] = {}
    for item in text.split(","):
        joint, sep, value = item.strip().partition("=")
        if not sep:
            raise InputError(
                f"--isometric-moments {item.strip()!r}: expected JOINT=NM, e.g. knee=350"
            )
        if joint not in JOINT_NAMES:
            raise InputError(
                f"--isometric-moments: unknown joint {joint!r} (use {', '.join(JOINT_NAMES)})"
            )
        if joint in out:
            raise InputError(
                f"--isometric-moments: {joint} given twice ({out[joint]:g} and {value}); "
                "give each joint once"
            )
        try:
            out[joint] = float(value)
        except ValueError:
            raise InputError(
                f"--isometric-moments {item.strip()!r}: {value!r} is not a number"
            ) from None
    return out


def run(args: argparse.Namespace) -> int:
    subject = Subject(
        body_mass=args.body_mass,
        height=args.height,
        segment_lengths=parse_lengths(args.segment_lengths),
        isometric_moments=parse_moments(args.isometric_moments),
    )
    if not (math.isfinite(args.reference_height) and args.reference_height > 0):
        raise InputError(f"--reference-height: must be > 0 m, got {args.reference_height}")
    out = Path(args.out)
    if out.suffix not in (".yaml", ".yml"):
        raise InputError(f"--out {out}: the parameter file's name must end in .yaml or .yml")
    check_output_file(out, "--out", stdout=False)
    sdf = out.with_suffix(".sdf")
    check_output_file(sdf, "--out's SDF", stdout=False)
    outputs = [("--out", out), ("--out's SDF", sdf)]
    check_distinct(outputs, [model_input(args.model)])
    reference = load_parameters(args.model)
    check_distinct(outputs, parameter_inputs(reference))
    scaled = scale_parameters(reference, subject, args.reference_height, name=args.name)
    # written and checked (loads, has its static start) in a temporary folder beside
    # the destination, then moved into place: a set without equilibrium is not left
    # (named for ``out``, so that one a killed run left is removed by the next run)
    with temporary_folder_beside(out) as folder:
        parameters = write_scaled(scaled, folder / out.name)
        model = Model(parameters)
        state = model.equilibrium()
        os.replace(folder / sdf.name, sdf)
        os.replace(folder / out.name, out)
    moments = agonist_moments(parameters)
    print(f"{out} (skeleton {out.with_suffix('.sdf')}): {parameters.description}")
    print(
        f"total mass {model.total_mass:.3f} kg; length factors "
        + ", ".join(f"{k} {v:.4f}" for k, v in scaled.length_scale.items())
    )
    print(
        "F_max (N)  "
        + "  ".join(f"{m} {parameters.muscle(m).max_isometric_force:.0f}" for m in MUSCLE_NAMES)
    )
    print(
        "agonist moments at F_max (N m)  " + ", ".join(f"{j} {v:.1f}" for j, v in moments.items())
    )
    print(
        f"static start in posture {parameters.default_posture!r}: STIM0 "
        + ", ".join(f"{v:.4f}" for v in state.stim0)
    )
    return 0
