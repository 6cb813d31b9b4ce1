"""Study files: conditions (manipulations + control) and the comparisons to report.

A study is a YAML file; it is read and validated completely by :func:`load_study`
before anything is simulated, and every problem is one line naming the file (and
the condition)::

    name: strengthening                 # optional; default: the file name
    description: >                      # optional
      VAS and RF strengthened by 20 %.
    model: revised                      # optional; a parameter-set name or a YAML path
                                        # (relative to the study file); default revised
    manipulations: []                   # optional; applied to every condition, first
    conditions:                         # required, at least one
      - name: reference                 # required, unique; letters, digits, _ . + -
        control: optimise               # optional, default optimise (also: optimize)
      - name: stronger_not_reoptimised
        description: old control        # optional
        manipulations:                  # optional; strings of drake_jump.model.manipulations
          - "strengthen:VAS,RF:1.2"
        control:
          reuse: reference              # the optimal switch times of another condition
      - name: explicit_times
        control:
          switch_times: [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]  # s, SOL..HAM
          # (or a mapping SOL: 0.111, ..., or the bare list as the control)
    comparisons:                        # optional; default: all conditions, in file order
      - [reference, stronger_not_reoptimised]           # a list: the first is the baseline
      - {conditions: [a, b, c], baseline: b}            # or a mapping with a baseline

Quote manipulation strings in YAML flow lists (``["strengthen:VAS,RF:1.2"]``): an
unquoted comma there splits the string.

The loader rejects, before any simulation: unknown keys, an unknown manipulation,
muscle, posture or parameter path, a bad number, a ``reuse`` of a missing condition,
a cycle among ``reuse``s, bad switch times, duplicate or malformed names and
comparisons of unknown conditions. A condition whose manipulations make the model
invalid (a non-physical value, no equilibrium in its posture) is *not* a file error:
:meth:`Study.model` raises a :class:`~drake_jump.util.errors.DrakeJumpError` for it, which a
runner reports for that condition before going on (with :meth:`Study.dependents`
also skipping the conditions that reuse its switch times).

A runner iterates :meth:`Study.order` (every ``reuse`` after its source) or
:meth:`Study.stages` (groups that can run in parallel), and for each condition builds
``model, settings = study.model(name)``: a :class:`~drake_jump.sim.simulation.Model` that
records the condition's manipulation strings, and the start posture and ramp rate to
simulate with (``settings.simulate_options()``). A ``reuse`` condition starts from its
own model's equilibrium, with the source's switch times.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from drake_jump.model.manipulations import (
    AppliedManipulations,
    ConditionSettings,
    apply_manipulations,
    check_manipulations,
)
from drake_jump.model.params import (
    BUILTIN_SETS,
    MUSCLE_NAMES,
    ModelParameters,
    load_parameters,
    read_yaml,
)
from drake_jump.model.resources import model_directory
from drake_jump.util.errors import DrakeJumpError, InputError

if TYPE_CHECKING:
    from drake_jump.sim.simulation import Model

BUILTIN_STUDIES: tuple[str, ...] = ("strengthening", "gastrocnemius", "compliance", "squat-depth")
"""Studies shipped with the package (``sdf/study_NAME.yaml``), runnable by name."""

OPTIMISE, REUSE, EXPLICIT = "optimise", "reuse", "explicit"
"""The three kinds of control of a condition."""

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
_STUDY_KEYS = (
    "name",
    "description",
    "model",
    "manipulations",
    "conditions",
    "comparisons",
    "published",
)
_PUBLISHED_KEYS = ("source", "conditions")
_PUBLISHED_VALUE_KEYS = ("mtc_work_J", "total_J", "efficacy_ratio")
_CONDITION_KEYS = ("name", "description", "manipulations", "control")


# ============================================================================ data


@dataclass(frozen=True)
class Control:
    """How a condition's switch times are found."""

    kind: str
    """:data:`OPTIMISE`, :data:`REUSE` or :data:`EXPLICIT`."""
    source: str | None = None
    """For REUSE: the condition whose (optimal) switch times are applied."""
    switch_times: tuple[float, ...] | None = None
    """For EXPLICIT: switch time per MTC (SOL..HAM), s."""

    def to_yaml(self) -> Any:
        """The control as written in a study file."""
        if self.kind == REUSE:
            return {"reuse": self.source}
        if self.kind == EXPLICIT:
            return {"switch_times": list(self.switch_times)}
        return OPTIMISE


@dataclass(frozen=True)
class Condition:
    """One condition: manipulations of the base model plus a control."""

    name: str
    manipulations: tuple[str, ...]
    """Normalised manipulation strings: the study's common ones, then the condition's."""
    control: Control
    description: str = ""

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
        out["control"] = self.control.to_yaml()
        return out


