"""Study files: conditions (manipulations + control) and the comparisons to report,
read into a :class:`~drake_jump.studies.study.Study` (every key: ``docs/file_formats.md``,
generated from :mod:`drake_jump.studies.schema`).

A study is a YAML file; it is read and validated completely by :func:`load_study`
before anything is simulated, and every problem is one line naming the file (and
the condition)::

    name: strengthening                 # optional; default: the file name
    description: >                      # optional
      VAS and RF strengthened by 20 %.
    model: revised                      # optional; a parameter-set name or a YAML path
                                        # (relative to the study file); default revised
    heel_contact: false                 # optional; true: every condition stands on toe
                                        # and heel (a countermovement condition always does)
    manipulations: []                   # optional; applied to every condition, first
    optimizer:                          # optional; settings of every optimisation
      max_evaluations: 5000             #   budget of jumps (default: the optimiser's)
      popsize: 24                       #   CMA-ES population
      sigma0: 1.0                       #   CMA-ES: initial step, in the variables' scales
      stall_tol_m: 1.0e-6               #   CMA-ES stall test (see CmaesSettings):
      stall_generations: 40             #     gain below stall_tol_m over these generations
      stall_median_gap_m: 1.0e-5        #     with the median this close to the best
      tolfun_m: 1.0e-6                  #   CMA-ES: pycma's tolfun
      seed: 0
      method: cmaes                     #   cmaes, nlopt or cmaes+nlopt
    fast:                               # optional; the same keys, used in fast mode
      max_evaluations: 160              #   (default 160 jumps, popsize 8)
      popsize: 8
    conditions:                         # required, at least one
      - name: reference                 # required, unique; letters, digits, _ . + -
        control: optimise               # optional, default optimise (also: optimize):
                                        # the switch times of a squat jump
      - name: stronger_not_reoptimised
        description: old control        # optional
        manipulations:                  # optional; strings of drake_jump.model.manipulations
          - "strengthen:VAS,RF:1.2"
        control:
          reuse: reference              # the optimal control of another condition
      - name: explicit_times
        control:
          switch_times: [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]  # s, SOL..HAM
          # (or a mapping SOL: 0.111, ..., or the bare list as the control)
      - name: cmj
        control:
          optimise:                     # a family and its options
            family: countermovement     #   a name of drake_jump.control.registry
            drop_rate: 5                #   options of the family's decision variables
            minimum_cm_height: squat    #   the depth limit: m, a posture, null (none);
                                        #   default: the family's
            initial: other_cmj          #   start from another condition's optimum
            seeds: 3                    #   optimise with seeds s, s+1, s+2 (s: the
                                        #   settings' seed); keep the best, report the
                                        #   spread of their optima (default 1)
      - name: sj
        start:
          lowest_posture_of: cmj        # start at rest in the posture of the lowest CM
                                        # of another condition's jump
        control:
          optimise: {family: switch_time, ramp_rate: 5}
      - name: given_control
        control:                        # a control as in a result file (Control.to_dict)
          family: switch_time
          switch_times_s: {SOL: 0.111, GAS: 0.109, VAS: 0.098, RF: 0.101, GLU: 0.096,
                           HAM: 0.088}
          ramp_rate_per_s: inf
    comparisons:                        # optional; default: all conditions, in file order
      - [reference, stronger_not_reoptimised]           # a list: the first is the baseline
      - {conditions: [a, b, c], baseline: b}            # or a mapping with a baseline
      - name: countermovement           # a named comparison of pairs: a table, figures
        description: CMJ minus SJ       # optional
        keys: [apex_height_m, propulsion_work_J, active_state_at_start_of_shortening]
        axis: "dSTIM/dt (1/s)"          # optional: each pair's x in the figures
        explain: true                   # optional: where an apex difference comes from
        report: true                    # optional: a report of each pair's two jumps
        pairs:
          - {baseline: sj, condition: cmj, label: "5", x: 5}

Plain ``optimise`` is the switch-time family with its defaults, so ``control:
optimise`` means what it always did. A family name resolves through
:func:`drake_jump.control.registry.family`; the options of a family are the keyword
arguments of its decision variables' ``create``, named in the family's description
(:class:`drake_jump.control.spec.FamilySpec`; the same names as the command line's flags).
A ``ramp-rate:R`` manipulation sets the family's ramp option (``ramp_rate``,
``rise_rate``, ``max_rate``; of an optimised condition) and the ramp rate of explicit
switch times. The ``keys`` of a comparison are
keys of a jump's summary or of the propulsion numbers
(:data:`drake_jump.studies.numbers.COMPARABLE`); the default keys (apex, total MTC
work, efficacy) serve a comparison that gives a ``name`` but no ``keys``. Quote
manipulation strings in YAML flow lists (``["strengthen:VAS,RF:1.2"]``): an unquoted
comma there splits the string.

The loader rejects, before any simulation: unknown keys, an unknown manipulation,
muscle, posture, parameter path or control family, a bad number or family option, a
``reuse``/``initial``/``start`` of a missing condition, a cycle among them, bad switch
times, duplicate or malformed names and comparisons of unknown conditions. A condition
whose manipulations make the model invalid (a non-physical value, no equilibrium in
its posture) is *not* a file error: :meth:`Study.model` raises a
:class:`~drake_jump.util.errors.DrakeJumpError` for it, which a runner reports for that
condition before going on (with :meth:`Study.dependents` also skipping the conditions
that need it).

A runner iterates :meth:`Study.order` (every condition after those it needs) or
:meth:`Study.stages` (groups that can run in parallel), and for each condition builds
``model, settings = study.model(name)``: a :class:`~drake_jump.sim.model.Model` that
records the condition's manipulations, with the heel contact its family needs, and the
start posture and ramp rate of its manipulations (``settings.simulate_options()``).
A ``reuse`` condition starts from its own model's equilibrium, with the source's
control.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from drake_jump.control.base import Control
from drake_jump.control.registry import DEFAULT_FAMILY, control_from_dict, family
from drake_jump.control.spec import OPTIMIZE
from drake_jump.model.manipulations import (
    check_manipulations,
)
from drake_jump.model.params import (
    BUILTIN_SETS,
    ModelParameters,
    load_parameters,
    read_yaml,
)
from drake_jump.model.resources import model_directory
from drake_jump.ocp.problem import DEFAULT as DEFAULT_LIMIT
from drake_jump.studies.families import optimisation
from drake_jump.studies.numbers import COMPARABLE, DEFAULT_KEYS
from drake_jump.studies.schema import (
    ControlChoice,
    StudyFile,
    optimizer_settings,
)
from drake_jump.studies.study import (
    EXPLICIT,
    OPTIMISE,
    REUSE,
    Comparison,
    Condition,
    ConditionControl,
    Pair,
    Study,
)
from drake_jump.util.checks import by_muscle, number
from drake_jump.util.errors import DrakeJumpError, InputError
from drake_jump.util.schema import load_typed

BUILTIN_STUDIES: tuple[str, ...] = (
    "strengthening",
    "gastrocnemius",
    "compliance",
    "squat-depth",
    "countermovement",
    "free-stimulation",
)
"""Studies shipped with the package (``sdf/study_NAME.yaml``), runnable by name."""

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
_OPTIMISE_KEYS = ("family", "minimum_cm_height", "initial", "seeds")
"""Keys of an ``optimise`` mapping besides the family's own options."""
# ============================================================================ loading


