"""What a sweep is: the properties it can scale, its axes, grids and points, and the
reading of a sweep file (the ``sweep:`` section of a study file; the package docstring
shows one).

The properties (:data:`PROPERTIES`) are manipulations of
:mod:`drake_jump.model.manipulations`: per MTC ``fmax`` (strengthen), ``lce_opt``,
``se_strain`` (tendon-compliance), ``se_slack``, ``width``; of the model ``vmax``
(Hill's b_rel, so v_max = b_rel / a_rel l_CE,opt scales by the factor), ``hill_a``,
``hill_b``, ``pe_rest_length`` and the Hatze constants ``hatze_rate``,
``hatze_calcium``, ``hatze_sensitivity``, ``hatze_length_k``; per segment ``mass``
(its inertia and CM unchanged). An axis of a grid scales its ``muscles`` (one or
several, ``VAS,RF``) or ``segments`` together.

Reading a file (:func:`load_sweep`, :func:`sweep_from_dict`) checks every key, name
and factor, and fails with one line that starts with the file's name.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from drake_jump.model.manipulations import check_manipulations
from drake_jump.model.params import (
    MUSCLE_NAMES,
    SEGMENT_NAMES,
    ModelParameters,
    read_yaml,
)
from drake_jump.model.resources import model_directory
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.studies.format import ConditionControl, optimise_control, study_header
from drake_jump.studies.schema import FAST_OPTIMIZER, SweepFile, optimizer_settings
from drake_jump.util.errors import DrakeJumpError, InputError
from drake_jump.util.schema import load_typed

BUILTIN_SWEEPS: tuple[str, ...] = ("sensitivity", "vas-gas-fmax")
"""Sweeps shipped with the package (``sdf/study_NAME.yaml``), runnable by name."""
REFERENCE = "reference"
"""The id of the reference point (no manipulation beyond the sweep's common ones)."""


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
        f = number_text(factor)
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
    """A validated sweep study (a file: see the package docstring)."""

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
    control: ConditionControl = field(default_factory=lambda: optimise_control(None, "control"))
    """The family optimised at every point, its options and depth limit (key
    ``control``, as a condition's ``optimise``)."""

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
                        f"tornado/{axis.label}/{number_text(f)}",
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
                text = ",".join(f"{label}={number_text(f)}" for label, f in coords)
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


def number_text(value: float) -> str:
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


def _sweep(
    data: Any, base_dir: Path | None, default_name: str, max_points: int = DEFAULT_MAX_POINTS
) -> Sweep:
    load_typed(SweepFile, data)  # the shape: keys, types, ranges
    name, description, model, parameters, common, optimizer, fast = study_header(
        data, base_dir, default_name
    )
    section = data["sweep"]
    default_factors = section.get("factors")
    if default_factors is not None:
        default_factors = _factors(default_factors, "sweep: factors")
    tornado: list[Axis] = []
    blocks = section.get("tornado") or []
    if isinstance(blocks, Mapping):
        blocks = [blocks]
    for i, block in enumerate(blocks):
        tornado += _tornado_block(block, f"sweep: tornado[{i}]", default_factors)
    grids: list[Grid] = []
    raw_grids = section.get("grids") or []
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
        control=_control(data.get("control")),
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


def _control(value: Any) -> ConditionControl:
    """The sweep's ``control``: what a condition's ``optimise`` gives, without a warm
    start or seeds (every point is optimised once, from the family's initial values)."""
    control = optimise_control(value, "control")
    if control.initial is not None or control.seeds != 1:
        raise InputError("control: a sweep's points take no initial and no seeds")
    return control


def _factors(value: Any, where: str) -> tuple[float, ...]:
    if not isinstance(value, list):  # one number (the schema checked the types)
        value = [value]
    if not value:
        raise InputError(f"{where}: expected a non-empty list of factors, got {value!r}")
    out = []
    for v in value:
        if not math.isfinite(v):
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


__all__ = [
    "BUILTIN_SWEEPS",
    "DEFAULT_MAX_POINTS",
    "PROPERTIES",
    "REFERENCE",
    "Axis",
    "Grid",
    "Point",
    "Property",
    "Sweep",
    "builtin_sweep_path",
    "is_sweep",
    "load_sweep",
    "number_text",
    "sweep_from_dict",
]
