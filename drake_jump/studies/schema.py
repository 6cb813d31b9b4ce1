"""The schema of study files and sweep files, and of the optimiser settings that files and
commands share: dataclasses checked by :func:`drake_jump.util.schema.load_typed`.

The loader of each format (:mod:`drake_jump.studies.format`,
:mod:`drake_jump.studies.sweep`) first checks a file's shape against these dataclasses
(unknown keys, types, ranges: one line naming the file and the key), then what the
values mean (manipulations, families, conditions named by others). The documentation of
both formats (``docs/file_formats.md``) is generated from here by
``python -m drake_jump.studies.schema``, and a test keeps it equal to what this module
generates.

:class:`OptimizerEntry` is the one description of the optimiser settings a user can
set: the keys of a file's ``optimizer`` and ``fast`` mappings and the flags of
``drake-jump optimize`` and ``drake-jump study`` (the same names: ``max_evaluations``
and ``--max-evaluations``). CMA-ES settings have plain names (it is the default back
end); those of the other back ends start with its name (``nlopt_algorithm``,
``ipopt_tol``).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from annotated_types import Ge, Gt, Len, Lt, MinLen

from drake_jump.control.registry import SPECS
from drake_jump.ocp.optimizer import (
    DEFAULT_MAX_EVALUATIONS,
    CmaesSettings,
    GradientSettings,
    IpoptSettings,
    NloptSettings,
    OptimizerSettings,
)
from drake_jump.util.errors import InputError
from drake_jump.util.schema import key, load_typed, schema, schema_markdown

Positive = Annotated[float, Gt(0)]
NonNegative = Annotated[float, Ge(0)]
Whole = Annotated[int, Ge(1)]

_METHOD = Literal["cmaes", "nlopt", "cmaes+nlopt", "ipopt", "gradient", "cmaes+gradient"]


@schema
class OptimizerEntry:
    """Settings of every optimisation (key ``optimizer``; key ``fast``: those of fast
    mode, default 160 jumps and a population of 8). Every key is also a flag of
    ``drake-jump optimize`` and ``drake-jump study`` (``max_evaluations``:
    ``--max-evaluations``)."""

    method: _METHOD = key(
        "cmaes",
        help="back end: CMA-ES, Drake's NLopt, CMA-ES polished by NLopt, Drake's IPOPT "
        "(the free-form family), the jump's gradient (SNOPT, IPOPT or L-BFGS), or CMA-ES "
        "polished by the gradient",
        aliases=("--optimizer",),
    )
    seed: Annotated[int, Ge(0), Lt(2**32)] = key(0, help="seed of CMA-ES's random generator")
    max_evaluations: Whole = key(
        DEFAULT_MAX_EVALUATIONS, help="budget of jumps per optimisation", aliases=("--budget",)
    )
    popsize: Annotated[int, Ge(2)] = key(
        CmaesSettings.popsize, help="CMA-ES: candidates per generation"
    )
    sigma0: Positive = key(
        CmaesSettings.sigma0, help="CMA-ES: initial step size, in units of each variable's scale"
    )
    tolfun_m: NonNegative = key(
        CmaesSettings.tolfun_m,
        unit="m",
        help="CMA-ES: stop when the apexes of recent generations agree within this "
        "(pycma's tolfun)",
        aliases=("--tolfun",),
    )
    stall_tol_m: NonNegative = key(
        CmaesSettings.stall_tol_m,
        unit="m",
        help="CMA-ES: stop when the best apex gained less than this over the stall window",
    )
    stall_generations: Whole | None = key(
        CmaesSettings.stall_generations,
        help="CMA-ES: generations of the stall window (none: 10 + 30 n / popsize)",
    )
    stall_median_gap_m: NonNegative = key(
        CmaesSettings.stall_median_gap_m,
        unit="m",
        help="CMA-ES: the stall test also needs the generation's median apex this close "
        "to the best",
    )
    nlopt_algorithm: str = key(
        NloptSettings.algorithm,
        help="NLopt: a derivative-free algorithm (LN_BOBYQA, LN_COBYLA, LN_SBPLX, ...)",
    )
    nlopt_xtol_abs_s: NonNegative = key(
        NloptSettings.xtol_abs_s, unit="s", help="NLopt: stop when a step moves every variable less"
    )
    nlopt_ftol_abs_m: NonNegative = key(
        NloptSettings.ftol_abs_m, unit="m", help="NLopt: stop when a step changes the apex less"
    )
    nlopt_polish_radius: NonNegative = key(
        NloptSettings.polish_radius,
        help="cmaes+nlopt: half-width of the polishing box, in CMA-ES's final standard deviations",
    )
    nlopt_evaluations_per_checkpoint: Whole = key(
        NloptSettings.evaluations_per_checkpoint,
        help="NLopt: jumps between checkpoints and progress entries",
    )
    ipopt_fd_step: Positive = key(
        IpoptSettings.fd_step,
        help="IPOPT: step of the finite differences, in units of each variable's scale",
    )
    ipopt_tol: Positive = key(IpoptSettings.tol, help="IPOPT: convergence tolerance (its tol)")
    ipopt_max_iterations: Whole = key(
        IpoptSettings.max_iterations, help="IPOPT: most iterations (its max_iter)"
    )
    ipopt_mu_init: Positive = key(
        IpoptSettings.mu_init, help="IPOPT: initial barrier parameter (its mu_init)"
    )
    gradient_solver: Literal["snopt", "ipopt", "lbfgs"] = key(
        GradientSettings.solver, help="gradient back end: the solver given the jump's gradient"
    )
    gradient_tol: Positive = key(
        GradientSettings.tol, help="gradient back end: optimality tolerance (mm, scaled)"
    )
    gradient_max_iterations: Whole = key(
        GradientSettings.max_iterations, help="gradient back end: most (major) iterations"
    )
    gradient_rtol: Positive = key(
        GradientSettings.rtol,
        help="gradient back end: relative tolerance of the integrator for its jumps",
    )

    def settings(self) -> OptimizerSettings:
        """The :class:`~drake_jump.ocp.optimizer.OptimizerSettings` of these keys
        (InputError for a value the back end refuses, e.g. an unknown NLopt algorithm)."""
        values = dataclasses.asdict(self)
        groups: dict[str, dict[str, Any]] = {"cmaes": {}, "nlopt": {}, "ipopt": {}, "gradient": {}}
        top: dict[str, Any] = {}
        for name, value in values.items():
            backend, _, rest = name.partition("_")
            if backend in ("nlopt", "ipopt", "gradient"):
                groups[backend][rest] = value
            elif name in ("method", "seed", "max_evaluations"):
                top[name] = value
            else:
                groups["cmaes"][name] = value
        return OptimizerSettings(
            **top,
            cmaes=CmaesSettings(**groups["cmaes"]),
            nlopt=NloptSettings(**groups["nlopt"]),
            ipopt=IpoptSettings(**groups["ipopt"]),
            gradient=GradientSettings(**groups["gradient"]),
        )


def entry_values(settings: OptimizerSettings) -> dict[str, Any]:
    """The keys of :class:`OptimizerEntry` that make ``settings`` (the inverse of
    :meth:`OptimizerEntry.settings`)."""
    out: dict[str, Any] = {
        "method": settings.method,
        "seed": settings.seed,
        "max_evaluations": settings.max_evaluations,
        **dataclasses.asdict(settings.cmaes),
    }
    for backend in ("nlopt", "ipopt", "gradient"):
        out |= {
            f"{backend}_{k}": v for k, v in dataclasses.asdict(getattr(settings, backend)).items()
        }
    return out


def with_options(
    settings: OptimizerSettings, options: Mapping[str, Any], where: str = "options"
) -> OptimizerSettings:
    """``settings`` with some keys of :class:`OptimizerEntry` changed (checked as in a
    file; InputError naming ``where``)."""
    return optimizer_settings({**entry_values(settings), **options}, where)


FAST_OPTIMIZER: dict[str, Any] = {"max_evaluations": 160, "popsize": 8}
"""The optimiser settings of fast mode when a file gives none (key ``fast``)."""


def optimizer_settings(
    values: Mapping[str, Any] | None, where: str = "optimizer"
) -> OptimizerSettings:
    """The settings of a file's ``optimizer`` (or ``fast``) mapping, or of the options of
    a command (keys of :class:`OptimizerEntry`); InputError naming ``where`` if bad."""
    entry = load_typed(OptimizerEntry, dict(values or {}), where)
    try:
        return entry.settings()
    except InputError as err:
        raise InputError(f"{where}: {err}" if where else str(err)) from None


# ----------------------------------------------------------------------------- study files


Manipulations = list[str] | None
_MANIPULATIONS_HELP = (
    "manipulation strings (drake_jump.model.manipulations), e.g. `strengthen:VAS,RF:1.2`"
)


@schema
class StartEntry:
    """Where a condition starts (key ``start``)."""

    lowest_posture_of: str = key(
        help="start at rest in the posture of the lowest CM of this condition's jump"
    )


@schema
class ControlChoice:
    """A condition's control as a mapping without ``family``: one of these keys."""

    optimise: str | dict[str, Any] | None = key(
        None,
        help="a family's name, or a mapping of `family`, the family's options, "
        "`minimum_cm_height` (m, a posture or null), `initial` (a condition whose optimum "
        "starts this one) and `seeds` (optimisations with consecutive seeds)",
    )
    optimize: str | dict[str, Any] | None = key(None, help="the same as `optimise`")
    reuse: str | None = key(None, help="the optimal control of another condition")
    switch_times: list[float] | dict[str, float] | None = key(
        None, unit="s", help="explicit switch times, SOL..HAM (a list or a mapping)"
    )