def builtin_study_path(name: str) -> Path:
    """File of a built-in study (``sdf/study_NAME.yaml``, shipped as package data)."""
    if name not in BUILTIN_STUDIES:
        raise InputError(
            f"unknown study {name!r}: built-in studies are {', '.join(BUILTIN_STUDIES)}"
        )
    return model_directory() / f"study_{name}.yaml"


def builtin_study(name: str) -> Study:
    """A built-in study by name (:data:`BUILTIN_STUDIES`)."""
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
        message = " ".join(str(err).split("\n"))
        if not message.startswith(source):
            message = f"{source}: {message}"
        raise InputError(message) from None


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str) or not _NAME.match(value):
        raise InputError(
            f"{where}: name {value!r} must be a string of letters, digits and _ . + - "
            "(it names the result files)"
        )
    return value


def study_header(
    data: Mapping[str, Any], base_dir: Path | None, default_name: str
) -> tuple[str, str, str, ModelParameters, list[str], dict[str, Any], dict[str, Any]]:
    """The entries a study file and a sweep file share (their types already checked by
    the schema), checked for what they mean: ``name``, ``description``, ``model`` and its
    parameter set, the common ``manipulations`` (as texts), and the ``optimizer`` and
    ``fast`` settings mappings. InputError if bad."""
    name = _name(data.get("name", default_name), "top level")
    description = data.get("description") or ""
    model = data.get("model", "revised")
    if not model:
        raise InputError(f"model: expected a parameter-set name or a YAML path, got {model!r}")
    parameters = _load_model(model, base_dir)
    common = data.get("manipulations") or []
    try:
        common = [m.text for m in check_manipulations(parameters, common)]
    except InputError as err:
        raise InputError(f"manipulations: {err}") from None
    optimizer = dict(data.get("optimizer") or {})
    optimizer_settings(optimizer, "optimizer")
    fast = dict(data.get("fast") or {})
    optimizer_settings(fast, "fast")
    return name, description, model, parameters, common, optimizer, fast


