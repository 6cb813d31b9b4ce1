"""How a stimulation family describes itself: its options, once.

A family module declares a :class:`FamilySpec` (its ``SPEC``) beside its
:class:`~drake_jump.control.base.Control` and
:class:`~drake_jump.control.base.DecisionVariables`, and
:mod:`drake_jump.control.registry` registers it by name. Every layer above reads the
description and never names a family:

- an :class:`Option` is a keyword argument of the family's ``create`` functions
  (``Control.create`` for ``simulate``, ``DecisionVariables.create`` for ``optimize``),
  with its type, default, unit, help and domain. Its :attr:`Option.name` is the key of
  a study file's ``control: {optimise: {family: NAME, KEY: VALUE}}`` and gives the
  command-line flag: the name in kebab case without its unit suffix (``lower_s`` ->
  ``--lower``, ``reference_muscle`` -> ``--reference-muscle``; the unit is in the help).
  :attr:`Option.aliases` are older names, accepted the same way in both places;
- :attr:`FamilySpec.ramp_option` is the option a ``ramp-rate:R`` manipulation sets (the
  rate of the rise to maximal STIM), in a study file and on the command line alike;
- the warm start, the control's times by name and the printed lines of a control.

Adding a family is one module (a Control, its DecisionVariables and its SPEC) and one
``register(SPEC)`` line in :mod:`drake_jump.control.registry`.

>>> from drake_jump.control.switch_time import SPEC
>>> SPEC.create({"lower_s": 0.02}, "study.yaml")      # the variables of a study file's options
>>> SPEC.option_of_flag("--reference").name           # 'reference_muscle'
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drake_jump.control.base import Control, DecisionVariables
from drake_jump.util.checks import MUSCLES
from drake_jump.util.errors import InputError

SIMULATE, OPTIMIZE = "simulate", "optimize"
"""What an option's value makes: the control of one jump (``simulate``; the keyword
arguments of ``Control.create``) or the decision variables of an optimisation
(``optimize``, and a study file's ``optimise``; those of ``DecisionVariables.create``)."""

UNIT_SUFFIXES = ("_s",)
"""Unit suffixes of option names that the command-line flag leaves out."""


def flag_of(name: str) -> str:
    """The command-line flag of an option name: ``lower_s`` -> ``--lower``."""
    for suffix in UNIT_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            name = name[: -len(suffix)]
    return "--" + name.replace("_", "-")


# ----------------------------------------------------------------------------- value types


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"must be finite, got {text!r}")
    return value


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a number or inf, got {text!r}") from None
    if math.isnan(value) or value <= 0:
        raise ValueError(f"must be > 0 or inf, got {text!r}")
    return value


def _times(text: str) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != len(MUSCLES):
        raise ValueError(
            f"expected 6 comma-separated times T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM, got {len(parts)}"
        )
    values = []
    for name, p in zip(MUSCLES, parts, strict=True):
        try:
            v = float(p)
        except ValueError:
            raise ValueError(f"time of {name}: {p!r} is not a number") from None
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"time of {name}: must be finite and >= 0, got {p}")
        values.append(v)
    return values


def parse_interval(text: str) -> tuple[float, float]:
    """``LO:HI`` (s) as two numbers; ValueError with a one-line reason."""
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        raise ValueError(f"expected LO:HI in s, got {text!r}") from None


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise ValueError(f"must be >= 1, got {text}")
    return value


def _numbers(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"expected comma-separated numbers, got {text!r}") from None


def _levels(text: str) -> list[float] | list[list[float]]:
    groups = text.split("/")
    if len(groups) == 1:
        return _numbers(text)
    if len(groups) != len(MUSCLES):
        raise ValueError(
            f"expected one list of levels, or 6 separated by '/' (SOL..HAM), got {len(groups)}"
        )
    return [_numbers(g) for g in groups]


def _muscles(text: str) -> list[str]:
    return [m.strip() for m in text.split(",") if m.strip()]


def _boolean(text: str) -> bool:
    value = text.strip().lower()
    if value not in ("true", "false"):
        raise ValueError(f"expected true or false, got {text!r}")
    return value == "true"


def _bounds(text: str) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for item in text.split(","):
        key, sep, rest = item.partition("=")
        if not sep:
            raise ValueError(f"expected NAME=LO:HI, got {item!r}")
        out[key.strip()] = parse_interval(rest)
    return out


@dataclass(frozen=True)
class ValueType:
    """What an option's value is. A study file gives it in YAML (the family's ``create``
    checks it); a command line gives text, which :attr:`parse` reads (ValueError with a
    one-line reason)."""

    name: str
    """In words, for documentation: ``number``, ``six times``, ..."""
    parse: Callable[[str], Any]
    metavar: str
    """What the value looks like on a command line."""