@schema
class ConditionEntry:
    """One condition (an entry of ``conditions``): manipulations of the base model and a
    control."""

    name: str = key(help="unique; letters, digits and _ . + - (it names the result files)")
    description: str | None = key(None, help="a sentence on the condition")
    manipulations: Manipulations = key(None, help=_MANIPULATIONS_HELP + ", after the study's")
    start: StartEntry | None = key(None, help="start from another condition's lowest posture")
    control: str | list[float] | dict[str, Any] = key(
        "optimise",
        help="`optimise` (the switch-time family's defaults), a mapping of ControlChoice, "
        "six switch times (s, SOL..HAM), or a control mapping with `family` (as in a "
        "result file); the options of each family are listed below",
    )


@schema
class PairEntry:
    """Two conditions of a named comparison (an entry of ``pairs``)."""

    baseline: str = key(help="the condition subtracted")
    condition: str = key(help="the condition compared with it")
    label: str | int | float | None = key(None, help="names the pair (default: the condition)")
    x: float | str | None = key(
        None, help="the pair's position on the comparison's axis (a number, or `inf`)"
    )


@schema
class ComparisonEntry:
    """A comparison (an entry of ``comparisons``): a list of conditions (the first, or
    ``baseline``, compared with each other), or named pairs with keys, figures and
    reports. A plain list of names is a comparison too."""

    name: str | None = key(None, help="names its files (needed with keys, explain, report)")
    description: str | None = key(None, help="a sentence on the comparison")
    conditions: list[str] | None = key(None, help="condition names (or give pairs)")
    baseline: str | None = key(None, help="the baseline of conditions (default: the first)")
    pairs: list[PairEntry] | None = key(None, help="explicit pairs (or give conditions)")
    keys: list[str] | None = key(
        None,
        help="summary keys whose differences it reports (drake_jump.studies.numbers"
        ".COMPARABLE; default with a name: apex, total MTC work, efficacy)",
    )
    axis: str | None = key(None, help="label of the x axis of the pairs' x")
    explain: bool = key(False, help="explain each apex difference by work and efficacy")
    report: bool = key(False, help="write a report of each pair's two jumps")