def _study_from_dict(data, source, base_dir, default_name) -> Study:
    if isinstance(data, Mapping) and "sweep" in data:
        raise InputError(
            "a sweep (key 'sweep'): run it with drake-jump study FILE "
            "(drake_jump.studies.sweep.load_sweep)"
        )
    load_typed(StudyFile, data)  # the shape: keys, types, ranges
    name, description, model, parameters, common, optimizer, fast = study_header(
        data, base_dir, default_name or "study"
    )
    heel_contact = data.get("heel_contact", False)

    raw_conditions = data["conditions"]
    conditions: list[Condition] = []
    for i, raw in enumerate(raw_conditions):
        where = f"conditions[{i}]"
        cname = _name(raw["name"], where)
        where = f"condition {cname!r}"
        if cname in (c.name for c in conditions):
            raise InputError(f"{where}: a second condition of that name")
        own = raw.get("manipulations") or []
        try:
            parsed = check_manipulations(parameters, [*common, *own])
        except InputError as err:
            raise InputError(f"{where}: {err}") from None
        cdesc = raw.get("description") or ""
        ramp = [getattr(m, "rate", math.inf) for m in parsed if m.kind == "ramp-rate"]
        conditions.append(
            Condition(
                name=cname,
                manipulations=tuple(m.text for m in parsed),
                control=_explicit(_control(raw.get("control", OPTIMISE), where), ramp, where),
                description=cdesc.strip(),
                start_from=_start(raw.get("start"), where),
                posture_given=any(m.kind == "posture" for m in parsed),
                ramp_rate=ramp[0] if ramp else math.inf,
            )
        )
    _check_needs(conditions)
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
        heel_contact=heel_contact,
        optimizer=optimizer,
        fast=fast,
    )


def _published(value: Any, names: list[str]) -> dict[str, Any]:
    if value is None:
        return {}
    out: dict[str, Any] = {}
    for cname, figures in value["conditions"].items():
        where = f"published.conditions.{cname}"
        if cname not in names:
            raise InputError(f"{where}: no condition of that name")
        entry = {
            "mtc_work_J": [number(w, f"{where}.mtc_work_J") for w in figures["mtc_work_J"]],
            "total_J": number(figures["total_J"], f"{where}.total_J"),
        }
        if "efficacy_ratio" in figures:
            entry["efficacy_ratio"] = number(figures["efficacy_ratio"], f"{where}.efficacy_ratio")
        out[str(cname)] = entry
    return {"source": value["source"], "conditions": out}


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


def _start(value: Any, where: str) -> str | None:
    return None if value is None else value["lowest_posture_of"]


def _control(value: Any, where: str) -> ConditionControl:
    where = f"{where}: control"
    if isinstance(value, str):
        if value.strip() in ("optimise", "optimize"):
            return optimise_control(None, where)
        raise InputError(
            f"{where}: {value!r} is not a control (optimise, {{optimise: {{family: NAME}}}}, "
            "{reuse: CONDITION}, {switch_times: [6 numbers]} or a control mapping with 'family')"
        )
    if isinstance(value, list):
        return ConditionControl(EXPLICIT, switch_times=_switch_times(value, where))
    if isinstance(value, Mapping) and "family" in value:
        control = control_from_dict(value, where)
        return ConditionControl(EXPLICIT, control=control, family=type(control))
    load_typed(ControlChoice, value, where, top="")
    if len(value) != 1:
        raise InputError(f"{where}: give exactly one of optimise, reuse, switch_times")
    if "reuse" in value:
        source = value["reuse"]
        if not isinstance(source, str):
            raise InputError(f"{where}: reuse needs a condition name, got {source!r}")
        return ConditionControl(REUSE, source=source)
    if "switch_times" in value:
        return ConditionControl(EXPLICIT, switch_times=_switch_times(value["switch_times"], where))
    return optimise_control(value.get("optimise", value.get("optimize")), f"{where}: optimise")


