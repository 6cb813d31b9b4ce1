"""A study as the package holds it, once read: its conditions (manipulations and where
each control comes from), the comparisons to report, and what a runner asks of them (the
order and stages of the conditions, each condition's model).

:mod:`drake_jump.studies.format` reads a study file into these; :meth:`Study.to_dict`
writes one back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from drake_jump.control.base import Control
from drake_jump.control.registry import DEFAULT_FAMILY
from drake_jump.model.manipulations import (
    AppliedManipulations,
    ConditionSettings,
    apply_manipulations,
)
from drake_jump.model.params import ModelParameters
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.ocp.problem import DEFAULT as DEFAULT_LIMIT
from drake_jump.sim.model import Model, manipulated_model
from drake_jump.studies.numbers import DEFAULT_KEYS
from drake_jump.studies.schema import FAST_OPTIMIZER, optimizer_settings
from drake_jump.util.errors import DrakeJumpError, EquilibriumError, InputError

OPTIMISE, REUSE, EXPLICIT = "optimise", "reuse", "explicit"
"""Where a condition's control comes from: optimised, another condition's, or given."""


@dataclass(frozen=True)
class ConditionControl:
    """Where a condition's control comes from."""

    kind: str
    """:data:`OPTIMISE`, :data:`REUSE` or :data:`EXPLICIT`."""
    source: str | None = None
    """For REUSE: the condition whose (optimal) control is applied."""
    switch_times: tuple[float, ...] | None = None
    """For EXPLICIT switch times: switch time per MTC (SOL..HAM), s."""
    control: Control | None = None
    """For an EXPLICIT control mapping: the control."""
    family: type[Control] | None = None
    """For OPTIMISE: the family optimised (EXPLICIT: the given control's family)."""
    options: dict[str, Any] = field(default_factory=dict)
    """For OPTIMISE: keyword arguments of the family's decision variables' ``create``."""
    minimum_cm_height: float | str | None = DEFAULT_LIMIT
    """For OPTIMISE: how low the CM may go (m, a posture name, None: no limit;
    ``"default"``: the family's default)."""
    initial: str | None = None
    """For OPTIMISE: the condition whose optimal control is the initial guess."""
    seeds: int = 1
    """For OPTIMISE: optimisations with consecutive seeds from the settings' seed; the
    best is the condition's control, the spread of their optima shows convergence."""

    @property
    def needs(self) -> tuple[str, ...]:
        """The conditions whose control this one needs."""
        return tuple(n for n in (self.source, self.initial) if n is not None)

    def to_yaml(self) -> Any:
        """The control as written in a study file."""
        if self.kind == REUSE:
            return {"reuse": self.source}
        if self.kind == EXPLICIT:
            if self.switch_times is not None:  # the shorthand, as it was written
                return {"switch_times": list(self.switch_times)}
            return self.control.to_dict()
        out: dict[str, Any] = {}
        if self.family is not DEFAULT_FAMILY:
            out["family"] = self.family.family
        out.update(self.options)
        if self.minimum_cm_height != DEFAULT_LIMIT:
            out["minimum_cm_height"] = self.minimum_cm_height
        if self.initial is not None:
            out["initial"] = self.initial
        if self.seeds != 1:
            out["seeds"] = self.seeds
        return {"optimise": out} if out else OPTIMISE


@dataclass(frozen=True)
class Condition:
    """One condition: manipulations of the base model plus a control."""

    name: str
    manipulations: tuple[str, ...]
    """Normalised manipulation strings: the study's common ones, then the condition's."""
    control: ConditionControl
    description: str = ""
    start_from: str | None = None
    """The condition whose jump's lowest-CM posture is this one's start (key ``start``)."""
    posture_given: bool = False
    """Whether a ``posture:`` manipulation sets the start posture."""
    ramp_rate: float = math.inf
    """1/s: the ramp rate of a ``ramp-rate:`` manipulation (inf: none)."""

    @property
    def needs(self) -> tuple[str, ...]:
        """The conditions this one needs before it can run (control and start)."""
        out = list(self.control.needs)
        if self.start_from is not None and self.start_from not in out:
            out.append(self.start_from)
        return tuple(out)

    def apply(self, parameters: ModelParameters) -> AppliedManipulations:
        """The manipulated copy of ``parameters``, the settings and the applied strings."""
        return apply_manipulations(parameters, self.manipulations)

    def to_dict(self, common: Sequence[str] = ()) -> dict[str, Any]:
        """The condition as written in a study file (without the ``common`` prefix)."""
        own = self.manipulations[len(common) :]
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        out["manipulations"] = list(own)
        if self.start_from is not None:
            out["start"] = {"lowest_posture_of": self.start_from}
        out["control"] = self.control.to_yaml()
        return out