@schema
class PublishedFigures:
    """Published figures of one condition."""

    mtc_work_J: Annotated[list[float], Len(6, 6)] = key(
        unit="J", help="MTC work of SOL, GAS, VAS, RF, GLU, HAM"
    )
    total_J: float = key(unit="J", help="total MTC work")
    efficacy_ratio: float | None = key(None, help="efficacy (effective energy / MTC work)")


@schema
class PublishedEntry:
    """Published figures to put beside the study's (key ``published``)."""

    source: str = key(help="the citation")
    conditions: dict[str, PublishedFigures] = key(help="per condition name")


@schema
class StudyFile:
    """A study: a base model, its conditions (manipulations and a control each) and the
    comparisons to report. Run by ``drake-jump study FILE``."""

    conditions: Annotated[list[ConditionEntry], MinLen(1)] = key(
        help="the conditions, in the order of the study's tables"
    )
    name: str | None = key(None, help="the study's name (default: the file's name)")
    description: str | None = key(None, help="a paragraph on the study")
    model: str = key(
        "revised", help="a parameter-set name or a parameter YAML file (relative to this file)"
    )
    heel_contact: bool = key(False, help="every condition stands on toe and heel")
    manipulations: Manipulations = key(None, help=_MANIPULATIONS_HELP + ", of every condition")
    optimizer: OptimizerEntry | None = key(None, help="settings of every optimisation")
    fast: OptimizerEntry | None = key(None, help="the settings in fast mode (`--fast`)")
    comparisons: list[ComparisonEntry | list[str] | str] | None = key(
        None, help="what to compare (default: every condition with the first)"
    )
    published: PublishedEntry | None = key(None, help="published figures to compare with")


# ----------------------------------------------------------------------------- sweep files

Factors = list[float] | float | None
Targets = str | list[str] | None


@schema
class TornadoBlock:
    """A block of a tornado (an entry of ``tornado``): properties scaled one target at a
    time."""

    property: str | None = key(None, help="a property (drake_jump.studies.sweep.PROPERTIES)")
    properties: str | list[str] | None = key(None, help="several properties (or give property)")
    muscles: Targets = key(None, help="MTC names, `VAS,RF` or ALL (properties of MTCs)")
    segments: Targets = key(None, help="segment names or ALL (properties of segments)")
    factors: Factors = key(None, help="factors of the property (default: the sweep's)")