def optimise_control(value: Any, where: str) -> ConditionControl:
    """An OPTIMISE control: None (the switch-time family's defaults), a family name, or a
    mapping with ``family``, the family's options, ``minimum_cm_height``, ``initial``."""
    if value is None:
        value = {}
    elif isinstance(value, str):
        value = {"family": value}
    if not isinstance(value, Mapping):
        raise InputError(f"{where}: expected a mapping (family, options), got {value!r}")
    options = {k: v for k, v in value.items() if k not in _OPTIMISE_KEYS}
    try:
        fam = family(value.get("family", DEFAULT_FAMILY.family))
        entry = optimisation(fam)
    except InputError as err:
        raise InputError(f"{where}: {err}") from None
    options = entry.canonical(options, OPTIMIZE, where)  # aliases by their option names
    entry.create(options, where)
    limit = value.get("minimum_cm_height", DEFAULT_LIMIT)
    if limit is not None and not isinstance(limit, str):
        limit = number(limit, f"{where}: minimum_cm_height")
        if limit <= 0:
            raise InputError(f"{where}: minimum_cm_height: must be > 0 m, got {limit:g}")
    initial = value.get("initial")
    if initial is not None and not isinstance(initial, str):
        raise InputError(f"{where}: initial needs a condition name, got {initial!r}")
    seeds = value.get("seeds", 1)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InputError(f"{where}: seeds must be a whole number >= 1, got {seeds!r}")
    return ConditionControl(
        OPTIMISE,
        family=fam,
        options=dict(options),
        minimum_cm_height=limit,
        initial=initial,
        seeds=seeds,
    )


def _explicit(control: ConditionControl, ramp: list[float], where: str) -> ConditionControl:
    """``control``, with the control of the ``switch_times`` shorthand made (of
    :data:`DEFAULT_FAMILY`, at the rate of the condition's ``ramp-rate:``
    manipulation), so that every explicit control is a Control of its family."""
    if control.kind != EXPLICIT or control.control is not None:
        return control
    try:
        made = DEFAULT_FAMILY.create(control.switch_times, ramp[0] if ramp else math.inf)
    except InputError as err:
        raise InputError(f"{where}: control: {err}") from None
    return replace(control, control=made, family=DEFAULT_FAMILY)


def _switch_times(value: Any, where: str) -> tuple[float, ...]:
    try:
        times = by_muscle(value, "switch time", low=0.0)
    except InputError as err:
        raise InputError(f"{where}: {err}") from None
    return tuple(float(t) for t in times)


def _check_needs(conditions: list[Condition]) -> None:
    """Check what each condition needs of others (missing ones, cycles, the family a
    warm start comes from) and that its ``ramp-rate`` manipulation fits its control."""
    by_name = {c.name: c for c in conditions}
    for c in conditions:
        where = f"condition {c.name!r}"
        for what, source in (
            ("reuse", c.control.source),
            ("initial", c.control.initial),
            ("start", c.start_from),
        ):
            if source is not None and source not in by_name:
                raise InputError(
                    f"{where}: {what} of a missing condition {source!r} "
                    f"(conditions: {', '.join(by_name)})"
                )
    for c in conditions:
        _check_cycle(c, by_name)

    def family_of(c: Condition) -> type[Control]:
        while c.control.kind == REUSE:
            c = by_name[c.control.source]
        return c.control.family

    for c in conditions:
        where = f"condition {c.name!r}"
        control = c.control
        if control.kind == REUSE:
            source = by_name[control.source]
            if c.ramp_rate != source.ramp_rate:
                raise InputError(
                    f"{where}: a ramp-rate manipulation other than that of {source.name!r}, "
                    "whose control it reuses unchanged (give the times as switch_times)"
                )
        elif control.kind == EXPLICIT and control.control is not None:
            if math.isfinite(c.ramp_rate) and control.control.rise_rate != c.ramp_rate:
                raise InputError(
                    f"{where}: a ramp-rate manipulation and a control of another rise rate"
                )
        elif control.kind == OPTIMISE:
            entry = optimisation(control.family)
            if control.initial is not None:
                start = family_of(by_name[control.initial])
                if not entry.accepts_start(start):
                    raise InputError(
                        f"{where}: control: optimise: initial {control.initial!r} is a "
                        f"{start.family} control; the {control.family.family} family starts "
                        "from one of its own"
                    )
            if math.isfinite(c.ramp_rate):
                key = entry.rate_option
                if key is None:
                    raise InputError(
                        f"{where}: ramp-rate applies to a family with a ramp option, not to "
                        f"{control.family.family} (give the family's rates as options)"
                    )
                given = control.options.get(key)
                if given is not None and float(given) != c.ramp_rate:
                    raise InputError(
                        f"{where}: ramp-rate:{c.ramp_rate:g} and {key}: {given} disagree"
                    )