@dataclass(frozen=True)
class Comparison:
    """Conditions to report side by side, with differences from ``baseline``."""

    conditions: tuple[str, ...]
    baseline: str

    def to_yaml(self) -> Any:
        if self.baseline == self.conditions[0]:
            return list(self.conditions)
        return {"conditions": list(self.conditions), "baseline": self.baseline}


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

    def order(self) -> tuple[Condition, ...]:
        """All conditions, each ``reuse`` after its source, otherwise in file order.

        (Repeatedly the first condition in file order whose source is done.)
        """
        done: list[Condition] = []
        names: set[str] = set()
        pending = list(self.conditions)
        while pending:
            ready = next(c for c in pending if c.control.kind != REUSE or c.control.source in names)
            pending.remove(ready)
            done.append(ready)
            names.add(ready.name)
        return tuple(done)

    def stages(self) -> tuple[tuple[Condition, ...], ...]:
        """Conditions grouped so that each group needs only earlier groups (parallel-ready).

        Stage 0 holds the optimised and explicit conditions; stage k the ``reuse``s of
        stage k-1 conditions; file order within a stage.
        """
        level: dict[str, int] = {}
        for c in self.conditions:
            chain, node = [], c
            while node.name not in level and node.control.kind == REUSE:
                chain.append(node)
                node = self.condition(node.control.source)
            base = level.setdefault(node.name, 0)
            for k, n in enumerate(reversed(chain), start=1):
                level[n.name] = base + k
        depth = max(level.values()) + 1
        return tuple(tuple(c for c in self.conditions if level[c.name] == k) for k in range(depth))

    def dependents(self, name: str) -> tuple[str, ...]:
        """Conditions that reuse ``name``'s switch times, directly or through others."""
        self.condition(name)
        out: list[str] = []
        frontier = [name]
        while frontier:
            current = frontier.pop(0)
            for c in self.conditions:
                if c.control.kind == REUSE and c.control.source == current:
                    out.append(c.name)
                    frontier.append(c.name)
        return tuple(c for c in self.names if c in out)

    def apply(self, name: str) -> AppliedManipulations:
        """Condition ``name``'s manipulated parameters, settings and applied strings.

        Raises ParameterError (or InputError for an impossible squat depth) when its
        manipulations make the set invalid.
        """
        return self.condition(name).apply(self.parameters)

    def model(self, name: str, check_equilibrium: bool = True) -> tuple[Model, ConditionSettings]:
        """The Model of condition ``name`` (recording its manipulations) and its settings.

        With ``check_equilibrium`` the start posture's static equilibrium is solved now
        (and cached in the Model), so an invalid condition fails here with a
        DrakeJumpError naming the condition, before any simulation.
        """
        try:
            applied = self.apply(name)
            return applied.model(check_equilibrium=check_equilibrium), applied.settings
        except DrakeJumpError as err:
            raise type(err)(f"condition {name!r}: {err}") from None

    def to_dict(self) -> dict[str, Any]:
        """The study in the file format (normalised strings; reads back as an equal Study)."""
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        out["model"] = self.base_model
        out["manipulations"] = list(self.manipulations)
        out["conditions"] = [c.to_dict(self.manipulations) for c in self.conditions]
        out["comparisons"] = [c.to_yaml() for c in self.comparisons]
        return out


# ============================================================================ loading


def builtin_study_path(name: str) -> Path:
    """File of a built-in study (``sdf/study_NAME.yaml``, shipped as package data)."""
    if name not in BUILTIN_STUDIES:
        raise InputError(
            f"unknown study {name!r}: built-in studies are {', '.join(BUILTIN_STUDIES)}"
        )
    return model_directory() / f"study_{name}.yaml"


def builtin_study(name: str) -> Study:
    """A built-in study by name: ``strengthening``, ``gastrocnemius``, ``compliance``,
    ``squat-depth``."""
    return load_study_file(builtin_study_path(name))


def load_study(name_or_path: str | Path) -> Study:
    """A built-in study by name, or a study file by path."""
    text = str(name_or_path)
    if text in BUILTIN_STUDIES:
        return builtin_study(text)
    if text.endswith((".yaml", ".yml")) or "/" in text or Path(text).exists():
        return load_study_file(text)
    raise InputError(
        f"unknown study {text!r}: use one of {', '.join(BUILTIN_STUDIES)} or a YAML file path"
    )


