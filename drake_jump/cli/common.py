"""Arguments and output helpers shared by the sub-commands.

The options every jump has (parameter set, manipulations, start, output) are here; the
options of one stimulation family (its times and rates) are in
:mod:`drake_jump.cli.families`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any, NoReturn

from drake_jump.control.base import Control
from drake_jump.control.spec import parse_interval
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.manipulations import apply_manipulations, normalise_manipulations
from drake_jump.model.params import (
    BUILTIN_SETS,
    MUSCLE_NAMES,
    ModelParameters,
    load_parameters,
    read_yaml,
    skeleton_file,
)
from drake_jump.model.resources import model_directory
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.ocp.parallel import DEFAULT_CONNECT_TIMEOUT_S
from drake_jump.sim.model import Model, manipulated_model
from drake_jump.studies.schema import OptimizerEntry, optimizer_settings
from drake_jump.util.errors import DrakeJumpError, InputError
from drake_jump.util.files import Named, check_output_file
from drake_jump.util.schema import add_options, given_options, option_flag

EXIT_USAGE = 2
"""Exit status of every user error (one line on stderr)."""
EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (the best result so far is still written)."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, like every other user error:
    ``drake-jump simulate: error: ...`` and exit status 2 (``--help`` shows the usage)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


# ----------------------------------------------------------------------------- arguments


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """--model, --posture, --initial-state and --manipulation."""
    parser.add_argument(
        "--model",
        default="revised",
        metavar="NAME|PATH",
        help="parameter set: revised (default), original, or a YAML file in the same schema "
        "(with the heel contact on for a family whose jumps start flat-footed)",
    )
    parser.add_argument(
        "--posture",
        default=None,
        metavar="NAME|P1,P2,P3,P4",
        help="start posture: a name of the parameter set or four segment angles, rad "
        "(default: the family's start posture, else the set's default)",
    )
    parser.add_argument(
        "--initial-state",
        default=None,
        metavar="FILE",
        help="YAML with posture_phi, stim0, lce_rel0, gamma0 (default: equilibrium of the posture)",
    )
    parser.add_argument(
        "--manipulation",
        action="append",
        default=[],
        metavar="TEXT",
        help="manipulate the model, repeatable, applied to a copy and recorded: "
        "strengthen:MUSCLES:F, tendon-compliance:MUSCLES:F, monoarticular-gas, "
        "posture:NAME|P1,P2,P3,P4|depth=D, ramp-rate:R, one-leg, set:PATH=VALUE, "
        "scale:PATH=F (MUSCLES: e.g. VAS,RF or ALL)",
    )


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json",
        default=None,
        metavar="PATH|-",
        help="write the result as JSON to PATH, or to standard output with -",
    )


MAX_TIME_LIMIT_S = 7 * 24 * 3600.0
"""Longest time limit of an option (s), a week: the clocks that wait for it overflow near
1e10 s (Python's threading.TIMEOUT_MAX; time_t of a deadline)."""


def parse_seconds(text: str) -> float:
    """A time limit (s): a finite number > 0, at most :data:`MAX_TIME_LIMIT_S`."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (0 < value < math.inf):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    if value > MAX_TIME_LIMIT_S:
        raise argparse.ArgumentTypeError(
            f"must be at most {MAX_TIME_LIMIT_S:g} s (a week), got {text!r}"
        )
    return value


def parse_bounds(items: list[str], name: str, example: str) -> dict[str, tuple[float, float]]:
    """``["GAS=0.05:0.3", ...]`` as ``{"GAS": (0.05, 0.3)}``, else InputError; ``name``
    and ``example`` say what goes left of ``=`` (``MUSCLE``, ``GAS=0.05:0.3``)."""
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        key, sep, rest = item.partition("=")
        if not sep or ":" not in rest:
            raise InputError(f"--bounds {item!r}: expected {name}=LO:HI, e.g. {example}")
        try:
            out[key] = parse_interval(rest)
        except ValueError:
            raise InputError(f"--bounds {item!r}: LO and HI must be numbers (s)") from None
    return out


def parse_depth(text: str) -> float | str | None:
    """--minimum-cm-height: metres, a posture name, or ``none``."""
    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def parse_posture(text: str | None) -> str | list[float] | None:
    """--posture: a posture name, or four segment angles (rad) as ``P1,P2,P3,P4``."""
    if text is None or "," not in text:
        return text
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"--posture {text!r}: expected a name or four numbers (rad)") from None
    if len(values) != 4:
        raise InputError(f"--posture {text!r}: expected four segment angles, got {len(values)}")
    return values


def load_initial_state(path: str | None) -> InitialState | None:
    """An explicit initial state from a YAML file, or None."""
    if path is None:
        return None
    try:
        data = read_yaml(path, "initial-state file")
    except DrakeJumpError as err:
        raise InputError(str(err)) from None
    return InitialState.from_mapping(data, where=str(path))


def check_json_destination(destination: str | None) -> None:
    """That --json can be written (before a long computation)."""
    if destination is not None:
        check_output_file(destination, "--json")


def model_input(name_or_path: str | None, option: str = "--model") -> Named:
    """The parameter file that --model names (a built-in set's own file), as an input of
    :func:`~drake_jump.util.files.check_distinct`."""
    if name_or_path is None:
        return option, None
    if str(name_or_path) in BUILTIN_SETS:
        return option, model_directory() / f"{name_or_path}.yaml"
    return option, name_or_path


def parameter_inputs(parameters: ModelParameters, option: str = "--model") -> list[Named]:
    """The files a loaded parameter set was read from (its YAML and skeleton SDF)."""
    out: list[Named] = [(option, parameters.source or None)]
    try:
        out.append((f"{option}'s skeleton", skeleton_file(parameters.skeleton, parameters.source)))
    except DrakeJumpError:
        pass
    return out


# ----------------------------------------------------------------------------- the model


def jump_model(
    args: argparse.Namespace, family: type[Control]
) -> tuple[Model, str | list[float] | None, float | None]:
    """(Model, start posture, ramp rate of a ``ramp-rate:`` manipulation or None) from
    --model, --manipulation and --posture, for jumps of ``family`` (the heel contact on
    for a family whose jumps start flat-footed).

    With manipulations, the start posture counts as a ``posture:`` manipulation (so that
    ``monoarticular-gas`` freezes GAS at the actual start posture: --posture, else the
    family's start posture); a posture given both ways is an InputError, as is a posture
    manipulation together with --initial-state (which has its own posture).
    """
    strings = list(args.manipulation)
    parameters = load_parameters(args.model)
    if not strings:
        return Model(parameters).for_control(family), parse_posture(args.posture), None
    kinds = [s.split(":", 1)[0] for s in normalise_manipulations(strings)]
    posture = args.posture
    if posture is not None and "posture" in kinds:
        raise InputError("give the start posture by --posture or by posture:, not both")
    if args.initial_state is not None and "posture" in kinds:
        raise InputError("--initial-state has its own posture: drop the posture manipulation")
    if posture is None and "posture" not in kinds:
        posture = Model(parameters).start_posture(family)
    if posture is not None:
        parse_posture(posture)  # a one-line error for a malformed list of angles
        strings.insert(0, f"posture:{posture}")
    applied = apply_manipulations(parameters, strings)
    ramp_rate = applied.settings.ramp_rate if "ramp-rate" in kinds else None
    model = manipulated_model(applied).for_control(family)
    return model, applied.settings.posture_name, ramp_rate


# ----------------------------------------------------------------------------- output


def format_summary(summary: dict[str, Any]) -> str:
    """A readable multi-line summary of a jump (any family)."""
    s = summary
    angles = ", ".join(f"{k} {v:.1f} deg" for k, v in s["takeoff_joint_angles_deg"].items())
    velocity = (
        f"({s['takeoff_horizontal_velocity_m_s']:+.3f}, {s['takeoff_vertical_velocity_m_s']:+.4f})"
    )

    def row(label: str, key: str, spec: str) -> str:
        return f"{label:20s}" + "".join(format(s[key][m], spec) for m in MUSCLE_NAMES)

    lines = [
        f"model {s['model']}  (drake_jump {s['version']})",
        f"apex height         {s['apex_height_m']:.4f} m   "
        f"(initial CM {s['initial_cm_height_m']:.4f} m, rise {s['rise_m']:.4f} m)",
        f"take-off            t = {s['takeoff_time_s']:.4f} s, "
        f"CM {s['takeoff_cm_height_m']:.4f} m, v = {velocity} m/s",
        f"take-off angles     {angles}",
        f"peak vertical GRF   {s['peak_vertical_grf_N']:.0f} N "
        f"({s['peak_vertical_grf_body_weights']:.2f} BW)",
        " " * 20 + "".join(f"{m:>8}" for m in MUSCLE_NAMES) + "   total",
        row("switch time (s)", "switch_times_s", "8.4f"),
        row("STIM0", "stim0", "8.4f"),
        row("MTC work (J)", "mtc_work_J", "8.2f") + f"{s['total_mtc_work_J']:8.2f}",
        row("CE work (J)", "ce_work_J", "8.2f") + f"{sum(s['ce_work_J'].values()):8.2f}",
        f"efficacy ratio      {s['efficacy_ratio']:.4f}   (energy balance residual "
        f"{s['energy_balance_residual_J']:.2g} J)",
    ]
    if s.get("manipulations"):
        lines.insert(1, f"manipulations       {', '.join(s['manipulations'])}")
    if "active_state_at_start_of_shortening" in s:
        lines.append(row("q at shortening", "active_state_at_start_of_shortening", "8.3f"))
    if "lowest_cm_height_m" in s:
        lines.append(
            f"lowest CM           {s['lowest_cm_height_m']:.4f} m at "
            f"{s['lowest_cm_time_s']:.4f} s (depth {s['countermovement_depth_m']:.4f} m)"
        )
    if s.get("heel_contact"):
        off = s["heel_off_time_s"]
        lines.append(
            f"heel                {s['initial_heel_force_N']:.0f} N at the start, off at "
            + (f"{off:.4f} s" if off is not None else "-")
            + f", work {s['heel_work_J']:.3f} J"
        )
    return "\n".join(lines)


def print_error(command: str, message: str) -> None:
    """One line on stderr: ``drake-jump COMMAND: MESSAGE``."""
    print(f"drake-jump {command}: {message}", file=sys.stderr)


def add_optimizer_options(parser: argparse.ArgumentParser, default_note: str = "") -> None:
    """A flag for every optimiser setting (:class:`~drake_jump.studies.schema.OptimizerEntry`:
    the keys of a study file's ``optimizer``, by the same names), in a group of their own;
    ``default_note`` replaces each default in the help (e.g. "default: the study's")."""
    group = parser.add_argument_group(
        "optimiser settings (the keys of a study file's optimizer, by the same names)"
    )
    add_options(group, OptimizerEntry, default_note=default_note)


def optimizer_options(args: argparse.Namespace) -> dict[str, Any]:
    """The optimiser settings given on the command line, by their keys."""
    return given_options(args, OptimizerEntry)


COMMAND_LINE = "command line"
"""What the optimiser settings given as flags are called in a message, before
:func:`flag_named` names the flag instead."""


def flag_named(err: InputError) -> InputError:
    """``err`` with a bad optimiser setting of the command line (``command line: popsize:
    must be >= 2``) named by its flag (``--popsize: must be >= 2``)."""
    text = str(err)
    head, sep, rest = text.partition(": ")
    name, sep2, tail = rest.partition(":")
    if head == COMMAND_LINE and sep and sep2:
        if name in {f.name for f in dataclasses.fields(OptimizerEntry)}:
            return InputError(f"{option_flag(name)}:{tail}")
        return InputError(rest)
    return err


def optimizer_settings_of(options: dict[str, Any]) -> OptimizerSettings:
    """The OptimizerSettings of command-line ``options`` (the defaults for the others);
    InputError naming the flag of a bad value."""
    try:
        return optimizer_settings(options, COMMAND_LINE)
    except InputError as err:
        raise flag_named(err) from None


def add_run_options(
    parser: argparse.ArgumentParser, workers_default: int | None, workers_default_text: str
) -> None:
    """Where a command's optimisations run, with one meaning in every command:
    ``--workers N`` processes on this machine, or ``--scheduler ADDRESS`` a Dask cluster
    (given up after ``--connect-timeout S``), and ``--no-progress`` (``args.progress``)."""
    group = parser.add_argument_group("where it runs")
    where = group.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=workers_default,
        metavar="N",
        help=f"processes on this machine (default {workers_default_text})",
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler (tcp://host:8786) instead",
    )
    group.add_argument(
        "--connect-timeout",
        type=parse_seconds,
        default=DEFAULT_CONNECT_TIMEOUT_S,
        metavar="S",
        help="give up on an unreachable --scheduler after S seconds "
        f"(default {DEFAULT_CONNECT_TIMEOUT_S:g})",
    )
    group.add_argument(
        "--no-progress", dest="progress", action="store_false", help="no progress bar"
    )