def _check_cycle(c: Condition, by_name: Mapping[str, Condition]) -> None:
    """InputError naming a cycle of needs (reuse, initial, start) through ``c``."""

    def visit(node: Condition, chain: list[str]) -> None:
        for source in node.needs:
            if source in chain:
                cycle = chain[chain.index(source) :] + [source]
                kind = (
                    "reuse"
                    if all(
                        by_name[n].control.source == m
                        for n, m in zip(cycle, cycle[1:], strict=False)
                    )
                    else "dependency"
                )
                raise InputError(f"condition {c.name!r}: {kind} cycle {' -> '.join(cycle)}")
            visit(by_name[source], [*chain, source])

    visit(c, [c.name])


def _comparisons(value: Any, names: list[str]) -> tuple[Comparison, ...]:
    if value is None:
        if len(names) < 2:
            return ()
        return (_group(tuple(names), names[0]),)
    if value and all(isinstance(v, str) for v in value):
        value = [value]  # a single list of names: one comparison
    out: list[Comparison] = []
    for i, entry in enumerate(value):
        where = f"comparisons[{i}]"
        out.append(_comparison(entry, where, names))
    taken = [c.name for c in out if c.name is not None]
    for n in taken:
        if taken.count(n) > 1:
            raise InputError(f"comparisons: two comparisons named {n!r}")
    return tuple(out)


def _check_condition_names(entry: Any, where: str, names: list[str]) -> None:
    for n in entry:
        if n not in names:
            raise InputError(f"{where}: unknown condition {n!r} (conditions: {', '.join(names)})")


def _group(conditions: tuple[str, ...], baseline: str) -> Comparison:
    pairs = tuple(Pair(baseline, c, c) for c in conditions if c != baseline)
    return Comparison(pairs=pairs, conditions=conditions, baseline=baseline)


def _comparison(entry: Any, where: str, names: list[str]) -> Comparison:
    if not isinstance(entry, Mapping):
        entry = {"conditions": entry}
    if ("conditions" in entry) == ("pairs" in entry):
        raise InputError(f"{where}: give either conditions (a list) or pairs")
    if "pairs" in entry:
        if "baseline" in entry:
            raise InputError(f"{where}: baseline belongs to each pair")
        raw = entry["pairs"]
        if not raw:
            raise InputError(f"{where}: pairs: expected a non-empty list of pairs")
        pairs = []
        for k, p in enumerate(raw):
            w = f"{where}.pairs[{k}]"
            _check_condition_names([p["baseline"], p["condition"]], w, names)
            if p["baseline"] == p["condition"]:
                raise InputError(f"{w}: needs two different conditions")
            label = str(p.get("label", p["condition"]))
            x = p.get("x")
            if x is not None:
                try:
                    x = float(x)
                except (TypeError, ValueError):
                    raise InputError(f"{w}: x: expected a number or inf, got {x!r}") from None
                if math.isnan(x):
                    raise InputError(f"{w}: x: expected a number or inf, got {x!r}")
            pairs.append(Pair(p["baseline"], p["condition"], label, x))
        seen: list[str] = []
        for p in pairs:
            for n in (p.baseline, p.condition):
                if n not in seen:
                    seen.append(n)
        comparison = Comparison(tuple(pairs), tuple(seen), explicit_pairs=True)
    else:
        conditions = entry["conditions"]
        if not isinstance(conditions, list) or not all(isinstance(n, str) for n in conditions):
            raise InputError(f"{where}: expected a list of condition names, got {conditions!r}")
        if len(conditions) < 2 or len(set(conditions)) != len(conditions):
            raise InputError(f"{where}: needs at least two different conditions, got {conditions}")
        _check_condition_names(conditions, where, names)
        baseline = entry.get("baseline", conditions[0])
        if baseline not in conditions:
            raise InputError(f"{where}: baseline {baseline!r} is not one of {conditions}")
        comparison = _group(tuple(conditions), baseline)
    name = entry.get("name")
    if name is not None:
        name = _name(name, where)
    keys = entry.get("keys")
    if keys is None:
        keys = DEFAULT_KEYS if name is not None else ()
    for key in keys:
        if key not in COMPARABLE:
            raise InputError(
                f"{where}: keys: {key!r} is not a comparable key (use: {', '.join(COMPARABLE)})"
            )
    if keys and name is None:
        raise InputError(f"{where}: a comparison with keys needs a name (it names its files)")
    description = entry.get("description", "") or ""
    axis = entry.get("axis")
    if axis is not None:
        if any(p.x is None for p in comparison.pairs):
            raise InputError(f"{where}: axis: every pair needs its x")
    explain, report = entry.get("explain", False), entry.get("report", False)
    if (explain or report) and name is None:
        raise InputError(f"{where}: explain and report need a name for the comparison")
    return replace(
        comparison,
        name=name,
        description=description.strip(),
        keys=tuple(keys),
        axis=axis,
        explain=explain,
        report=report,
    )