def load_study_file(path: str | Path) -> Study:
    """Read and validate a study file; InputError (one line, naming the file) on any problem."""
    path = Path(path)
    try:
        data = read_yaml(path, "study file")
    except DrakeJumpError as err:
        raise InputError(str(err)) from None
    return study_from_dict(data, source=str(path), base_dir=path.parent, default_name=path.stem)


def study_from_dict(
    data: Any,
    source: str = "<dict>",
    base_dir: Path | None = None,
    default_name: str | None = None,
) -> Study:
    """Validate a study mapping (the file format); InputError whose message starts with ``source``.

    ``base_dir`` resolves a relative ``model`` path; ``default_name`` names a study
    without a ``name`` key.
    """
    try:
        return _study_from_dict(data, source, base_dir, default_name)
    except DrakeJumpError as err:
        message = str(err)
        if not message.startswith(source):
            message = f"{source}: {message}"
        raise InputError(message) from None


def _keys(mapping: Any, where: str, allowed: tuple[str, ...], required: tuple[str, ...]):
    if not isinstance(mapping, Mapping):
        raise InputError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    for key in mapping:
        if key not in allowed:
            raise InputError(f"{where}: unknown key {key!r} (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in mapping:
            raise InputError(f"{where}: missing key {key!r}")
    return mapping


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str) or not _NAME.match(value):
        raise InputError(
            f"{where}: name {value!r} must be a string of letters, digits and _ . + - "
            "(it names the result files)"
        )
    return value


def _string_list(value: Any, where: str) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str) or not isinstance(value, list):
        raise InputError(f"{where}: expected a list of manipulation strings, got {value!r}")
    return value


def _study_from_dict(data, source, base_dir, default_name) -> Study:
    data = _keys(data, "top level", _STUDY_KEYS, ("conditions",))
    name = _name(data.get("name", default_name or "study"), "top level")
    description = data.get("description", "") or ""
    if not isinstance(description, str):
        raise InputError("description: expected a string")
    model = data.get("model", "revised")
    if not isinstance(model, str) or not model:
        raise InputError(f"model: expected a parameter-set name or a YAML path, got {model!r}")
    parameters = _load_model(model, base_dir)
    common = _string_list(data.get("manipulations"), "manipulations")
    try:
        common = [m.text for m in check_manipulations(parameters, common)]
    except InputError as err:
        raise InputError(f"manipulations: {err}") from None

    raw_conditions = data["conditions"]
    if not isinstance(raw_conditions, list) or not raw_conditions:
        raise InputError("conditions: expected a non-empty list of conditions")
    conditions: list[Condition] = []
    for i, raw in enumerate(raw_conditions):
        where = f"conditions[{i}]"
        raw = _keys(raw, where, _CONDITION_KEYS, ("name",))
        cname = _name(raw["name"], where)
        where = f"condition {cname!r}"
        if cname in (c.name for c in conditions):
            raise InputError(f"{where}: a second condition of that name")
        own = _string_list(raw.get("manipulations"), f"{where}: manipulations")
        try:
            parsed = check_manipulations(parameters, [*common, *own])
        except InputError as err:
            raise InputError(f"{where}: {err}") from None
        cdesc = raw.get("description", "") or ""
        if not isinstance(cdesc, str):
            raise InputError(f"{where}: description: expected a string")
        conditions.append(
            Condition(
                name=cname,
                manipulations=tuple(m.text for m in parsed),
                control=_control(raw.get("control", OPTIMISE), where),
                description=cdesc.strip(),
            )
        )
    _check_reuse(conditions)
    names = [c.name for c in conditions]
    comparisons = _comparisons(data.get("comparisons"), names)
    published = _published(data.get("published"), names)
    return Study(
        published=published,
        name=name,
        description=description.strip(),
        base_model=model,
        parameters=parameters,
        manipulations=tuple(common),
        conditions=tuple(conditions),
        comparisons=comparisons,
        source=source,
    )


def _published(value: Any, names: list[str]) -> dict[str, Any]:
    if value is None:
        return {}
    value = _keys(value, "published", _PUBLISHED_KEYS, _PUBLISHED_KEYS)
    if not isinstance(value["source"], str):
        raise InputError("published.source: expected a citation string")
    conditions = value["conditions"]
    if not isinstance(conditions, Mapping):
        raise InputError("published.conditions: expected a mapping of condition names")
    out: dict[str, Any] = {}
    for cname, figures in conditions.items():
        where = f"published.conditions.{cname}"
        if cname not in names:
            raise InputError(f"{where}: no condition of that name")
        figures = _keys(figures, where, _PUBLISHED_VALUE_KEYS, ("mtc_work_J", "total_J"))
        work = figures["mtc_work_J"]
        if not isinstance(work, list) or len(work) != len(MUSCLE_NAMES):
            raise InputError(f"{where}.mtc_work_J: expected 6 numbers (J, SOL..HAM)")
        entry = {
            "mtc_work_J": [_number(w, f"{where}.mtc_work_J") for w in work],
            "total_J": _number(figures["total_J"], f"{where}.total_J"),
        }
        if "efficacy_ratio" in figures:
            entry["efficacy_ratio"] = _number(figures["efficacy_ratio"], f"{where}.efficacy_ratio")
        out[str(cname)] = entry
    return {"source": value["source"], "conditions": out}


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: expected a number, got {value!r}")
    return float(value)


