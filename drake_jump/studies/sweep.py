"""Sensitivity sweeps: which property matters, with the control re-optimised.

Bobbert & van Soest (1994) changed one property at a time and re-optimised the
control by hand. A *sweep* is a study whose points are generated: one at a time
(``tornado``: each chosen MTC and property at chosen factors) and over grids of two
or three properties, every point optimised as a whole (one task, the study runner's
:func:`~drake_jump.studies.runner.optimise_task`) and also simulated with the
reference's optimal control. A sweep is a study file with a ``sweep:`` section
instead of ``conditions``, run by ``drake-jump study FILE``::

    name: sensitivity
    model: revised                        # as in a study file
    manipulations: []                     # applied to every point, first
    optimizer: {max_evaluations: 5000}    # as in a study file; and ``fast``
    sweep:
      factors: [0.8, 0.9, 1.1, 1.2]       # default factors of the tornado blocks
      tornado:                            # one property of one target at a time
        - {properties: [fmax, lce_opt, se_strain], muscles: ALL}
        - {property: mass, segments: [hat], factors: [0.9, 1.1]}
        - {property: hatze_rate}          # a property of the whole model
      grids:                              # every combination, re-optimised
        - name: vas-gas-fmax
          axes:                           # two or three
            - {property: fmax, muscles: VAS, factors: [0.8, 0.9, 1.0, 1.1, 1.2]}
            - {property: fmax, muscles: GAS, factors: [0.8, 0.9, 1.0, 1.1, 1.2]}

The properties (:data:`PROPERTIES`) are manipulations of
:mod:`drake_jump.model.manipulations`: per MTC ``fmax`` (strengthen), ``lce_opt``,
``se_strain`` (tendon-compliance), ``se_slack``, ``width``; of the model ``vmax``
(Hill's b_rel, so v_max = b_rel / a_rel l_CE,opt scales by the factor), ``hill_a``,
``hill_b``, ``pe_rest_length`` and the Hatze constants ``hatze_rate``,
``hatze_calcium``, ``hatze_sensitivity``, ``hatze_length_k``; per segment ``mass``
(its inertia and CM unchanged). An axis of a grid scales its ``muscles`` (one or
several, ``VAS,RF``) or ``segments`` together.

**The store.** Each point becomes one row of ``OUT/sweep.sqlite`` as soon as its
optimisation finishes, in one transaction (SQLite from the standard library: a file
anyone can query with ``sqlite3`` or pandas, atomic and durable per row, WAL mode so
readers never block the writer; one writer, this process, writes rows as the
workers' results arrive, so workers need no access to the file and a Dask worker on
another machine needs no shared disk). A point's ``key`` is a digest of what decides
its numbers: the manipulated parameter set, the decision variables, the optimiser
settings with seed and budget, and the package version; points with the same key
(factor 1 of any property is the reference) share one optimisation. The ``meta``
table holds the sweep definition and its digest (every point's id and key): a store
written by a different definition is refused in one line, and nothing is touched.
Run again after a kill (SIGKILL included), the sweep computes only the points
missing from the store; a stored point is never computed again (rows are inserted,
never replaced; ``run`` says which run computed each).

The folder ``OUT`` holds the store and what is made from it (each file written
atomically once every point is in): ``index.md/html``, ``points.csv`` (every row),
``tornado.md/.csv`` and ``tornado.png/.svg`` (mm per +10 %, re-optimised and with
the reference's control, sorted), ``grid_NAME.md/.csv`` and ``grid_NAME.png/.svg``
(heatmaps with contours, the optimum marked), ``switch_times.png/.svg`` (how the
optimal switch times move) and ``sweep.json``.
"""

from __future__ import annotations

import fcntl
import hashlib
import itertools
import json
import math
import os
import socket
import sqlite3
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO
from urllib.parse import quote

import numpy as np
from tqdm import tqdm

from drake_jump.analysis.sweep_figures import (
    grid_figure,
    switch_time_figure,
    tornado_figure,
)
from drake_jump.control.registry import control_from_dict
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.model.manipulations import apply_manipulations, check_manipulations
from drake_jump.model.params import (
    MUSCLE_NAMES,
    SEGMENT_NAMES,
    ModelParameters,
    read_yaml,
)
from drake_jump.model.resources import model_directory
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.sim.simulation import simulate
from drake_jump.studies.families import optimisation
from drake_jump.studies.format import FAST_OPTIMIZER, optimizer_settings, study_header
from drake_jump.studies.jobs import (
    OptimisationTask,
    dask_client,
    default_workers,
    executor,
    optimise,
    run_jobs,
    warm_up,
)
from drake_jump.studies.options import StudyOptions, fast_mode
from drake_jump.util.errors import DrakeJumpError, InputError, OutputError
from drake_jump.util.files import (
    atomic_write_text,
    check_distinct,
    check_output_file,
    check_path_length,
    emit_json,
    json_text,
    remove_stale_temporaries,
    resolved,
)
from drake_jump.util.pages import markdown_page
from drake_jump.util.records import provenance
from drake_jump.util.tables import csv_table, markdown_table
from drake_jump.util.version import __version__

BUILTIN_SWEEPS: tuple[str, ...] = ("sensitivity", "vas-gas-fmax")
"""Sweeps shipped with the package (``sdf/study_NAME.yaml``), runnable by name."""

STORE_NAME = "sweep.sqlite"
"""The result store in a sweep's folder (also what marks a folder as a sweep's)."""
LOCK_NAME = ".sweep.lock"
"""The lock file of a sweep's folder, held by the run computing it."""
SCHEMA_VERSION = 1
REFERENCE = "reference"
"""The id of the reference point (no manipulation beyond the sweep's common ones)."""
STEP = 0.1
"""The relative change the tornado reports: mm per +10 %."""


@dataclass(frozen=True)
class Property:
    """A property a sweep can scale: the manipulation strings of a factor."""

    name: str
    label: str
    target: str
    """``muscles``, ``segments`` or ``model`` (a property of the whole model)."""
    template: str
    """The manipulation of one target (``{t}``) at factor ``{f}``."""

    def manipulations(self, targets: Sequence[str], factor: float) -> list[str]:
        f = _number_text(factor)
        if self.target == "model":
            return [self.template.format(f=f)]
        if self.template.startswith(("strengthen:", "tendon-compliance:")):
            return [self.template.format(t=",".join(targets), f=f)]
        return [self.template.format(t=t, f=f) for t in targets]


PROPERTIES: dict[str, Property] = {
    p.name: p
    for p in (
        Property("fmax", "Fmax", "muscles", "strengthen:{t}:{f}"),
        Property("lce_opt", "lCE,opt", "muscles", "scale:muscles.{t}.optimal_ce_length={f}"),
        Property("se_strain", "SE strain", "muscles", "tendon-compliance:{t}:{f}"),
        Property("se_slack", "lSE,slack", "muscles", "scale:muscles.{t}.tendon_slack_length={f}"),
        Property("width", "FL width", "muscles", "scale:muscles.{t}.force_length_width={f}"),
        Property("vmax", "vmax", "model", "scale:contractile.hill_b_rel={f}"),
        Property("hill_a", "Hill a", "model", "scale:contractile.hill_a_rel={f}"),
        Property("hill_b", "Hill b", "model", "scale:contractile.hill_b_rel={f}"),
        Property("pe_rest_length", "PE rest", "model", "scale:contractile.pe_rest_length_rel={f}"),
        Property("hatze_rate", "Hatze m", "model", "scale:activation.rate_constant={f}"),
        Property("hatze_calcium", "Hatze Ca", "model", "scale:activation.max_calcium={f}"),
        Property(
            "hatze_sensitivity", "Hatze eta", "model", "scale:activation.calcium_sensitivity={f}"
        ),
        Property("hatze_length_k", "Hatze k", "model", "scale:activation.length_sensitivity_k={f}"),
        Property("mass", "mass", "segments", "scale:segments.{t}.mass={f}"),
    )
}
"""Every property of a sweep by name (module docstring)."""

