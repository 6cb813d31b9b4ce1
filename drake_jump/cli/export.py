"""``drake-jump export opensim``: the jumper as an OpenSim model, and a jump for OpenSim."""

from __future__ import annotations

import argparse
from pathlib import Path

from drake_jump.analysis.bookkeeping import model_for
from drake_jump.analysis.report import load_result
from drake_jump.cli.common import model_input, parameter_inputs, parse_posture
from drake_jump.export.opensim import jump_file_names, to_opensim, write_opensim_jump
from drake_jump.model.manipulations import apply_manipulations
from drake_jump.model.params import load_parameters
from drake_jump.sim.model import Model, manipulated_model
from drake_jump.util.errors import InputError
from drake_jump.util.files import check_distinct, check_output_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export the jumper to other tools (OpenSim)",
        description="Export the jumper to other tools.",
    )
    tools = p.add_subparsers(dest="tool", required=True, metavar="TOOL")
    o = tools.add_parser(
        "opensim",
        help="the jumper as an OpenSim 4.6 model (.osim), optionally with a jump to replay",
        description=(
            "Write the jumper as an OpenSim 4.6 model: the four bodies, pin joints toe, "
            "ankle, knee and hip (coordinates q_toe..q_hip, the posture's values as "
            "defaults) and the six MTCs as DeGrooteFregly2016Muscles whose paths reproduce "
            "drake_jump's length polynomials exactly. With --jump, also the jump's "
            "coordinates (OUT_coordinates.mot), STIM (OUT_excitations.sto), active state "
            "(OUT_activations.sto) and the toe's ground reaction (OUT_grf.mot with "
            "OUT_external_loads.xml). Needs pip install drake_jump[opensim]."
        ),
    )
    o.add_argument(
        "--model",
        default=None,
        metavar="NAME|PATH",
        help="parameter set: revised (default), original, or a YAML file",
    )
    o.add_argument(
        "--manipulation",
        action="append",
        default=[],
        metavar="TEXT",
        help="manipulate the model (repeatable), as for simulate",
    )
    o.add_argument(
        "--posture",
        default=None,
        metavar="NAME|P1,P2,P3,P4",
        help="the coordinates' default values: a posture of the set or four segment angles "
        "(default: the set's default posture; with --jump, the jump's start)",
    )
    o.add_argument(
        "--jump",
        default=None,
        metavar="RESULT.json",
        help="a result file (simulate/optimize --json): export its model and its jump",
    )
    o.add_argument("--out", required=True, metavar="FILE.osim", help="model file to write")
    o.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    check_output_file(out, "the OpenSim model", stdout=False)
    stem = out.with_suffix("")
    outputs = [("--out", out)]
    if args.jump is not None:
        for kind, where in jump_file_names(stem).items():
            check_output_file(where, "the OpenSim jump", stdout=False)
            outputs.append((f"--out's {kind} file", where))
    check_distinct(outputs, [("--jump", args.jump), model_input(args.model)])
    if args.jump is not None:
        if args.model is not None or args.manipulation:
            raise InputError("--jump brings its own model: drop --model and --manipulation")
        loaded = load_result(args.jump)
        result = loaded.result
        model = model_for(result)
        posture = parse_posture(args.posture) or list(result.initial_state.posture_phi)
    else:
        parameters = load_parameters(args.model or "revised")
        if args.manipulation:
            model = manipulated_model(apply_manipulations(parameters, args.manipulation))
        else:
            model = Model(parameters)
        check_distinct(outputs, parameter_inputs(parameters))
        posture = parse_posture(args.posture)
        result = None
    written = [to_opensim(model, out, posture)]
    if result is not None:
        written += list(write_opensim_jump(result, stem).values())
    for path in written:
        print(f"wrote {path}")
    return 0