def _load_model(model: str, base_dir: Path | None) -> ModelParameters:
    if model in BUILTIN_SETS:
        return load_parameters(model)
    path = Path(model)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise InputError(
            f"model: {model!r} is neither a parameter set ({', '.join(BUILTIN_SETS)}) nor a "
            f"file ({path} does not exist)"
        )
    return load_parameters(path)


def _control(value: Any, where: str) -> Control:
    where = f"{where}: control"
    if isinstance(value, str):
        if value.strip() in ("optimise", "optimize"):
            return Control(OPTIMISE)
        raise InputError(
            f"{where}: {value!r} is not a control (optimise, {{reuse: CONDITION}} or "
            "{switch_times: [6 numbers]})"
        )
    if isinstance(value, list):
        return Control(EXPLICIT, switch_times=_switch_times(value, where))
    value = _keys(value, where, ("reuse", "switch_times"), ())
    if len(value) != 1:
        raise InputError(f"{where}: give exactly one of reuse, switch_times")
    if "reuse" in value:
        source = value["reuse"]
        if not isinstance(source, str):
            raise InputError(f"{where}: reuse needs a condition name, got {source!r}")
        return Control(REUSE, source=source)
    return Control(EXPLICIT, switch_times=_switch_times(value["switch_times"], where))


def _switch_times(value: Any, where: str) -> tuple[float, ...]:
    from drake_jump.sim.simulation import check_switch_times

    if isinstance(value, Mapping):
        value = _keys(value, f"{where}: switch_times", MUSCLE_NAMES, MUSCLE_NAMES)
        value = [value[m] for m in MUSCLE_NAMES]
    try:
        times = check_switch_times(value)
    except InputError as err:
        raise InputError(f"{where}: {err}") from None
    return tuple(float(t) for t in times)


def _check_reuse(conditions: list[Condition]) -> None:
    by_name = {c.name: c for c in conditions}
    for c in conditions:
        if c.control.kind != REUSE:
            continue
        if c.control.source not in by_name:
            raise InputError(
                f"condition {c.name!r}: reuse of a missing condition {c.control.source!r} "
                f"(conditions: {', '.join(by_name)})"
            )
    for c in conditions:
        chain, node = [c.name], c
        while node.control.kind == REUSE:
            node = by_name[node.control.source]
            if node.name in chain:
                cycle = chain[chain.index(node.name) :] + [node.name]
                raise InputError(f"condition {c.name!r}: reuse cycle {' -> '.join(cycle)}")
            chain.append(node.name)


def _comparisons(value: Any, names: list[str]) -> tuple[Comparison, ...]:
    if value is None:
        return (Comparison(tuple(names), names[0]),) if len(names) > 1 else ()
    if not isinstance(value, list):
        raise InputError("comparisons: expected a list of comparisons (lists of condition names)")
    if value and all(isinstance(v, str) for v in value):
        value = [value]  # a single list of names: one comparison
    out = []
    for i, entry in enumerate(value):
        where = f"comparisons[{i}]"
        baseline = None
        if isinstance(entry, Mapping):
            entry = _keys(entry, where, ("conditions", "baseline"), ("conditions",))
            baseline = entry.get("baseline")
            entry = entry["conditions"]
        if not isinstance(entry, list) or not all(isinstance(n, str) for n in entry):
            raise InputError(f"{where}: expected a list of condition names, got {entry!r}")
        if len(entry) < 2 or len(set(entry)) != len(entry):
            raise InputError(f"{where}: needs at least two different conditions, got {entry}")
        for n in entry:
            if n not in names:
                raise InputError(
                    f"{where}: unknown condition {n!r} (conditions: {', '.join(names)})"
                )
        if baseline is None:
            baseline = entry[0]
        elif baseline not in entry:
            raise InputError(f"{where}: baseline {baseline!r} is not one of {entry}")
        out.append(Comparison(tuple(entry), baseline))
    return tuple(out)
