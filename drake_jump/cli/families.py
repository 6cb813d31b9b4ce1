"""The command line of the stimulation families, built from their descriptions.

Every command takes the family by ``--control NAME`` (a name of
:data:`drake_jump.control.registry.FAMILIES`) and reads it only through its
:class:`~drake_jump.control.spec.FamilySpec`: each option of the family's ``simulate``
or ``optimize`` is a flag (:attr:`Option.flags <drake_jump.control.spec.Option.flags>`:
the option's name, and its aliases), in one group per family; a flag is read once the
family is known, so an option of another family than the chosen one is an error naming
both. ``optimize --warm-start RESULT.json`` starts any family from the control of a
result file (through the family's warm start), as a study file's ``initial`` does.
No family is named here.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drake_jump.control.base import Control, DecisionVariables
from drake_jump.control.registry import DEFAULT_FAMILY, FAMILIES, SPECS, record_control, spec
from drake_jump.control.spec import OPTIMIZE, SIMULATE, FamilySpec, Option, flag_of
from drake_jump.util.errors import InputError

__all__ = [
    "OPTIMIZE",
    "SIMULATE",
    "FamilyCommandLine",
    "add_control_argument",
    "add_family_arguments",
    "command_line",
    "describe_control",
]

GIVEN = "family_options"
"""The namespace attribute that holds the family options given: ``{flag: text}``."""
WARM_START = "--warm-start"


class _Given(argparse.Action):
    """Keep the text of a family option under the flag it was given with; it is read
    (:meth:`Option.parse <drake_jump.control.spec.Option.parse>`) once ``--control`` is
    known, so one flag may belong to several families. Text that no option of the flag
    reads is argparse's own error (usage, exit status 2) at once."""

    def __init__(self, *args: Any, options: tuple[Option, ...] = (), **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.options = options

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        errors = []
        for option in self.options:
            try:
                option.parse(values, option_string)
                break
            except InputError as err:
                errors.append(str(err))
        else:
            if errors:
                parser.error(errors[0])
        given = dict(getattr(namespace, GIVEN, None) or {})
        given[option_string] = values
        setattr(namespace, GIVEN, given)


def _warm_start_control(path: str) -> Control:
    """The control of a result file (``optimize --json``, ``simulate --json``)."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{WARM_START} {path}: not a readable result file ({err})") from None
    if not isinstance(record, Mapping):
        raise InputError(f"{WARM_START} {path}: not a result file")
    try:
        return record_control(record)
    except InputError as err:
        raise InputError(f"{WARM_START} {path}: {err}") from None


@dataclass(frozen=True)
class FamilyCommandLine:
    """What the commands need of one family: its description, read from the command line."""

    spec: FamilySpec

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def family(self) -> type[Control]:
        return self.spec.control

    @property
    def variables_type(self) -> type[DecisionVariables]:
        return self.spec.variables

    @property
    def bounds_name(self) -> str:
        return self.spec.bounds_name

    @property
    def bounds_example(self) -> str:
        return self.spec.bounds_example

    def values(
        self, args: argparse.Namespace, command: str, ramp_rate: float | None = None
    ) -> dict[str, Any]:
        """The options of ``command`` given on the command line, by name, with
        ``ramp_rate`` (of a ``ramp-rate:`` manipulation) as the ramp option's; InputError
        for an option of another family, one given twice, or a ramp rate given both ways."""
        values: dict[str, Any] = {}
        used: dict[str, str] = {}
        for flag, text in (getattr(args, GIVEN, None) or {}).items():
            option = self.spec.option_of_flag(flag, command)
            if option is None:
                owner = next(
                    (s.name for s in SPECS.values() if s.option_of_flag(flag, command)), None
                )
                raise InputError(
                    f"{flag} is an option of --control {owner}, not of --control {self.name}"
                )
            if option.name in used:
                raise InputError(f"{flag} and {used[option.name]} give the same option")
            used[option.name] = flag
            values[option.name] = option.parse(text, flag)
        if ramp_rate is not None:
            ramp = self.spec.ramp_option
            if ramp is None or self.spec.option(ramp, command) is None:
                raise InputError(
                    f"ramp-rate: the {self.name} family has no rate of the rise to maximal STIM"
                )
            if ramp in values:
                raise InputError(
                    f"give the ramp rate by {flag_of(ramp)} or by ramp-rate:, not both"
                )
            values[ramp] = ramp_rate
        return values

    def control(self, args: argparse.Namespace, ramp_rate: float | None = None) -> Control:
        """The control of ``simulate`` from the command line."""
        return self.spec.control_of(self.values(args, SIMULATE, ramp_rate))

    def variables(
        self, args: argparse.Namespace, ramp_rate: float | None = None, **shared: Any
    ) -> DecisionVariables:
        """The decision variables of ``optimize`` from the command line: the options
        given (the others take the family's defaults), ``shared`` (bounds, scale and
        ``first_switch_at_zero`` of the command's own options), started from the control
        of ``--warm-start`` if given."""
        options = {**self.values(args, OPTIMIZE, ramp_rate), **shared}
        path = getattr(args, "warm_start", None)
        if path is not None:
            start = _warm_start_control(path)
            if not self.spec.accepts_start(type(start)):
                raise InputError(
                    f"{WARM_START} {path}: a {start.family} control; an optimisation of the "
                    f"{self.name} family starts from one of {', '.join(self.spec.starts_from)}"
                )
            options = self.spec.warm_start(options, start)
        return self.spec.create(options)

    def describe(self, control: Mapping[str, Any]) -> list[str]:
        return self.spec.describe(control)


def command_line(name_or_family: str | type[Control]) -> FamilyCommandLine:
    """The command line of a family, by name or class (InputError if unknown)."""
    return FamilyCommandLine(spec(name_or_family))


def default_family() -> str:
    """The family of ``--control`` when it is not given: the squat jump's."""
    return DEFAULT_FAMILY.family


def add_control_argument(parser: argparse.ArgumentParser) -> None:
    """--control NAME: the stimulation family (default: the squat jump's)."""
    default = default_family()
    parser.add_argument(
        "--control",
        default=default,
        metavar="|".join(FAMILIES),
        help=f"stimulation family (default {default}); each family has the "
        "options listed under its name",
    )


def add_family_arguments(
    parser: argparse.ArgumentParser, command: str, families: Iterable[type[Control]]
) -> None:
    """The options of ``command`` of each of ``families``, one group per family (a flag
    that several families share in the first), and for ``optimize`` --warm-start."""
    if command == OPTIMIZE:
        parser.add_argument(
            WARM_START,
            dest="warm_start",
            default=None,
            metavar="RESULT.json",
            help="start from the control of this result file (simulate/optimize --json), "
            "as a study's initial condition does (a switch-time optimum starts a free-form "
            "one with every level 1 and its ramp rate as the rate limit)",
        )
    families = tuple(families)
    sharing: dict[str, list[Option]] = {}
    for cls in families:
        for option in spec(cls).options_of(command):
            for flag in option.flags:
                sharing.setdefault(flag, []).append(option)
    added: set[str] = set()
    for cls in families:
        entry = spec(cls)
        group = parser.add_argument_group(f"options of --control {entry.name}")
        for option in entry.options_of(command):
            if option.common:
                continue  # the command's own --bounds, --scale, --absolute-times
            flags = [f for f in option.flags if f not in added]
            if not flags:
                continue
            group.add_argument(
                *flags,
                dest=GIVEN,
                action=_Given,
                options=tuple(o for f in flags for o in sharing[f]),
                default=argparse.SUPPRESS,
                metavar=option.type.metavar,
                help=option.describe(),
            )
            added.update(flags)


def describe_control(control: Mapping[str, Any]) -> list[str]:
    """Printed lines of a control mapping of any family (its ``family`` names it)."""
    return spec(control["family"]).describe(control)