NUMBER = ValueType("number", _number, "X")
RATE = ValueType("rate (a number > 0 or inf)", _rate, "R|inf")
TIMES = ValueType("six times, SOL..HAM", _times, "T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM")
INTERVAL = ValueType("interval", parse_interval, "LO:HI")
COUNT = ValueType("whole number >= 1", _count, "N")
NUMBERS = ValueType("list of numbers", _numbers, "X1,...,XN")
LEVELS = ValueType("levels (one list, or six separated by /)", _levels, "L1,...,LN")
MUSCLE = ValueType("muscle name", str, "MUSCLE")
MUSCLE_LIST = ValueType("muscle names", _muscles, "M1,M2,...")
BOOLEAN = ValueType("true or false", _boolean, "true|false")
BOUNDS = ValueType("bounds by variable name", _bounds, "NAME=LO:HI,...")
FILE = ValueType("file", str, "PATH")


# ----------------------------------------------------------------------------- options


@dataclass(frozen=True)
class Option:
    """One option of a family: a keyword argument of its ``create`` functions."""

    name: str
    """The keyword argument, the study-file key, and (:func:`flag_of`) the flag."""
    type: ValueType
    default: Any
    """The value when the option is not given (that of ``create``, where it has one)."""
    help: str
    """One sentence, without unit and default (added by :meth:`describe`)."""
    unit: str = ""
    """``s``, ``1/s``, or empty for a pure number or a name."""
    bounds: tuple[float, float] | None = None
    """The domain of a number (documentation; ``create`` checks it)."""
    choices: tuple[str, ...] | None = None
    """The allowed values of a name."""
    commands: tuple[str, ...] = (SIMULATE, OPTIMIZE)
    """Whose keyword argument it is (:data:`SIMULATE`, :data:`OPTIMIZE`)."""
    aliases: tuple[str, ...] = ()
    """Older names: study-file keys, and their flags."""
    default_text: str | None = None
    """How the default reads in the help, when not the value itself."""
    common: bool = False
    """An option of every family's decision variables that the ``optimize`` command
    offers itself (``--bounds``, ``--scale``, ``--absolute-times``), not in a family's
    group."""

    @property
    def keys(self) -> tuple[str, ...]:
        """The study-file keys: the name, then its aliases."""
        return (self.name, *self.aliases)

    @property
    def flags(self) -> tuple[str, ...]:
        """The command-line flags, one per key (without repeats)."""
        return tuple(dict.fromkeys(flag_of(k) for k in self.keys))

    def describe(self) -> str:
        """The help text: the sentence, the unit, the domain and the default."""
        text = self.help
        if self.unit:
            text += f", {self.unit}"
        if self.bounds is not None:
            text += f", in [{self.bounds[0]:g}, {self.bounds[1]:g}]"
        default = self.default_text if self.default_text is not None else _text(self.default)
        return f"{text} (default {default})"

    def parse(self, text: str, where: str) -> Any:
        """The value of ``text``; InputError naming ``where`` (a flag) if it is not one."""
        try:
            value = self.type.parse(text)
        except ValueError as err:
            raise InputError(f"argument {where}: {err}") from None
        if self.choices is not None and value not in self.choices:
            raise InputError(
                f"argument {where}: invalid choice {value!r} "
                f"(choose from {', '.join(self.choices)})"
            )
        return value


