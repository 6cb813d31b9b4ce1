"""The command line of each stimulation family: its options, and how their values make
a control (``simulate``) and decision variables (``optimize``).

Every command takes the family by ``--control NAME`` (a name of
:data:`drake_jump.control.registry.FAMILIES`) and reads it only through its entry in
:data:`COMMAND_LINES`, one per family class: the commands never ask which family they
have. A family's options are offered by every command whose name is in their
``commands``; an option of another family than the chosen one is an error.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drake_jump.cli.common import parse_interval, parse_rate, parse_times
from drake_jump.control.base import Control, DecisionVariables
from drake_jump.control.countermovement import DEFAULT_FREE_OFF as COUNTERMOVEMENT_FREE_OFF
from drake_jump.control.countermovement import (
    DEFAULT_MINIMUM_STIMULATION,
    DEFAULT_OFF_BOUNDS_S,
    DEFAULT_ON_BOUNDS_S,
    DEFAULT_REFERENCE_OFF_S,
    CountermovementControl,
    CountermovementVariables,
)
from drake_jump.control.countermovement import DEFAULT_REFERENCE_MUSCLE as COUNTERMOVEMENT_REFERENCE
from drake_jump.control.free import (
    DEFAULT_HORIZON_S,
    DEFAULT_INITIAL_SWITCH_TIMES,
    DEFAULT_LEVEL_SCALE,
    DEFAULT_NODES,
    FreeStimulationControl,
    FreeStimulationVariables,
)
from drake_jump.control.registry import FAMILIES, family, record_control
from drake_jump.control.switch_time import (
    DEFAULT_LOWER_S,
    DEFAULT_REFERENCE_MUSCLE,
    DEFAULT_UPPER_S,
    RUN_A_SWITCH_TIMES,
    SwitchTimeControl,
    SwitchTimeVariables,
)
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.util.checks import rate_to_json
from drake_jump.util.errors import InputError

SIMULATE, OPTIMIZE = "simulate", "optimize"
"""The commands a family option can belong to."""

TIMES_METAVAR = "T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM"


@dataclass(frozen=True)
class Option:
    """One command-line option of a family; its value is :attr:`default` when not given."""

    flags: tuple[str, ...]
    default: Any
    help: str
    type: Callable[[str], Any] | None = None
    metavar: str | None = None
    choices: Sequence[str] | None = None
    commands: tuple[str, ...] = (SIMULATE, OPTIMIZE)

    @property
    def dest(self) -> str:
        return self.flags[0].lstrip("-").replace("-", "_")

    def add_to(self, parser: argparse._ActionsContainer) -> None:
        """Add the option; when it is not given its attribute is absent (so that an option
        of another family can be told from a default)."""
        extra = {"choices": self.choices} if self.choices is not None else {}
        parser.add_argument(
            *self.flags,
            dest=self.dest,
            default=argparse.SUPPRESS,
            type=self.type,
            metavar=self.metavar,
            help=self.help,
            **extra,
        )


@dataclass(frozen=True)
class FamilyCommandLine:
    """What the commands need of one family."""

    family: type[Control]
    variables_type: type[DecisionVariables]
    options: tuple[Option, ...]
    make_control: Callable[[Mapping[str, Any]], Control]
    """The control of ``simulate`` from the values of the options (by ``dest``)."""
    make_variables: Callable[..., DecisionVariables]
    """The decision variables of ``optimize``: ``(values, bounds=, **shared)``, where
    ``shared`` holds ``first_switch_at_zero`` and, when given, ``scale_s``."""
    ramp_rate_option: str
    """``dest`` of the option that a ``ramp-rate:R`` manipulation stands for (the rate of
    the rise to maximal STIM)."""
    bounds_name: str
    """What names a variable in ``--bounds NAME=LO:HI``."""
    bounds_example: str
    describe: Callable[[Mapping[str, Any]], list[str]]
    """Printed lines of a control mapping (:meth:`Control.to_dict`) of the family."""

    @property
    def name(self) -> str:
        return self.family.family

    def options_of(self, command: str) -> tuple[Option, ...]:
        return tuple(o for o in self.options if command in o.commands)

    def values(
        self, args: argparse.Namespace, command: str, ramp_rate: float | None = None
    ) -> dict[str, Any]:
        """The value of each option of ``command`` (given or default), with ``ramp_rate``
        (of a ``ramp-rate:`` manipulation) as the rise option's; InputError for an option
        of another family, or for a ramp rate given both ways."""
        mine = {o.dest for o in self.options_of(command)}
        for other in COMMAND_LINES.values():
            for option in other.options_of(command):
                if option.dest not in mine and hasattr(args, option.dest):
                    raise InputError(
                        f"{option.flags[0]} is an option of --control {other.name}, "
                        f"not of --control {self.name}"
                    )
        values = {o.dest: getattr(args, o.dest, o.default) for o in self.options_of(command)}
        if ramp_rate is not None and self.ramp_rate_option in values:
            if hasattr(args, self.ramp_rate_option):
                flag = next(o.flags[0] for o in self.options if o.dest == self.ramp_rate_option)
                raise InputError(f"give the ramp rate by {flag} or by ramp-rate:, not both")
            values[self.ramp_rate_option] = ramp_rate
        return values

    def control(self, args: argparse.Namespace, ramp_rate: float | None = None) -> Control:
        """The control of ``simulate`` from the command line."""
        return self.make_control(self.values(args, SIMULATE, ramp_rate))

    def variables(
        self, args: argparse.Namespace, ramp_rate: float | None = None, **shared: Any
    ) -> DecisionVariables:
        """The decision variables of ``optimize`` from the command line."""
        return self.make_variables(self.values(args, OPTIMIZE, ramp_rate), **shared)


# ----------------------------------------------------------------------------- switch time


def _rate_text(value: Any) -> str:
    return str(rate_to_json(float(value)))


def _switch_time_lines(control: Mapping[str, Any]) -> list[str]:
    rate = float(control["ramp_rate_per_s"])
    return [] if math.isinf(rate) else [f"ramp rate           {rate:g} 1/s"]


SWITCH_BOUND_OPTIONS: tuple[Option, ...] = (
    Option(
        ("--reference",),
        DEFAULT_REFERENCE_MUSCLE,
        f"the MTC whose switch time is fixed (default {DEFAULT_REFERENCE_MUSCLE})",
        choices=MUSCLE_NAMES,
        commands=(OPTIMIZE,),
    ),
    Option(
        ("--lower",),
        DEFAULT_LOWER_S,
        f"lower bound of every free switch time, s (default {DEFAULT_LOWER_S:g})",
        type=float,
        metavar="S",
        commands=(OPTIMIZE,),
    ),
    Option(
        ("--upper",),
        DEFAULT_UPPER_S,
        f"upper bound of every free switch time, s (default {DEFAULT_UPPER_S:g})",
        type=float,
        metavar="S",
        commands=(OPTIMIZE,),
    ),
)
"""``optimize``'s reference MTC and the bounds of the free switch times: the same in every
family that optimises one switch time per MTC (one switch, free-form)."""


SWITCH_TIME = FamilyCommandLine(
    family=SwitchTimeControl,
    variables_type=SwitchTimeVariables,
    options=(
        Option(
            ("--switch-times",),
            list(RUN_A_SWITCH_TIMES),
            "switch time of each MTC, s (default: those of the published run A)",
            type=parse_times,
            metavar=TIMES_METAVAR,
            commands=(SIMULATE,),
        ),
        Option(
            ("--initial-switch-times",),
            list(RUN_A_SWITCH_TIMES),
            "starting switch times, s (default: those of the published run A); the "
            "reference MTC stays at its value here",
            type=parse_times,
            metavar=TIMES_METAVAR,
            commands=(OPTIMIZE,),
        ),
        Option(
            ("--ramp-rate",),
            math.inf,
            "STIM rise rate after the switch, 1/s (default inf: instant)",
            type=parse_rate,
            metavar="R|inf",
        ),
        *SWITCH_BOUND_OPTIONS,
    ),
    make_control=lambda v: SwitchTimeControl.create(v["switch_times"], v["ramp_rate"]),
    make_variables=lambda v, **shared: SwitchTimeVariables.create(
        initial_switch_times=v["initial_switch_times"],
        reference_muscle=v["reference"],
        lower_s=v["lower"],
        upper_s=v["upper"],
        ramp_rate=v["ramp_rate"],
        **shared,
    ),
    ramp_rate_option="ramp_rate",
    bounds_name="MUSCLE",
    bounds_example="GAS=0.05:0.3",
    describe=_switch_time_lines,
)


# ----------------------------------------------------------------------------- countermovement


def _countermovement_lines(control: Mapping[str, Any]) -> list[str]:
    def row(label: str, key: str) -> str:
        return f"{label:20s}" + "".join(f"{control[key][m]:8.4f}" for m in MUSCLE_NAMES)

    return [
        row("switch-off (s)", "off_times_s"),
        row("switch-on (s)", "on_times_s"),
        f"dSTIM/dt            drop {_rate_text(control['drop_rate_per_s'])}, rise "
        f"{_rate_text(control['rise_rate_per_s'])} 1/s",
    ]


_PLAIN_ON_TIMES = [0.26, 0.26, 0.25, 0.26, 0.23, 0.23]
"""s: a plain countermovement jump (every MTC switched off at t = 0, hip extensors on
first) that sinks about 0.15 m and takes off; our choice, from trial runs."""

COUNTERMOVEMENT = FamilyCommandLine(
    family=CountermovementControl,
    variables_type=CountermovementVariables,
    options=(
        Option(
            ("--off-times",),
            [0.0] * len(MUSCLE_NAMES),
            "switch-off time of each MTC, s (default 0)",
            type=parse_times,
            metavar=TIMES_METAVAR,
            commands=(SIMULATE,),
        ),
        Option(
            ("--on-times",),
            _PLAIN_ON_TIMES,
            "switch-on time of each MTC, s, not before its switch-off (default "
            + ",".join(f"{t:g}" for t in _PLAIN_ON_TIMES)
            + ": a plain countermovement jump)",
            type=parse_times,
            metavar=TIMES_METAVAR,
            commands=(SIMULATE,),
        ),
        Option(
            ("--drop-rate", "--rate"),
            math.inf,
            "dSTIM/dt after a switch-off, and after the switch-on unless --rise-rate is "
            "given, 1/s (default inf: instant)",
            type=parse_rate,
            metavar="R|inf",
        ),
        Option(
            ("--rise-rate",),
            None,
            "dSTIM/dt after the switch-on, 1/s (default: the drop rate)",
            type=parse_rate,
            metavar="R|inf",
        ),
        Option(
            ("--minimum-stimulation",),
            DEFAULT_MINIMUM_STIMULATION,
            f"STIM level after a switch-off (default {DEFAULT_MINIMUM_STIMULATION:g})",
            type=float,
            metavar="STIM",
        ),
        Option(
            ("--off-bounds",),
            DEFAULT_OFF_BOUNDS_S,
            "bounds of every free switch-off time ({}), s, on a clock on which {} "
            "switches off at {:g} s (default {:g}:{:g})".format(
                ", ".join(COUNTERMOVEMENT_FREE_OFF),
                COUNTERMOVEMENT_REFERENCE,
                DEFAULT_REFERENCE_OFF_S,
                *DEFAULT_OFF_BOUNDS_S,
            ),
            type=parse_interval,
            metavar="LO:HI",
            commands=(OPTIMIZE,),
        ),
        Option(
            ("--on-bounds",),
            DEFAULT_ON_BOUNDS_S,
            "bounds of every switch-on time, s, on the same clock (default {:g}:{:g})".format(
                *DEFAULT_ON_BOUNDS_S
            ),
            type=parse_interval,
            metavar="LO:HI",
            commands=(OPTIMIZE,),
        ),
    ),
    make_control=lambda v: CountermovementControl.create(
        v["off_times"],
        v["on_times"],
        drop_rate=v["drop_rate"],
        rise_rate=v["rise_rate"],
        minimum_stimulation=v["minimum_stimulation"],
    ),
    make_variables=lambda v, **shared: CountermovementVariables.create(
        off_bounds_s=v["off_bounds"],
        on_bounds_s=v["on_bounds"],
        drop_rate=v["drop_rate"],
        rise_rate=v["rise_rate"],
        minimum_stimulation=v["minimum_stimulation"],
        **shared,
    ),
    ramp_rate_option="rise_rate",
    bounds_name="NAME",
    bounds_example="GAS.on=0.3:0.7",
    describe=_countermovement_lines,
)


# ----------------------------------------------------------------------------- free


def parse_nodes(text: str) -> int:
    """--nodes: a whole number >= 1 (nodes per MTC)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def parse_number_list(text: str) -> list[float]:
    """Comma-separated numbers."""
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None