@dataclass(frozen=True)
class Pair:
    """Two conditions of a comparison: ``condition`` minus ``baseline``."""

    baseline: str
    condition: str
    label: str
    """Names the pair in tables and figures (default: the condition's name)."""
    x: float | None = None
    """The pair's position on the comparison's axis (None: none)."""


@dataclass(frozen=True)
class Comparison:
    """Conditions reported side by side: each pair's differences of summary keys.

    A list of conditions (``[a, b, c]``, or ``{conditions, baseline}``) compares every
    other condition with the baseline; ``pairs`` names the two conditions of each row.
    A comparison with ``keys`` (or a ``name``) gets a table and figures of those keys."""

    pairs: tuple[Pair, ...]
    conditions: tuple[str, ...]
    """Every condition of the comparison (for a list: as listed)."""
    baseline: str | None = None
    """The baseline of a list of conditions (None for explicit pairs)."""
    name: str | None = None
    """Names its files (tables, figures, reports); None: no table of its own."""
    description: str = ""
    keys: tuple[str, ...] = ()
    """Keys (:data:`~drake_jump.studies.numbers.COMPARABLE`) whose differences it reports."""
    axis: str | None = None
    """Label of the x axis of the pairs' ``x`` (None: the pairs side by side)."""
    explain: bool = False
    """Explain each pair's apex difference by the work and efficacy of the propulsion."""
    report: bool = False
    """Write a report (figures of both jumps) of each pair."""
    explicit_pairs: bool = field(default=False, repr=False)

    def to_yaml(self) -> Any:
        extras: dict[str, Any] = {}
        if self.name is not None:
            extras["name"] = self.name
        if self.description:
            extras["description"] = self.description
        if self.keys and self.keys != DEFAULT_KEYS:
            extras["keys"] = list(self.keys)
        if self.axis is not None:
            extras["axis"] = self.axis
        if self.explain:
            extras["explain"] = True
        if self.report:
            extras["report"] = True
        if self.explicit_pairs:
            pairs = []
            for p in self.pairs:
                entry: dict[str, Any] = {"baseline": p.baseline, "condition": p.condition}
                if p.label != p.condition:
                    entry["label"] = p.label
                if p.x is not None:
                    entry["x"] = p.x
                pairs.append(entry)
            return {**extras, "pairs": pairs}
        if self.baseline == self.conditions[0] and not extras:
            return list(self.conditions)
        return {**extras, "conditions": list(self.conditions), "baseline": self.baseline}