def _text(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return ",".join(_text(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


# ----------------------------------------------------------------------------- shared options

REFERENCE_MUSCLE_HELP = (
    "the MTC whose switch time is fixed (from a static start only differences matter)"
)


def reference_muscle_option(default: str) -> Option:
    """The reference MTC of a family that optimises one switch time per MTC."""
    return Option(
        "reference_muscle",
        MUSCLE,
        default,
        REFERENCE_MUSCLE_HELP,
        choices=MUSCLES,
        commands=(OPTIMIZE,),
        aliases=("reference",),
    )


def switch_bound_options(lower_s: float, upper_s: float) -> tuple[Option, ...]:
    """``lower_s`` and ``upper_s``: the bounds of every free switch time."""
    return (
        Option("lower_s", NUMBER, lower_s, "lower bound of every free switch time", "s",
               commands=(OPTIMIZE,)),
        Option("upper_s", NUMBER, upper_s, "upper bound of every free switch time", "s",
               commands=(OPTIMIZE,)),
    )  # fmt: skip


def common_options(scale_default: Any, scale_text: str | None = None) -> tuple[Option, ...]:
    """``bounds``, ``scale_s`` and ``first_switch_at_zero``: options of every family's
    decision variables (:attr:`Option.common`)."""
    return (
        Option("bounds", BOUNDS, None, "bounds of single variables by name (LO:HI)", "s",
               commands=(OPTIMIZE,), default_text="none", common=True),
        Option("scale_s", NUMBER, scale_default, "scale of the variables (CMA-ES's initial "
               "standard deviation)", "s", commands=(OPTIMIZE,), default_text=scale_text,
               common=True),
        Option("first_switch_at_zero", BOOLEAN, True, "simulate each candidate with its first "
               "switch at t = 0", commands=(OPTIMIZE,), common=True),
    )  # fmt: skip


# ----------------------------------------------------------------------------- the family


@dataclass(frozen=True)
class FamilySpec:
    """A stimulation family's description (module docstring)."""

    control: type[Control]
    variables: type[DecisionVariables]
    """The family's decision variables; ``variables.create(**options)`` builds them."""
    options: tuple[Option, ...]
    ramp_option: str | None
    """The option a ``ramp-rate:R`` manipulation sets (None: the family has none)."""
    warm_start: Callable[[Mapping[str, Any], Control], dict[str, Any]]
    """``(options, control) -> options`` whose initial values are those of ``control``."""
    times: Callable[[Control], tuple[tuple[str, ...], np.ndarray]]
    """The control's times (s) and their names."""
    with_times: Callable[[Control, np.ndarray], Control]
    """The control with other times (in the order of :attr:`times`)."""
    describe: Callable[[Mapping[str, Any]], list[str]]
    """Printed lines of a control mapping (:meth:`Control.to_dict`) of the family."""
    bounds_name: str = "NAME"
    """What names a variable in ``bounds`` (``--bounds NAME=LO:HI``)."""
    bounds_example: str = ""
    starts_from: tuple[str, ...] | None = None
    """Names of the families whose controls :attr:`warm_start` can start from (None: any)."""
    make_control: Callable[..., Control] | None = field(default=None)
    """The control of ``simulate``'s options (default: ``control.create``)."""

    def __post_init__(self) -> None:
        names = [k for o in self.options for k in o.keys]
        for n in names:
            if names.count(n) > 1:
                raise ValueError(f"family {self.name}: two options named {n!r}")
        if self.ramp_option is not None and self.option(self.ramp_option) is None:
            raise ValueError(f"family {self.name}: no ramp option {self.ramp_option!r}")

    @property
    def name(self) -> str:
        return self.control.family

    @property
    def rate_option(self) -> str | None:
        """:attr:`ramp_option` (the name the studies read)."""
        return self.ramp_option

    def options_of(self, command: str) -> tuple[Option, ...]:
        return tuple(o for o in self.options if command in o.commands)

    def option(self, key: str, command: str | None = None) -> Option | None:
        """The option with this name or alias (of ``command``), else None."""
        for o in self.options if command is None else self.options_of(command):
            if key in o.keys:
                return o
        return None

    def option_of_flag(self, flag: str, command: str | None = None) -> Option | None:
        """The option with this command-line flag (of ``command``), else None."""
        for o in self.options if command is None else self.options_of(command):
            if flag in o.flags:
                return o
        return None

    @property
    def option_names(self) -> tuple[str, ...]:
        """The names of the options of the decision variables (a study file's keys)."""
        return tuple(o.name for o in self.options_of(OPTIMIZE))

    def canonical(self, options: Mapping[str, Any], command: str, where: str) -> dict[str, Any]:
        """``options`` by option name (aliases resolved); InputError naming ``where``
        for an unknown option or one given twice."""
        out: dict[str, Any] = {}
        for key, value in options.items():
            option = self.option(key, command)
            if option is None:
                raise InputError(
                    f"{where}: unknown option {key!r} of the {self.name} family (allowed: "
                    f"{', '.join(o.name for o in self.options_of(command))})"
                )
            if option.name in out:
                raise InputError(f"{where}: option {option.name!r} given twice (as {key!r})")
            out[option.name] = value
        return out

    def create(self, options: Mapping[str, Any], where: str | None = None) -> DecisionVariables:
        """The decision variables of ``options`` (those not given take ``create``'s
        defaults); InputError naming ``where`` for an unknown option or a bad value."""
        values = self.canonical(options, OPTIMIZE, where or "options")
        return _call(self.variables.create, values, where)

    def control_of(self, options: Mapping[str, Any], where: str | None = None) -> Control:
        """The control of ``simulate``'s options (those not given take their defaults)."""
        values = self.canonical(options, SIMULATE, where or "options")
        values = {o.name: values.get(o.name, o.default) for o in self.options_of(SIMULATE)}
        return _call(self.make_control or self.control.create, values, where)

    def accepts_start(self, family: type[Control]) -> bool:
        """Whether an optimisation of this family can start from a control of ``family``."""
        return self.starts_from is None or family.family in self.starts_from

    def check(self) -> None:
        """ValueError unless every keyword argument of the family's ``create`` functions is
        an option of its command, every option one of them, with a default where
        ``create`` has none."""
        targets = {SIMULATE: self.make_control or self.control.create,
                   OPTIMIZE: self.variables.create}  # fmt: skip
        for command, target in targets.items():
            parameters = inspect.signature(target).parameters
            names = {o.name for o in self.options_of(command)}
            if names != set(parameters):
                raise ValueError(
                    f"family {self.name}: the options of {command} {sorted(names)} are not the "
                    f"arguments of {target.__qualname__} {sorted(parameters)}"
                )


def _call(target: Callable[..., Any], values: Mapping[str, Any], where: str | None) -> Any:
    prefix = f"{where}: " if where else ""
    try:
        return target(**values)
    except InputError as err:
        raise InputError(f"{prefix}{err}") from None
    except (TypeError, ValueError) as err:
        raise InputError(f"{prefix}{err}") from None