def parse_levels(text: str) -> list[float] | list[list[float]]:
    """--levels: ``L1,...,LN`` for every MTC, or six such lists separated by ``/``
    (SOL..HAM)."""
    groups = text.split("/")
    if len(groups) == 1:
        return parse_number_list(text)
    if len(groups) != len(MUSCLE_NAMES):
        raise argparse.ArgumentTypeError(
            f"expected one list of levels, or 6 separated by '/' (SOL..HAM), got {len(groups)}"
        )
    return [parse_number_list(g) for g in groups]


def _warm_start_control(path: str) -> Control:
    """The control of a result file (``optimize --json``, ``simulate --json``)."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"--warm-start {path}: not a readable result file ({err})") from None
    if not isinstance(record, Mapping):
        raise InputError(f"--warm-start {path}: not a result file")
    try:
        return record_control(record)
    except InputError as err:
        raise InputError(f"--warm-start {path}: {err}") from None


def _free_control(v: Mapping[str, Any]) -> Control:
    rate = math.inf if v["max_rate"] is None else v["max_rate"]
    return FreeStimulationControl.create(
        v["switch_times"], v["levels"], v["node_times"], rate, v["nodes"], v["horizon"]
    )


def _free_variables(v: Mapping[str, Any], **shared: Any) -> DecisionVariables:
    options: dict[str, Any] = {
        "nodes": v["nodes"],
        "horizon_s": v["horizon"],
        "node_times": v["node_times"],
        "minimum_stimulation": v["minimum_stimulation"],
        "reference_muscle": v["reference"],
        "lower_s": v["lower"],
        "upper_s": v["upper"],
        "level_scale": v["level_scale"],
        **shared,
    }
    if v["max_rate"] is not None:
        options["max_rate"] = v["max_rate"]
    if v["warm_start"] is not None:
        start = _warm_start_control(v["warm_start"])
        if options["nodes"] is None and options["node_times"] is None:
            options["nodes"] = DEFAULT_NODES if start.family != "free" else None
        options = {k: val for k, val in options.items() if val is not None}
        return FreeStimulationVariables.around(start, **options)
    options = {k: val for k, val in options.items() if val is not None}
    return FreeStimulationVariables.create(
        initial_switch_times=v["initial_switch_times"], **options
    )


def _free_lines(control: Mapping[str, Any]) -> list[str]:
    rate = float(control["max_rate_per_s"])
    nodes = control["node_times_s"]
    lines = [
        f"nodes               {len(nodes)} per MTC, from the switch to {nodes[-1]:g} s after it",
        "|dSTIM/dt| limit    " + ("none" if math.isinf(rate) else f"{rate:g} 1/s"),
    ]
    for m in MUSCLE_NAMES:
        levels = control["levels"][m]
        lines.append(f"levels {m:<13s}" + " ".join(f"{x:.2f}" for x in levels))
    return lines


FREE = FamilyCommandLine(
    family=FreeStimulationControl,
    variables_type=FreeStimulationVariables,
    options=(
        Option(
            ("--switch-times",),
            list(DEFAULT_INITIAL_SWITCH_TIMES),
            "switch time of each MTC, s",
            type=parse_times,
            metavar=TIMES_METAVAR,
            commands=(SIMULATE,),
        ),
        Option(
            ("--levels",),
            1.0,
            "STIM level of each node in [0, 1]: L1,...,LN for every MTC, or six lists "
            "separated by / (SOL..HAM) (default 1: one switch)",
            type=parse_levels,
            metavar="L1,...,LN",
            commands=(SIMULATE,),
        ),
        Option(
            ("--initial-switch-times",),
            list(DEFAULT_INITIAL_SWITCH_TIMES),
            "starting switch times, s (default: the bang-bang optimum of the revised set)",
            type=parse_times,
            metavar=TIMES_METAVAR,
            commands=(OPTIMIZE,),
        ),
        Option(
            ("--warm-start",),
            None,
            "start from the control of this result file (a switch-time optimum: every "
            "level 1, its ramp rate the rate limit)",
            metavar="RESULT.json",
            commands=(OPTIMIZE,),
        ),
        Option(
            ("--nodes",),
            None,
            f"nodes per MTC (default {DEFAULT_NODES}; a warm start of the free family: its own)",
            type=parse_nodes,
            metavar="N",
        ),
        Option(
            ("--horizon",),
            DEFAULT_HORIZON_S,
            f"the nodes cover this long after each switch, s (default {DEFAULT_HORIZON_S:g})",
            type=float,
            metavar="S",
        ),
        Option(
            ("--node-times",),
            None,
            "explicit node times after the switch, s (the first 0, strictly increasing)",
            type=parse_number_list,
            metavar="T1,...,TN",
        ),
        Option(
            ("--max-rate",),
            None,
            "limit of |dSTIM/dt|, 1/s (default inf: instant steps)",
            type=parse_rate,
            metavar="R|inf",
        ),
        *SWITCH_BOUND_OPTIONS,
        Option(
            ("--minimum-stimulation",),
            0.0,
            "lowest level of a node (default 0)",
            type=float,
            metavar="STIM",
            commands=(OPTIMIZE,),
        ),
        Option(
            ("--level-scale",),
            DEFAULT_LEVEL_SCALE,
            f"typical change of a level (CMA-ES step, default {DEFAULT_LEVEL_SCALE:g})",
            type=float,
            metavar="DS",
            commands=(OPTIMIZE,),
        ),
    ),
    make_control=_free_control,
    make_variables=_free_variables,
    ramp_rate_option="max_rate",
    bounds_name="NAME",
    bounds_example="RF.u3=0.5:1",
    describe=_free_lines,
)


COMMAND_LINES: dict[type[Control], FamilyCommandLine] = {
    line.family: line for line in (SWITCH_TIME, COUNTERMOVEMENT, FREE)
}
"""The command line of every family, by family class."""

DEFAULT_FAMILY: type[Control] = SwitchTimeControl
"""The family of ``--control`` when it is not given: the squat jump."""


def command_line(name_or_family: str | type[Control]) -> FamilyCommandLine:
    """The entry of a family (by name: a registry lookup, InputError if unknown)."""
    cls = family(name_or_family) if isinstance(name_or_family, str) else name_or_family
    try:
        return COMMAND_LINES[cls]
    except KeyError:
        raise InputError(f"control family {cls.family!r} has no command-line options") from None


def add_control_argument(parser: argparse.ArgumentParser) -> None:
    """--control NAME: the stimulation family (default: the squat jump's)."""
    parser.add_argument(
        "--control",
        default=DEFAULT_FAMILY.family,
        metavar="|".join(FAMILIES),
        help=f"stimulation family (default {DEFAULT_FAMILY.family}); each family has the "
        "options listed under its name",
    )


def add_family_arguments(
    parser: argparse.ArgumentParser, command: str, families: Iterable[type[Control]]
) -> None:
    """The options of ``command`` of each of ``families``, one group per family."""
    added: set[str] = set()
    for cls in families:
        line = command_line(cls)
        group = parser.add_argument_group(f"options of --control {line.name}")
        for option in line.options_of(command):
            if option.flags[0] not in added:
                option.add_to(group)
                added.add(option.flags[0])


def describe_control(control: Mapping[str, Any]) -> list[str]:
    """Printed lines of a control mapping of any family (its ``family`` names it)."""
    return command_line(control["family"]).describe(control)