@dataclass(frozen=True)
class Study:
    """A validated study: the base model, its conditions and the comparisons."""

    name: str
    conditions: tuple[Condition, ...]
    """In file order."""
    comparisons: tuple[Comparison, ...]
    parameters: ModelParameters = field(repr=False, compare=False)
    """The base parameter set (unmanipulated)."""
    base_model: str = "revised"
    """The base model as written (key ``model``): a parameter-set name or a YAML path."""
    manipulations: tuple[str, ...] = ()
    """Normalised manipulations common to all conditions (already in each condition's)."""
    description: str = ""
    source: str = "<dict>"
    """The study file (provenance)."""
    published: dict[str, Any] = field(default_factory=dict, compare=False)
    """Published figures to put beside the study's (key ``published``): ``source`` (a
    citation) and ``conditions``, per condition name ``mtc_work_J`` (6, J, SOL..HAM),
    ``total_J`` and optionally ``efficacy_ratio``."""
    heel_contact: bool = False
    """Every condition stands on toe and heel (key ``heel_contact``)."""
    optimizer: dict[str, Any] = field(default_factory=dict)
    """Optimiser settings of the study (key ``optimizer``; the keys of
    :class:`~drake_jump.studies.schema.OptimizerEntry`)."""
    fast: dict[str, Any] = field(default_factory=dict)
    """Optimiser settings in fast mode (key ``fast``; default :data:`FAST_OPTIMIZER`)."""

    @property
    def names(self) -> tuple[str, ...]:
        """Condition names in file order."""
        return tuple(c.name for c in self.conditions)

    def condition(self, name: str) -> Condition:
        """The condition called ``name`` (InputError if none)."""
        for c in self.conditions:
            if c.name == name:
                return c
        raise InputError(
            f"study {self.name!r}: no condition {name!r} (has {', '.join(self.names)})"
        )

    def family(self, name: str) -> type[Control]:
        """The stimulation family of condition ``name``'s control (a ``reuse`` has its
        source's)."""
        control = self.condition(name).control
        while control.kind == REUSE:
            control = self.condition(control.source).control
        return control.family

    def order(self) -> tuple[Condition, ...]:
        """All conditions, each after the conditions it needs, otherwise in file order.

        (Repeatedly the first condition in file order whose needs are done.)
        """
        done: list[Condition] = []
        names: set[str] = set()
        pending = list(self.conditions)
        while pending:
            ready = next(c for c in pending if set(c.needs) <= names)
            pending.remove(ready)
            done.append(ready)
            names.add(ready.name)
        return tuple(done)

    def stages(self) -> tuple[tuple[Condition, ...], ...]:
        """Conditions grouped so that each group needs only earlier groups (parallel-ready).

        Stage 0 holds the conditions that need none; stage k those whose needs lie in
        stages up to k-1, one of them in k-1; file order within a stage.
        """
        level: dict[str, int] = {}
        for c in self.order():
            level[c.name] = 1 + max((level[n] for n in c.needs), default=-1)
        depth = max(level.values()) + 1
        return tuple(tuple(c for c in self.conditions if level[c.name] == k) for k in range(depth))

    def dependents(self, name: str) -> tuple[str, ...]:
        """Conditions that need ``name`` (its control or its jump), directly or through
        others, in file order."""
        self.condition(name)
        out: set[str] = set()
        frontier = [name]
        while frontier:
            current = frontier.pop(0)
            for c in self.conditions:
                if current in c.needs and c.name not in out:
                    out.add(c.name)
                    frontier.append(c.name)
        return tuple(c for c in self.names if c in out)

    def apply(self, name: str) -> AppliedManipulations:
        """Condition ``name``'s manipulated parameters, settings and applied strings.

        Raises ParameterError (or InputError for an impossible squat depth) when its
        manipulations make the set invalid.
        """
        return self.condition(name).apply(self.parameters)

    def model(self, name: str, check_equilibrium: bool = True) -> tuple[Model, ConditionSettings]:
        """The Model of condition ``name`` (recording its manipulations, with the heel
        contact on when the study or the condition's family needs it) and its settings.

        With ``check_equilibrium`` the static equilibrium of the condition's start
        posture is solved now (and cached in the Model), so an invalid condition fails
        here with a DrakeJumpError naming the condition, before any simulation.
        """
        fam = self.family(name)
        try:
            applied = self.apply(name)
            model = manipulated_model(applied)
            if self.heel_contact:
                model = model.with_heel_contact()
            model = model.for_control(fam)
            if check_equilibrium:
                posture = self.start_posture(name, applied.settings)
                try:
                    model.initial_state(posture=posture, control=fam)
                except EquilibriumError as err:
                    label = ", ".join(applied.manipulations) or "no manipulation"
                    raise EquilibriumError(f"[{label}] {err}") from None
            return model, applied.settings
        except DrakeJumpError as err:
            raise type(err)(f"condition {name!r}: {err}") from None

    def start_posture(self, name: str, settings: ConditionSettings) -> str | None:
        """The posture condition ``name`` starts from: its ``posture:`` manipulation's,
        else None (its family's start posture, :meth:`Model.start_posture`)."""
        if self.condition(name).posture_given:
            return settings.posture_name
        return None

    def optimizer_settings(self, fast: bool = False) -> OptimizerSettings:
        """The optimiser settings of the study's ``optimizer`` (``fast``: its ``fast``
        settings, default :data:`FAST_OPTIMIZER`)."""
        return optimizer_settings((self.fast or FAST_OPTIMIZER) if fast else self.optimizer)

    def to_dict(self) -> dict[str, Any]:
        """The study in the file format (normalised strings; reads back as an equal Study)."""
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        out["model"] = self.base_model
        if self.heel_contact:
            out["heel_contact"] = True
        out["manipulations"] = list(self.manipulations)
        if self.optimizer:
            out["optimizer"] = dict(self.optimizer)
        if self.fast:
            out["fast"] = dict(self.fast)
        out["conditions"] = [c.to_dict(self.manipulations) for c in self.conditions]
        out["comparisons"] = [c.to_yaml() for c in self.comparisons]
        return out


__all__ = [
    "EXPLICIT",
    "OPTIMISE",
    "REUSE",
    "Comparison",
    "Condition",
    "ConditionControl",
    "Pair",
    "Study",
]