@schema
class AxisEntry:
    """An axis of a grid: a property of targets scaled together."""

    property: str = key(help="a property (drake_jump.studies.sweep.PROPERTIES)")
    muscles: Targets = key(None, help="MTC names scaled together, or ALL")
    segments: Targets = key(None, help="segment names scaled together, or ALL")
    factors: Factors = key(None, help="the factors along the axis")
    label: str | None = key(None, help="names the axis (default: targets and property)")


@schema
class GridEntry:
    """A grid (an entry of ``grids``): every combination of two or three axes."""

    name: str = key(help="names its files; letters, digits and _ . + -")
    description: str | None = key(None, help="a sentence on the grid")
    axes: list[AxisEntry] | None = key(None, help="two or three axes")


@schema
class SweepSection:
    """The points of a sweep (key ``sweep``)."""

    factors: Factors = key(None, help="default factors of the tornado blocks")
    tornado: list[TornadoBlock] | TornadoBlock | None = key(
        None, help="one property of one target at a time"
    )
    grids: list[GridEntry] | None = key(None, help="every combination, re-optimised")


@schema
class SweepFile:
    """A sensitivity sweep: a study whose points are generated, each re-optimised. Run by
    ``drake-jump study FILE``."""

    sweep: SweepSection = key(help="the tornado and the grids")
    name: str | None = key(None, help="the sweep's name (default: the file's name)")
    description: str | None = key(None, help="a paragraph on the sweep")
    model: str = key(
        "revised", help="a parameter-set name or a parameter YAML file (relative to this file)"
    )
    manipulations: Manipulations = key(None, help=_MANIPULATIONS_HELP + ", of every point")
    control: str | dict[str, Any] | None = key(
        None,
        help="the family optimised at every point and its options, as a condition's "
        "`optimise` (a family's name, or a mapping of `family`, its options and "
        "`minimum_cm_height`; default: the switch-time family's defaults)",
    )
    optimizer: OptimizerEntry | None = key(None, help="settings of every optimisation")
    fast: OptimizerEntry | None = key(None, help="the settings in fast mode (`--fast`)")


# ----------------------------------------------------------------------------- documentation

DOCS_PATH = "docs/file_formats.md"
"""The generated documentation of the formats, relative to the repository."""


def families_markdown(level: int = 2) -> str:
    """The options of every registered stimulation family (its description,
    :class:`~drake_jump.control.spec.FamilySpec`): the keys of a condition's
    ``control: {optimise: {family: NAME, KEY: VALUE}}`` and the flags of ``simulate`` and
    ``optimize --control NAME``."""
    parts = [
        f"{'#' * level} Stimulation families\n\n"
        "The options of each family: in a study file the keys of `control: {optimise: "
        "{family: NAME, KEY: VALUE}}` (an `optimise` option) or of a control mapping; on "
        "the command line the flags of `drake-jump simulate` and `drake-jump optimize "
        "--control NAME`. A `ramp-rate:R` manipulation sets the family's ramp option.\n\n"
    ]
    for name, spec in SPECS.items():
        ramp = f" Its ramp option: `{spec.ramp_option}`." if spec.ramp_option else ""
        parts.append(f"{'#' * (level + 1)} `{name}`\n\n{_first_line(spec.control)}{ramp}\n\n")
        parts.append("| key (aliases) | flag | for | type | unit | meaning |\n")
        parts.append("|---|---|---|---|---|---|\n")
        for option in spec.options:
            keys = ", ".join(f"`{k}`" for k in option.keys)
            flags = ", ".join(f"`{f}`" for f in option.flags)
            uses = " and ".join(option.commands)
            text = option.describe().replace("|", "\\|")
            parts.append(
                f"| {keys} | {flags} | {uses} | {option.type.name} | {option.unit} | {text} |\n"
            )
        parts.append("\n")
    return "".join(parts)


def _first_line(cls: type) -> str:
    return " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split()).replace("``", "`")


def formats_markdown() -> str:
    """The documentation of the study and sweep formats, generated from the schema and
    the families' descriptions."""
    return (
        "# Study and sweep files\n\n"
        "Generated from `drake_jump/studies/schema.py` and the families' descriptions by "
        "`python -m drake_jump.studies.schema > docs/file_formats.md`; do not edit by hand. "
        "Every key is checked when a file is read (unknown keys, types, ranges), before "
        "anything runs; a problem is one line naming the file and the key.\n\n"
        + schema_markdown(StudyFile, "Study files")
        + families_markdown()
        + schema_markdown(SweepFile, "Sweep files")
    )


if __name__ == "__main__":
    sys.stdout.write(formats_markdown())