_KEYS = ("name", "description", "model", "manipulations", "optimizer", "fast", "sweep")
_SWEEP_KEYS = ("factors", "tornado", "grids")
_BLOCK_KEYS = ("property", "properties", "muscles", "segments", "factors")
_GRID_KEYS = ("name", "description", "axes")
_AXIS_KEYS = ("property", "muscles", "segments", "factors", "label")


# ============================================================================ definition


@dataclass(frozen=True)
class Axis:
    """One direction of a grid (or a tornado bar): a property of some targets."""

    property: str
    targets: tuple[str, ...]
    """MTC or segment names scaled together (empty for a property of the model)."""
    factors: tuple[float, ...]
    label: str

    def manipulations(self, factor: float) -> list[str]:
        if factor == 1.0:
            return []
        return PROPERTIES[self.property].manipulations(self.targets, factor)


@dataclass(frozen=True)
class Grid:
    name: str
    axes: tuple[Axis, ...]
    description: str = ""


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its manipulations and where it sits."""

    id: str
    kind: str
    """``reference``, ``tornado`` or ``grid``."""
    manipulations: tuple[str, ...]
    """The point's own manipulations (the sweep's common ones come first, not here)."""
    coords: tuple[tuple[str, float], ...] = ()
    """(axis label, factor) per axis (a tornado point: one)."""
    grid: str = ""
    property: str = ""
    target: str = ""


@dataclass(frozen=True)
class Sweep:
    """A validated sweep study (module docstring)."""

    name: str
    parameters: ModelParameters = field(repr=False, compare=False)
    base_model: str = "revised"
    manipulations: tuple[str, ...] = ()
    tornado: tuple[Axis, ...] = ()
    """One bar each: a property of one target (or the model) at its factors."""
    grids: tuple[Grid, ...] = ()
    description: str = ""
    source: str = "<dict>"
    optimizer: dict[str, Any] = field(default_factory=dict)
    fast: dict[str, Any] = field(default_factory=dict)
    definition: dict[str, Any] = field(default_factory=dict, compare=False)
    """The ``sweep`` section as read (for the store's meta table)."""

    def optimizer_settings(self, fast: bool = False) -> OptimizerSettings:
        """The settings of every optimisation (``fast``: the file's ``fast`` settings)."""
        return optimizer_settings((self.fast or FAST_OPTIMIZER) if fast else self.optimizer)

    @property
    def point_count(self) -> int:
        """How many :meth:`points` there are (counted without making them)."""
        tornado = sum(len(axis.factors) for axis in self.tornado)
        return 1 + tornado + sum(math.prod(len(a.factors) for a in g.axes) for g in self.grids)

    def points(self) -> tuple[Point, ...]:
        """The reference, every tornado point, every grid point, in that order."""
        out = [Point(REFERENCE, REFERENCE, ())]
        for axis in self.tornado:
            for f in axis.factors:
                out.append(
                    Point(
                        f"tornado/{axis.label}/{_number_text(f)}",
                        "tornado",
                        tuple(axis.manipulations(f)),
                        ((axis.label, f),),
                        property=axis.property,
                        target=",".join(axis.targets),
                    )
                )
        for grid in self.grids:
            for combo in itertools.product(*(a.factors for a in grid.axes)):
                coords = tuple((a.label, f) for a, f in zip(grid.axes, combo, strict=True))
                text = ",".join(f"{label}={_number_text(f)}" for label, f in coords)
                manipulations = [
                    m for a, f in zip(grid.axes, combo, strict=True) for m in a.manipulations(f)
                ]
                out.append(
                    Point(
                        f"grid/{grid.name}/{text}", "grid", tuple(manipulations), coords, grid.name
                    )
                )
        return tuple(out)


DEFAULT_MAX_POINTS = 10_000
"""Most points a sweep may have unless ``--max-points`` allows more: each is an
optimisation of some minutes (the sensitivity sweep has 17), so 10,000 are days of a
cluster; a grid of 1000 x 1000 x 1000 would only fill the memory while its points are
made."""


def _number_text(value: float) -> str:
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def builtin_sweep_path(name: str) -> Path:
    return model_directory() / f"study_{name}.yaml"


def is_sweep(name_or_path: str | Path) -> bool:
    """Whether ``name_or_path`` is a built-in sweep or a YAML file with a ``sweep:`` section
    (anything else is left to :func:`drake_jump.studies.format.load_study`)."""
    text = str(name_or_path)
    if text in BUILTIN_SWEEPS:
        return True
    path = Path(text)
    if not path.is_file() or not text.endswith((".yaml", ".yml")):
        return False
    try:
        data = read_yaml(path, "study file")
    except DrakeJumpError:
        return False
    return isinstance(data, Mapping) and "sweep" in data


def load_sweep(name_or_path: str | Path, max_points: int = DEFAULT_MAX_POINTS) -> Sweep:
    """A built-in sweep by name or a sweep file; InputError (one line) on any problem,
    and for a sweep of more than ``max_points`` points (counted before any is made)."""
    text = str(name_or_path)
    path = builtin_sweep_path(text) if text in BUILTIN_SWEEPS else Path(text)
    try:
        data = read_yaml(path, "study file")
    except DrakeJumpError as err:
        raise InputError(str(err)) from None
    return sweep_from_dict(
        data, source=str(path), base_dir=path.parent, default_name=path.stem, max_points=max_points
    )


def sweep_from_dict(
    data: Any,
    source: str = "<dict>",
    base_dir: Path | None = None,
    default_name: str = "sweep",
    max_points: int = DEFAULT_MAX_POINTS,
) -> Sweep:
    """Validate a sweep mapping; InputError whose one-line message starts with ``source``
    (also for more than ``max_points`` points)."""
    try:
        return replace(_sweep(data, base_dir, default_name, max_points), source=source)
    except DrakeJumpError as err:
        message = " ".join(str(err).split("\n"))
        if not message.startswith(source):
            message = f"{source}: {message}"
        raise InputError(message) from None


def _keys(mapping: Any, where: str, allowed: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(mapping, Mapping):
        raise InputError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    for key in mapping:
        if key not in allowed:
            raise InputError(f"{where}: unknown key {key!r} (allowed: {', '.join(allowed)})")
    return mapping


def _sweep(
    data: Any, base_dir: Path | None, default_name: str, max_points: int = DEFAULT_MAX_POINTS
) -> Sweep:
    data = _keys(data, "top level", _KEYS)
    if "sweep" not in data:
        raise InputError("top level: missing key 'sweep'")
    name, description, model, parameters, common, optimizer, fast = study_header(
        data, base_dir, default_name
    )
    section = _keys(data["sweep"], "sweep", _SWEEP_KEYS)
    default_factors = section.get("factors")
    if default_factors is not None:
        default_factors = _factors(default_factors, "sweep: factors")
    tornado: list[Axis] = []
    blocks = section.get("tornado") or []
    if isinstance(blocks, Mapping):
        blocks = [blocks]
    if not isinstance(blocks, list):
        raise InputError("sweep: tornado: expected a list of blocks (property, muscles, factors)")
    for i, block in enumerate(blocks):
        tornado += _tornado_block(block, f"sweep: tornado[{i}]", default_factors)
    grids: list[Grid] = []
    raw_grids = section.get("grids") or []
    if not isinstance(raw_grids, list):
        raise InputError("sweep: grids: expected a list of grids (name, axes)")
    for i, raw in enumerate(raw_grids):
        grids.append(_grid(raw, f"sweep: grids[{i}]"))
    if not tornado and not grids:
        raise InputError("sweep: give a tornado or a grid (no points to compute)")
    labels = [a.label for a in tornado]
    for label in labels:
        if labels.count(label) > 1:
            raise InputError(f"sweep: tornado: {label!r} appears twice")
    names = [g.name for g in grids]
    for n in names:
        if names.count(n) > 1:
            raise InputError(f"sweep: grids: two grids named {n!r}")
    sweep = Sweep(
        name=name,
        parameters=parameters,
        base_model=model,
        manipulations=tuple(common),
        tornado=tuple(tornado),
        grids=tuple(grids),
        description=description.strip(),
        optimizer=optimizer,
        fast=fast,
        definition=json.loads(json.dumps(dict(section), default=str)),
    )
    count = sweep.point_count
    if count > max_points:
        sizes = "; ".join(
            f"grid {g.name!r} " + " x ".join(str(len(a.factors)) for a in g.axes) for g in grids
        )
        raise InputError(
            f"sweep {name!r}: {count} points ({sizes or 'tornado'}), more than the "
            f"{max_points} allowed (each is an optimisation); give --max-points {count} to "
            "run them all"
        )
    for point in sweep.points():  # every manipulation string is known and well-formed
        try:
            check_manipulations(parameters, [*common, *point.manipulations])
        except InputError as err:
            raise InputError(f"point {point.id!r}: {err}") from None
    return sweep


def _factors(value: Any, where: str) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not value:
        raise InputError(f"{where}: expected a non-empty list of factors, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: {v!r} is not a finite number")
        if v <= 0:
            raise InputError(f"{where}: a factor must be > 0, got {v!r}")
        if float(v) in out:
            raise InputError(f"{where}: factor {v!r} appears twice")
        out.append(float(v))
    return tuple(out)


def _property(value: Any, where: str) -> Property:
    if not isinstance(value, str) or value not in PROPERTIES:
        raise InputError(f"{where}: unknown property {value!r} (use: {', '.join(PROPERTIES)})")
    return PROPERTIES[value]


def _targets(prop: Property, entry: Mapping[str, Any], where: str) -> list[str] | None:
    """The entry's muscles or segments (None: a property of the model)."""
    for kind in ("muscles", "segments"):
        if kind in entry and prop.target != kind:
            if prop.target == "model":
                raise InputError(
                    f"{where}: {prop.name} is a property of the whole model (no {kind})"
                )
            raise InputError(f"{where}: {prop.name} is a property of {prop.target}, not of {kind}")
    if prop.target == "model":
        return None
    known = MUSCLE_NAMES if prop.target == "muscles" else SEGMENT_NAMES
    raw = entry.get(prop.target)
    if raw is None:
        raise InputError(f"{where}: {prop.name} needs {prop.target} (names or ALL)")
    if isinstance(raw, str):
        raw = [n.strip() for n in raw.split(",")]
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{where}: {prop.target}: expected names or ALL, got {raw!r}")
    if raw == ["ALL"]:
        return list(known)
    for n in raw:
        if n not in known:
            what = "muscle" if prop.target == "muscles" else "segment"
            raise InputError(f"{where}: unknown {what} {n!r} (use {', '.join(known)} or ALL)")
    return [n for n in known if n in raw]


def _tornado_block(block: Any, where: str, default: tuple[float, ...] | None) -> list[Axis]:
    block = _keys(block, where, _BLOCK_KEYS)
    if ("property" in block) == ("properties" in block):
        raise InputError(f"{where}: give property or properties")
    names = block.get("properties", [block.get("property")])
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not names:
        raise InputError(f"{where}: properties: expected a list of property names")
    if "factors" in block:
        factors = _factors(block["factors"], f"{where}: factors")
    elif default is not None:
        factors = default
    else:
        raise InputError(f"{where}: no factors (give factors here or in sweep: factors)")
    out = []
    for n in names:
        prop = _property(n, where)
        targets = _targets(prop, block, where)
        if targets is None:
            out.append(Axis(prop.name, (), factors, prop.name))
        else:
            out += [Axis(prop.name, (t,), factors, f"{t} {prop.name}") for t in targets]
    return out


def _grid(raw: Any, where: str) -> Grid:
    raw = _keys(raw, where, _GRID_KEYS)
    name = raw.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_.+-" for c in name):
        raise InputError(f"{where}: name {name!r} must be letters, digits and _ . + -")
    where = f"sweep: grid {name!r}"
    axes_raw = raw.get("axes")
    if not isinstance(axes_raw, list) or not axes_raw:
        raise InputError(f"{where}: empty grid (axes: give two or three axes)")
    if not 2 <= len(axes_raw) <= 3:
        raise InputError(f"{where}: axes: a grid has two or three axes, got {len(axes_raw)}")
    axes = []
    for k, a in enumerate(axes_raw):
        w = f"{where}: axes[{k}]"
        a = _keys(a, w, _AXIS_KEYS)
        prop = _property(a.get("property"), w)
        targets = _targets(prop, a, w)
        if "factors" not in a or not a["factors"]:
            raise InputError(f"{w}: empty grid (no factors)")
        factors = _factors(a["factors"], f"{w}: factors")
        label = a.get("label") or (
            prop.name if targets is None else f"{','.join(targets)} {prop.name}"
        )
        axes.append(Axis(prop.name, tuple(targets or ()), factors, str(label)))
    labels = [a.label for a in axes]
    if len(set(labels)) != len(labels):
        raise InputError(f"{where}: two axes of the same property and targets ({labels})")
    description = raw.get("description", "") or ""
    return Grid(name, tuple(axes), str(description).strip())


# ============================================================================ planning


@dataclass
class Plan:
    """The points of a sweep with their keys and tasks."""

    sweep: Sweep
    settings: OptimizerSettings
    points: tuple[Point, ...]
    keys: dict[str, str]
    """Point id -> key (points with equal keys share one optimisation)."""
    tasks: dict[str, PointTask]
    """Key -> the task of :func:`point_task` (without the reference's control)."""
    invalid: dict[str, str]
    """Key -> why the point's parameter set is invalid (no task)."""

    @property
    def definition_hash(self) -> str:
        return _digest({"points": self.keys})

    def by_key(self) -> dict[str, list[Point]]:
        out: dict[str, list[Point]] = {}
        for p in self.points:
            out.setdefault(self.keys[p.id], []).append(p)
        return out


def _digest(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def plan(sweep: Sweep, settings: OptimizerSettings) -> Plan:
    """Every point's key and task: its manipulated parameter set, the switch-time
    family's default variables and ``settings``."""
    variables = optimisation(SwitchTimeControl).create({}, "sweep")
    common = {
        "variables": variables.to_dict(),
        "settings": settings.describe() | {"max_evaluations": settings.max_evaluations},
        "version": __version__,
    }
    keys: dict[str, str] = {}
    tasks: dict[str, dict[str, Any]] = {}
    invalid: dict[str, str] = {}
    points = sweep.points()
    for point in points:
        strings = [*sweep.manipulations, *point.manipulations]
        try:
            applied = apply_manipulations(sweep.parameters, strings)
        except DrakeJumpError as err:
            key = _digest({"manipulations": strings, **common})
            keys[point.id] = key
            invalid[key] = str(err)
            continue
        data = applied.parameters.to_dict()
        key = _digest({"parameters": data, "source": applied.parameters.source, **common})
        keys[point.id] = key
        if key not in tasks:
            tasks[key] = PointTask(
                OptimisationTask(
                    parameters=data,
                    parameter_source=applied.parameters.source,
                    manipulations=tuple(applied.manipulations),
                    variables=variables,
                    settings=settings,
                )
            )
    return Plan(sweep, settings, points, keys, tasks, invalid)


# ============================================================================ the task


@dataclass(frozen=True)
class PointTask:
    """One point of a sweep: the optimisation of its parameter set, and the control of
    the reference (a control mapping, or None) to simulate on the same model."""

    optimisation: OptimisationTask
    reference_control: dict[str, Any] | None = None


def point_task(task: PointTask) -> dict[str, Any]:
    """One point, from plain data (in a worker process, on a Dask worker or in-process):
    the condition's optimisation (:func:`~drake_jump.studies.jobs.optimise`), its
    optimum simulated on the Diagram, and the reference's control simulated on the
    point's model."""
    where = f"{socket.gethostname()}:{os.getpid()}"
    try:
        model = task.optimisation.model()
        found = optimise(task.optimisation, model)
    except DrakeJumpError as err:
        return {"error": str(err), "worker": where}
    out: dict[str, Any] = {**found, "worker": where}
    try:
        jump = simulate(model, control_from_dict(found["control"], "optimum"))
        out["summary"] = _numbers(jump.summary)
    except DrakeJumpError as err:
        out["summary_error"] = str(err)
    if task.reference_control is not None:
        try:
            fixed = simulate(model, control_from_dict(task.reference_control, "reference"))
            out["fixed"] = _numbers(fixed.summary)
        except DrakeJumpError as err:
            out["fixed_error"] = str(err)
    return out


def _numbers(summary: Mapping[str, Any]) -> dict[str, Any]:
    keys = ("apex_height_m", "rise_m", "takeoff_time_s", "total_mtc_work_J", "efficacy_ratio")
    return {k: float(summary[k]) for k in keys if k in summary} | {
        "mtc_work_J": {m: float(v) for m, v in summary.get("mtc_work_J", {}).items()}
    }


# ============================================================================ the store

_COLUMNS = (
    ("id", "TEXT PRIMARY KEY"),
    ("key", "TEXT NOT NULL"),
    ("kind", "TEXT NOT NULL"),
    ("grid", "TEXT"),
    ("property", "TEXT"),
    ("target", "TEXT"),
    ("factor", "REAL"),
    ("coords", "TEXT"),
    ("manipulations", "TEXT"),
    ("status", "TEXT NOT NULL"),
    ("error", "TEXT"),
    ("apex_m", "REAL"),
    ("apex_optimizer_m", "REAL"),
    ("fixed_apex_m", "REAL"),
    ("total_work_J", "REAL"),
    ("fixed_total_work_J", "REAL"),
    ("efficacy", "REAL"),
    ("fixed_efficacy", "REAL"),
    ("takeoff_time_s", "REAL"),
    *((f"switch_{m}_s", "REAL") for m in MUSCLE_NAMES),
    ("evaluations", "INTEGER"),
    ("optimizer_status", "TEXT"),
    ("wall_time_s", "REAL"),
    ("worker", "TEXT"),
    ("run", "INTEGER"),
    ("finished", "TEXT"),
    ("control", "TEXT"),
    ("provenance", "TEXT"),
)
COLUMNS: tuple[str, ...] = tuple(c for c, _ in _COLUMNS)
"""The columns of the ``points`` table, one row per point."""


def _definition_hash(path: Path) -> tuple[Any, ...] | None:
    """The ``definition_hash`` row of the store ``path`` (None: none), read without
    making anything beside it: as an immutable file when it has no ``-wal`` (then all of
    it is in the main file), else read-only (its ``-wal`` is there already; a ``-shm``
    that reading made is removed again). InputError if it is no SQLite store of ours."""
    wal, shm = Path(f"{path}-wal"), Path(f"{path}-shm")
    had_shm = shm.exists()
    how = "mode=ro" if wal.exists() else "immutable=1"
    check = sqlite3.connect(f"file:{quote(str(path))}?{how}", uri=True)
    try:
        return check.execute("SELECT value FROM meta WHERE name='definition_hash'").fetchone()
    except sqlite3.DatabaseError as err:
        raise InputError(f"{path}: not a sweep store ({err})") from None
    finally:
        check.close()
        if not had_shm and how == "mode=ro":
            shm.unlink(missing_ok=True)


class Store:
    """The sweep's SQLite file: ``meta`` (definition), ``runs``, ``points`` (one row each)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.db = sqlite3.connect(path, timeout=30.0, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")

    @classmethod
    def open(cls, path: Path, plan: Plan, sweep_json: Mapping[str, Any]) -> Store:
        """Open (or create) the store of ``plan``; InputError if it belongs to another
        definition (the file is then left as it was)."""
        existed = path.exists()
        if existed:
            row = _definition_hash(path)
            if row is None or row[0] != plan.definition_hash:
                raise InputError(
                    f"{path}: written by a different sweep definition (other points, model, "
                    "optimiser settings or seed); choose another --out or remove the store"
                )
        store = cls(path)
        if not existed:
            store._create(plan, sweep_json)
        return store

    def _create(self, plan: Plan, sweep_json: Mapping[str, Any]) -> None:
        columns = ", ".join(f"{c} {t}" for c, t in _COLUMNS)
        with self.transaction():
            self.db.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT)")
            self.db.execute(
                "CREATE TABLE runs (run INTEGER PRIMARY KEY, started TEXT, host TEXT, pid "
                "INTEGER, backend TEXT, command TEXT, missing INTEGER, computed INTEGER, "
                "wall_time_s REAL)"
            )
            self.db.execute(f"CREATE TABLE points ({columns})")
            meta = {
                "schema_version": str(SCHEMA_VERSION),
                "definition_hash": plan.definition_hash,
                "definition": json.dumps(sweep_json, sort_keys=True),
                "points": json.dumps(plan.keys),
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "version": __version__,
            }
            self.db.executemany("INSERT INTO meta VALUES (?, ?)", list(meta.items()))

    def transaction(self):
        return _Transaction(self.db)

    def done(self) -> set[str]:
        return {r[0] for r in self.db.execute("SELECT id FROM points")}

    def rows(self) -> list[dict[str, Any]]:
        cursor = self.db.execute(f"SELECT {', '.join(COLUMNS)} FROM points")
        return [dict(zip(COLUMNS, r, strict=True)) for r in cursor]

    def start_run(self, backend: str, command: str, missing: int) -> int:
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO runs (started, host, pid, backend, command, missing, computed) "
                "VALUES (?, ?, ?, ?, ?, ?, 0)",
                (
                    time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    socket.gethostname(),
                    os.getpid(),
                    backend,
                    command,
                    missing,
                ),
            )
        return int(cur.lastrowid)

    def finish_run(self, run: int, wall_time_s: float) -> None:
        with self.transaction():
            self.db.execute("UPDATE runs SET wall_time_s = ? WHERE run = ?", (wall_time_s, run))

    def runs(self) -> list[dict[str, Any]]:
        keys = ("run", "started", "host", "backend", "missing", "computed", "wall_time_s")
        cursor = self.db.execute(f"SELECT {', '.join(keys)} FROM runs ORDER BY run")
        return [dict(zip(keys, r, strict=True)) for r in cursor]

    def insert(self, rows: Sequence[Mapping[str, Any]], run: int) -> None:
        """Insert the rows of one result (every point of one key) in one transaction;
        a row already there is an error, never replaced."""
        marks = ", ".join("?" for _ in COLUMNS)
        try:
            with self.transaction():
                self.db.executemany(
                    f"INSERT INTO points ({', '.join(COLUMNS)}) VALUES ({marks})",
                    [tuple(r.get(c) for c in COLUMNS) for r in rows],
                )
                self.db.execute(
                    "UPDATE runs SET computed = computed + ? WHERE run = ?", (len(rows), run)
                )
        except sqlite3.OperationalError as err:  # e.g. the disk is full
            try:
                kept = f"the {len(self.done())} points stored before are kept"
            except sqlite3.Error:
                kept = "the points stored before are kept"
            raise OutputError(
                f"{self.path}: cannot store the result of {rows[0].get('id') if rows else '?'} "
                f"({err}); {kept}, and a rerun computes the rest"
            ) from None

    def close(self) -> None:
        self.db.close()


class _Transaction:
    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.db.execute("COMMIT")
        elif self.db.in_transaction:  # SQLite rolls back itself, e.g. on a full disk
            self.db.execute("ROLLBACK")


def read_store(path: str | Path) -> list[dict[str, Any]]:
    """Every row of a sweep store (column name -> value), for queries from Python."""
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        cursor = db.execute(f"SELECT {', '.join(COLUMNS)} FROM points ORDER BY rowid")
        return [dict(zip(COLUMNS, r, strict=True)) for r in cursor]
    finally:
        db.close()


def _rows(
    points: Sequence[Point], result: Mapping[str, Any], run: int, command: str, sweep: Sweep
) -> list[dict[str, Any]]:
    """The store's rows of the points of one result."""
    now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    out = []
    for p in points:
        row: dict[str, Any] = {
            "id": p.id,
            "key": result["key"],
            "kind": p.kind,
            "grid": p.grid or None,
            "property": p.property or None,
            "target": p.target or None,
            "factor": p.coords[0][1] if p.kind == "tornado" else None,
            "coords": json.dumps(dict(p.coords)),
            "manipulations": json.dumps([*sweep.manipulations, *p.manipulations]),
            "run": run,
            "finished": now,
            "worker": result.get("worker"),
            "provenance": json.dumps(
                provenance(sweep.base_model, [*sweep.manipulations, *p.manipulations], command)
            ),
        }
        if "error" in result:
            row.update(status="invalid", error=result["error"])
        else:
            s = result.get("summary", {})
            fixed = result.get("fixed", {})
            times = control_from_dict(result["control"], "optimum").switch_on_times
            row.update(
                status="ok" if "summary" in result else "invalid",
                error=result.get("summary_error") or result.get("fixed_error"),
                apex_m=s.get("apex_height_m"),
                apex_optimizer_m=result["apex_height_m"],
                fixed_apex_m=fixed.get("apex_height_m"),
                total_work_J=s.get("total_mtc_work_J"),
                fixed_total_work_J=fixed.get("total_mtc_work_J"),
                efficacy=s.get("efficacy_ratio"),
                fixed_efficacy=fixed.get("efficacy_ratio"),
                takeoff_time_s=s.get("takeoff_time_s"),
                evaluations=result["evaluations"],
                optimizer_status=result["status"],
                wall_time_s=result["wall_time_s"],
                control=json.dumps(result["control"]),
                **{f"switch_{m}_s": float(t) for m, t in zip(MUSCLE_NAMES, times, strict=True)},
            )
        out.append(row)
    return out


# ============================================================================ the run


@dataclass
class SweepOutcome:
    sweep: Sweep
    rows: list[dict[str, Any]]
    """Every point's row, in the sweep's point order."""
    out_dir: Path
    computed: int
    """Points computed by this run (the others came from the store)."""
    wall_time_s: float
    runs: list[dict[str, Any]] = field(default_factory=list)
    """Every run of the sweep's store (``runs`` table): when, where, points computed, s."""


def run_sweep(
    sweep: Sweep, out_dir: str | Path, options: StudyOptions | None = None
) -> SweepOutcome:
    """Compute the points of ``sweep`` missing from ``OUT/sweep.sqlite`` (each stored
    as it finishes), then write the tables and figures of ``OUT`` from the store."""
    options = options if options is not None else StudyOptions()
    start = time.perf_counter()
    out = resolved(out_dir)
    settings = options.settings_for(sweep)
    the_plan = plan(sweep, settings)
    command = options.command if options.command is not None else " ".join(sys.argv)
    _check_folder(out)
    store_path = out / STORE_NAME
    sweep_json = {
        "name": sweep.name,
        "model": sweep.base_model,
        "manipulations": list(sweep.manipulations),
        "sweep": sweep.definition,
        "optimizer": settings.describe() | {"max_evaluations": settings.max_evaluations},
    }
    if store_path.exists():
        Store.open(store_path, the_plan, sweep_json).close()  # a foreign store: nothing made
    out.mkdir(exist_ok=True)
    with _lock(out):
        store = Store.open(store_path, the_plan, sweep_json)
        try:
            # announced once every check has passed (an error stays one line)
            print(f"sweep {sweep.name}: {sweep.point_count} points", file=sys.stderr)
            computed = _compute(the_plan, store, options, command)
            rows = store.rows()
            runs = store.runs()
        finally:
            store.close()
        order = {p.id: k for k, p in enumerate(the_plan.points)}
        rows.sort(key=lambda r: order.get(r["id"], len(order)))
        outcome = SweepOutcome(sweep, rows, out, computed, time.perf_counter() - start, runs)
        write_sweep_folder(outcome, options)
    return outcome


@contextmanager
def _lock(out: Path) -> Iterator[None]:
    """Hold the sweep folder's lock (one run computes a sweep at a time); InputError if
    another run holds it. The kernel drops the lock of a killed run."""
    with open(out / LOCK_NAME, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(
                f"{out}: another run is computing this sweep now (it holds {LOCK_NAME}); "
                "wait for it or stop it"
            ) from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _check_folder(out: Path, make_parent: bool = False) -> None:
    """That ``out`` can be the sweep's folder (``make_parent``: its parent, the default
    ``results/``, is made if missing; a missing parent is otherwise an InputError)."""
    check_path_length(out, "the sweep folder")
    if os.path.lexists(out) and not out.is_dir():  # a file, a dangling link, a loop
        raise InputError(f"{out}: exists and is not a folder")
    ours = (LOCK_NAME, f"{STORE_NAME}-wal", f"{STORE_NAME}-shm")
    others = [p for p in out.iterdir() if p.name not in ours] if out.is_dir() else []
    if others and not (out / STORE_NAME).is_file():
        raise InputError(f"{out}: folder exists and is not a sweep folder; choose another")
    if not out.parent.is_dir():
        if out.parent.exists():
            raise InputError(f"{out.parent}: is not a folder (for the sweep folder)")
        if not make_parent:
            raise InputError(f"{out.parent}: folder does not exist (for the sweep folder)")
        try:
            out.parent.mkdir()
        except OSError as err:
            raise InputError(f"{out.parent}: cannot create folder ({err.strerror})") from None
    if not os.access(out if out.is_dir() else out.parent, os.W_OK):
        raise InputError(f"{out}: not writable (for the sweep folder)")


def _compute(the_plan: Plan, store: Store, options: StudyOptions, command: str) -> int:
    by_key = the_plan.by_key()
    done = store.done()
    missing = {k: [p for p in pts if p.id not in done] for k, pts in by_key.items()}
    missing = {k: pts for k, pts in missing.items() if pts}
    n_missing = sum(len(v) for v in missing.values())
    total = len(the_plan.points)
    with dask_client(options.scheduler if missing else None) as client:
        backend = (
            f"dask {client.scheduler.address}"
            if client is not None
            else f"{options.workers} processes"
            if options.workers > 1
            else "in-process"
        )
        run = store.start_run(backend, command, n_missing)
        started = time.perf_counter()
        bar = None
        if options.progress:
            bar = tqdm(
                total=total,
                initial=total - n_missing,
                desc=f"sweep {the_plan.sweep.name}",
                unit="point",
                file=sys.stderr,
                dynamic_ncols=True,
                disable=None,
            )
        computed = 0

        def store_result(key: str, result: dict[str, Any]) -> None:
            nonlocal computed
            if key == the_plan.keys[REFERENCE] and "summary" in result:
                result = {**result, "fixed": result["summary"]}  # its control is the reference's
            rows = _rows(missing.pop(key), {**result, "key": key}, run, command, the_plan.sweep)
            store.insert(rows, run)
            computed += len(rows)
            if bar is not None:
                bar.update(len(rows))
                apex = rows[0].get("apex_m")
                bar.set_postfix_str(
                    f"{rows[0]['id']}: " + (f"{apex:.4f} m" if apex else rows[0]["status"])
                )

        try:
            for key in [k for k in missing if k in the_plan.invalid]:
                store_result(key, {"error": the_plan.invalid[key]})
            if not missing:
                return computed
            reference_key = the_plan.keys[REFERENCE]
            reference = _stored_control(store, REFERENCE)
            first_reference = reference_key in missing
            todo = [k for k in missing if k != reference_key]
            with executor(options.workers, client, len(missing)) as where:
                # one thread per optimisation on workers (a process or a Dask worker thread
                # each); in this process the optimiser's default (a thread per core): the
                # same numbers either way
                threads = 1 if where is not None else None

                def task(key: str, reference: dict[str, Any] | None) -> PointTask:
                    optimisation = replace(the_plan.tasks[key].optimisation, threads=threads)
                    return PointTask(optimisation, reference)

                if where is not None:
                    warm_up(
                        the_plan.tasks[reference_key if first_reference else todo[0]].optimisation
                    )
                if first_reference:  # the reference first: every other point needs its control
                    found = run_jobs(
                        where, point_task, {reference_key: task(reference_key, None)}, store_result
                    )
                    reference = found[reference_key].get("control")
                run_jobs(where, point_task, {k: task(k, reference) for k in todo}, store_result)
        finally:
            store.finish_run(run, time.perf_counter() - started)
            if bar is not None:
                bar.close()
    return computed


def _stored_control(store: Store, point_id: str) -> dict[str, Any] | None:
    row = store.db.execute("SELECT control FROM points WHERE id = ?", (point_id,)).fetchone()
    return None if row is None or row[0] is None else json.loads(row[0])


# ============================================================================ tables


def _mm(value: float | None) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:+.1f}"


def tornado_entries(sweep: Sweep, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per tornado bar: the apex change (mm) at each factor, re-optimised and with the
    reference's control; the change per 10 % in each direction (``low``: from the factor
    below 1 nearest to it, ``high``: above, each scaled to 10 %; NaN without one), the
    least-squares slope per +10 % of the re-optimised changes; sorted by the larger of
    the two re-optimised changes per 10 %."""
    by_id = {r["id"]: r for r in rows}
    ref_apex = by_id.get(REFERENCE, {}).get("apex_m")
    out = []
    for axis in sweep.tornado:
        changes: dict[float, tuple[float | None, float | None]] = {}
        for f in axis.factors:
            r = by_id.get(f"tornado/{axis.label}/{_number_text(f)}", {})
            a, b = r.get("apex_m"), r.get("fixed_apex_m")
            if ref_apex is None or a is None:
                changes[f] = (None, None)
                continue
            changes[f] = ((a - ref_apex) * 1000.0, None if b is None else (b - ref_apex) * 1000.0)
        entry: dict[str, Any] = {
            "label": axis.label,
            "property": axis.property,
            "target": ",".join(axis.targets),
            "changes": changes,
        }
        for side, pick in (("low", lambda f: f < 1.0), ("high", lambda f: f > 1.0)):
            near = sorted((f for f in axis.factors if pick(f)), key=lambda f: abs(f - 1.0))
            d, e = changes[near[0]] if near else (None, None)
            scale = STEP / abs(near[0] - 1.0) if near else math.nan
            entry[f"{side}_mm"] = math.nan if d is None else d * scale
            entry[f"fixed_{side}_mm"] = math.nan if e is None else e * scale
        xs = [1.0] + [f for f, (d, _) in changes.items() if d is not None and f != 1.0]
        ys = [0.0] + [d for f, (d, _) in changes.items() if d is not None and f != 1.0]
        entry["slope_mm"] = _slope(xs, ys)
        out.append(entry)

    def size(e: Mapping[str, Any]) -> float:
        values = [abs(e["low_mm"]), abs(e["high_mm"])]
        values = [v for v in values if math.isfinite(v)]
        return -max(values) if values else 0.0

    out.sort(key=size)
    return out


def _slope(xs: Sequence[float], ys: Sequence[float]) -> float:
    x, y = np.asarray(xs, float), np.asarray(ys, float)
    if len(x) < 2:
        return math.nan
    return float(np.polyfit(x, y, 1)[0] * STEP)


def tornado_tables(sweep: Sweep, entries: Sequence[Mapping[str, Any]]) -> tuple[str, str]:
    factors = sorted({f for a in sweep.tornado for f in a.factors})
    header = [
        "property",
        "re-optimised -10 %",
        "re-optimised +10 %",
        "reference's control -10 %",
        "reference's control +10 %",
        "slope, re-optimised (mm per +10 %)",
    ]
    header += [f"x{_number_text(f)}: re-optimised / reference's control" for f in factors]
    md_rows, csv_rows = [], []
    for e in entries:
        md_rows.append(
            [
                e["label"],
                _mm(e["low_mm"]),
                _mm(e["high_mm"]),
                _mm(e["fixed_low_mm"]),
                _mm(e["fixed_high_mm"]),
                _mm(e["slope_mm"]),
            ]
            + [
                ""
                if f not in e["changes"]
                else f"{_mm(e['changes'][f][0])} / {_mm(e['changes'][f][1])}"
                for f in factors
            ]
        )
        csv_rows.append(
            [
                e["label"],
                e["low_mm"],
                e["high_mm"],
                e["fixed_low_mm"],
                e["fixed_high_mm"],
                e["slope_mm"],
            ]
            + [e["changes"].get(f, (None, None))[k] for f in factors for k in (0, 1)]
        )
    csv_header = [
        "property",
        "reoptimised_mm_per_minus_10pct",
        "reoptimised_mm_per_plus_10pct",
        "fixed_control_mm_per_minus_10pct",
        "fixed_control_mm_per_plus_10pct",
        "reoptimised_slope_mm_per_10pct",
    ]
    csv_header += [
        f"{what}_mm_at_{_number_text(f)}" for f in factors for what in ("reoptimised", "fixed")
    ]
    md = (
        "Apex change (mm) against the reference when one property changes by 10 % (from "
        "the factors nearest 1 on each side, scaled to 10 %), re-optimised and with the "
        "reference's optimal switch times; the least-squares slope of the re-optimised "
        "changes; then the change at each factor (re-optimised / reference's control; — "
        "where the model has no static equilibrium or does not take off). Sorted by the "
        "larger re-optimised change.\n\n" + markdown_table(header, md_rows)
    )
    return md, csv_table(csv_header, csv_rows)


def grid_data(
    grid: Grid, rows: Sequence[Mapping[str, Any]], ref_apex: float | None
) -> dict[str, Any]:
    """A grid's apex changes (mm) as arrays over its axes (re-optimised, reference's
    control), the switch times (ms, after the first) and the optimum's factors."""
    by_id = {r["id"]: r for r in rows}
    shape = tuple(len(a.factors) for a in grid.axes)
    z = np.full(shape, math.nan)
    zf = np.full(shape, math.nan)
    times = np.full((*shape, len(MUSCLE_NAMES)), math.nan)
    for index in itertools.product(*(range(n) for n in shape)):
        combo = [a.factors[i] for a, i in zip(grid.axes, index, strict=True)]
        text = ",".join(
            f"{a.label}={_number_text(f)}" for a, f in zip(grid.axes, combo, strict=True)
        )
        r = by_id.get(f"grid/{grid.name}/{text}", {})
        if r.get("apex_m") is not None and ref_apex is not None:
            z[index] = (r["apex_m"] - ref_apex) * 1000.0
            if r.get("fixed_apex_m") is not None:
                zf[index] = (r["fixed_apex_m"] - ref_apex) * 1000.0
            ts = np.array([r[f"switch_{m}_s"] for m in MUSCLE_NAMES], float)
            times[index] = (ts - ts.min()) * 1000.0
    best = None
    if np.isfinite(z).any():
        k = np.unravel_index(np.nanargmax(z), shape)
        best = tuple(a.factors[i] for a, i in zip(grid.axes, k, strict=True))
    return {"z": z, "fixed": zf, "times": times, "best": best}


def grid_tables(grid: Grid, data: Mapping[str, Any]) -> tuple[str, str]:
    axes = grid.axes
    z, zf = data["z"], data["fixed"]
    parts = []
    csv_rows = []
    for index in itertools.product(*(range(len(a.factors)) for a in axes)):
        combo = [a.factors[i] for a, i in zip(axes, index, strict=True)]
        csv_rows.append([*combo, z[index], zf[index]])
    slices = [()] if len(axes) == 2 else [(k,) for k in range(len(axes[2].factors))]
    for s in slices:
        if s:
            parts.append(f"\n{axes[2].label} x {_number_text(axes[2].factors[s[0]])}:\n\n")
        header = [
            f"{axes[0].label} \\ {axes[1].label}",
            *(_number_text(f) for f in axes[1].factors),
        ]
        md_rows = []
        for i, f0 in enumerate(axes[0].factors):
            md_rows.append(
                [_number_text(f0), *(_mm(z[(i, j, *s)]) for j in range(len(axes[1].factors)))]
            )
        parts.append(markdown_table(header, md_rows))
    best = data["best"]
    best_text = (
        ""
        if best is None
        else (
            "The highest point: "
            + ", ".join(f"{a.label} x {_number_text(f)}" for a, f in zip(axes, best, strict=True))
            + f" ({_mm(float(np.nanmax(z)))} mm).\n"
        )
    )
    md = (
        f"Re-optimised apex change (mm) against the reference over the grid {grid.name}.\n\n"
        + "".join(parts)
        + "\n"
        + best_text
    )
    header = [a.label for a in axes] + ["reoptimised_mm", "fixed_control_mm"]
    return md, csv_table(header, csv_rows)


def write_sweep_folder(outcome: SweepOutcome, options: StudyOptions) -> None:
    """Write the tables, figures and index of the sweep folder from its rows (each file
    atomically; the store stays the one source)."""
    sweep, rows, folder = outcome.sweep, outcome.rows, outcome.out_dir
    remove_stale_temporaries(folder / "index.md")
    header = [c for c in COLUMNS if c not in ("control", "provenance")]
    atomic_write_text(
        folder / "points.csv", csv_table(header, [[r[c] for c in header] for r in rows])
    )
    by_id = {r["id"]: r for r in rows}
    ref = by_id.get(REFERENCE, {})
    ref_apex = ref.get("apex_m")
    formats = options.formats
    parts = [f"# Sweep {sweep.name}\n\n"]
    if sweep.description:
        parts.append(sweep.description + "\n\n")
    n_ok = sum(r["status"] == "ok" for r in rows)
    parts.append(
        f"drake_jump {__version__}; {len(rows)} points ({n_ok} ok), {outcome.computed} computed "
        f"by this run in {outcome.wall_time_s:.1f} s; the store is [`{STORE_NAME}`]({STORE_NAME}) "
        "(table `points`, one row per point).\n\n"
    )
    if ref_apex is not None:
        parts.append(
            f"Reference: apex {ref_apex:.5f} m, total MTC work {ref['total_work_J']:.1f} J, "
            f"efficacy {ref['efficacy']:.4f}.\n\n"
        )
    if outcome.runs:
        parts.append(
            "Runs of this store (wall time — : the run did not end, e.g. it was killed):\n\n"
            + markdown_table(
                ["run", "started", "host", "backend", "points missing", "computed", "wall (s)"],
                [
                    [
                        r["run"],
                        r["started"],
                        r["host"],
                        r["backend"],
                        r["missing"],
                        r["computed"],
                        "—" if r["wall_time_s"] is None else f"{r['wall_time_s']:.1f}",
                    ]
                    for r in outcome.runs
                ],
            )
            + "\n"
        )
    invalid = [r for r in rows if r["status"] != "ok"]
    if invalid:
        parts.append(
            "Invalid points:\n\n"
            + "".join(f"- `{r['id']}`: {r['error']}\n" for r in invalid)
            + "\n"
        )
    files = ["points.csv"]
    if sweep.tornado:
        entries = tornado_entries(sweep, rows)
        md, csv = tornado_tables(sweep, entries)
        atomic_write_text(folder / "tornado.md", md)
        atomic_write_text(folder / "tornado.csv", csv)
        tornado_figure(entries, folder / "tornado", formats)
        panels = []
        for axis in sweep.tornado:
            xs, ts = [1.0], [[ref.get(f"switch_{m}_s") for m in MUSCLE_NAMES]]
            for f in axis.factors:
                r = by_id.get(f"tornado/{axis.label}/{_number_text(f)}", {})
                if r.get("apex_m") is not None and f != 1.0:
                    xs.append(f)
                    ts.append([r[f"switch_{m}_s"] for m in MUSCLE_NAMES])
            arr = np.array(ts, dtype=float)
            order = np.argsort(xs)
            arr = (arr - np.nanmin(arr, axis=1, keepdims=True)) * 1000.0
            panels.append({"title": axis.label, "x": np.asarray(xs)[order], "times_ms": arr[order]})
        switch_time_figure(panels, MUSCLE_NAMES, folder / "switch_times", formats)
        parts += [
            "## One property at a time\n\n",
            md,
            "\n![tornado](tornado.png)\n\n",
            "How each optimal switch time (ms after the first switch) moves with each "
            "property:\n\n![switch times](switch_times.png)\n\n",
        ]
        files += ["tornado.md", "tornado.csv", "tornado.png", "switch_times.png"]
    for grid in sweep.grids:
        data = grid_data(grid, rows, ref_apex)
        md, csv = grid_tables(grid, data)
        atomic_write_text(folder / f"grid_{grid.name}.md", md)
        atomic_write_text(folder / f"grid_{grid.name}.csv", csv)
        grid_figure(
            [a.label for a in grid.axes],
            [np.asarray(a.factors) for a in grid.axes],
            data["z"],
            data["fixed"],
            data["best"],
            folder / f"grid_{grid.name}",
            formats,
        )
        switch_time_figure(
            _grid_time_panels(grid, data),
            MUSCLE_NAMES,
            folder / f"grid_{grid.name}_switch_times",
            formats,
        )
        parts += [
            f"## Grid {grid.name}\n\n",
            grid.description + "\n\n" if grid.description else "",
            md,
            f"\n![grid {grid.name}](grid_{grid.name}.png)\n\n",
            f"![switch times](grid_{grid.name}_switch_times.png)\n\n",
        ]
        files += [f"grid_{grid.name}.md", f"grid_{grid.name}.csv", f"grid_{grid.name}.png"]
    parts += [
        "## Files and queries\n\n",
        "".join(f"- `{f}`\n" for f in files),
        f'\n```sh\nsqlite3 {STORE_NAME} "SELECT id, apex_m, fixed_apex_m, efficacy FROM points '
        'ORDER BY apex_m DESC LIMIT 5"\n```\n',
    ]
    summary = {
        "sweep": sweep.name,
        "source": sweep.source,
        "points": len(rows),
        "computed_by_this_run": outcome.computed,
        "wall_time_s": outcome.wall_time_s,
        "rows": [{k: r[k] for k in header} for r in rows],
        "provenance": provenance(sweep.base_model, sweep.manipulations, options.command),
    }
    atomic_write_text(folder / "sweep.json", json_text(summary))
    text = "".join(parts)
    atomic_write_text(folder / "index.md", text)
    atomic_write_text(folder / "index.html", markdown_page(f"Sweep {sweep.name}", text))


def _grid_time_panels(grid: Grid, data: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Switch times along the first axis, one panel per factor of the second (the third
    axis, if any, at its middle factor)."""
    times = data["times"]
    if times.ndim == 4:
        times = times[:, :, times.shape[2] // 2, :]
    a0, a1 = grid.axes[0], grid.axes[1]
    return [
        {
            "title": f"{a1.label} x {_number_text(f)}",
            "x": np.asarray(a0.factors),
            "times_ms": times[:, j, :],
            "xlabel": a0.label,
        }
        for j, f in enumerate(a1.factors)
    ]


# ============================================================================ the command


def sweep_command(
    name_or_path: str | Path | Sweep,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    seed: int | None = None,
    max_evaluations: int | None = None,
    fast: bool | None = None,
    progress: bool = True,
    json: str | Path | None = None,
    command: str | None = None,
    stream: TextIO | None = None,
    max_points: int = DEFAULT_MAX_POINTS,
) -> SweepOutcome:
    """``drake-jump study SWEEP``: compute the missing points of a sweep into
    ``OUT/sweep.sqlite`` (default ``results/NAME``), write its tables and figures, print
    the tornado's top rows and where the folder is. Options as for a study; a sweep of
    more than ``max_points`` points is refused, and the count is announced on stderr."""
    if workers is not None and scheduler is not None:
        raise InputError("give either --workers or --scheduler, not both")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise InputError(f"--max-points: must be a whole number >= 1, got {max_points!r}")
    sweep = (
        name_or_path
        if isinstance(name_or_path, Sweep)
        else load_sweep(name_or_path, max_points=max_points)
    )
    if sweep.point_count > max_points:  # a Sweep given as such
        raise InputError(
            f"sweep {sweep.name!r}: {sweep.point_count} points, more than the {max_points} "
            f"allowed; give --max-points {sweep.point_count} to run them all"
        )
    fast = fast_mode() if fast is None else bool(fast)
    options = StudyOptions(
        workers=workers if workers is not None else default_workers(),
        scheduler=scheduler,
        seed=seed,
        max_evaluations=max_evaluations,
        fast_budget=fast,
        animation=False,
        replay=False,
        progress=progress,
        command=command,
    )
    options.settings_for(sweep)
    folder = Path(out) if out is not None else Path("results") / sweep.name
    if json is not None:
        check_output_file(json, "--json")
    inputs = [("the sweep file", sweep.source), ("the sweep's model", sweep.parameters.source)]
    check_distinct(
        [("--out", folder), ("--json", json)],
        [(what, path) for what, path in inputs if path and os.path.isfile(path)],
    )
    _check_folder(resolved(folder), make_parent=out is None)  # the default results/ is made
    outcome = run_sweep(sweep, folder, options)
    if json is not None:
        emit_json(
            [{k: r[k] for k in COLUMNS if k != "provenance"} for r in outcome.rows],
            json,
            recover_in=folder,
        )
    if str(json) != "-":
        stream = stream if stream is not None else sys.stdout
        stream.write(
            f"{len(outcome.rows)} points ({outcome.computed} computed now, the rest from the "
            f"store) in {outcome.wall_time_s:.1f} s\n"
        )
        if sweep.tornado:
            stream.write((folder / "tornado.md").read_text().split("\n\n", 1)[1] + "\n")
        stream.write(
            f"sweep folder: {folder}  (open {folder / 'index.html'}; store {folder / STORE_NAME})\n"
        )
    return outcome


__all__ = [
    "BUILTIN_SWEEPS",
    "COLUMNS",
    "PROPERTIES",
    "Sweep",
    "is_sweep",
    "load_sweep",
    "plan",
    "point_task",
    "read_store",
    "run_sweep",
    "sweep_command",
    "sweep_from_dict",
]
