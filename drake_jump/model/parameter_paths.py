"""Editing a parameter set at a dotted path of its YAML schema: what the manipulations
``set:`` and ``scale:`` (:mod:`drake_jump.model.manipulations`) do.

A path names a field as the YAML does: ``muscles.VAS.max_isometric_force``, a list
entry by index (``muscles.GAS.mtc_length.knee.1``), a segment's mass or inertia as
``segments.hat.mass`` (created from the plant's value when the set has no override).

An edit goes through ``to_dict() -> edit -> parameters_from_dict``, so every value is
validated as if read from a parameter file. Errors name the manipulation string:
InputError for a path or value that does not fit the schema, ParameterError for a
set that is not physical.
"""

from __future__ import annotations

import copy
import math
from typing import Any

from drake_jump.model.params import SEGMENT_NAMES, ModelParameters, parameters_from_dict
from drake_jump.model.posture import segment_mass_properties
from drake_jump.util.errors import InputError, ParameterError


def format_number(value: float) -> str:
    """Shortest text that reads back as the same float ('1.2', '10000', 'inf')."""
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def editable_dict(parameters: ModelParameters, path: tuple[str, ...], with_plant: bool) -> dict:
    """``parameters.to_dict()`` (a deep copy), with the segment named by ``path`` filled in.

    Segments without an override are absent from to_dict(); a path
    ``segments.SEG.FIELD`` creates the entry, taking the current value from the plant
    when ``with_plant`` (needed by ``scale``).
    """
    data = copy.deepcopy(parameters.to_dict())
    if len(path) == 3 and path[0] == "segments" and path[1] in SEGMENT_NAMES:
        seg, fld = path[1], path[2]
        if fld in ("mass", "inertia"):
            entry = data.setdefault("segments", {}).setdefault(seg, {})
            if fld not in entry:
                if with_plant:
                    mass, inertia = segment_mass_properties(parameters)[seg]
                    entry[fld] = mass if fld == "mass" else inertia
                else:
                    entry[fld] = 1.0  # a placeholder of the right type (check only)
    return data


def locate(data: dict, path: tuple[str, ...], manipulation: str) -> tuple[Any, Any, Any]:
    """(container, key, current value) of ``path`` in ``data``; InputError naming the path."""
    node: Any = data
    dotted = ".".join(path)
    for depth, part in enumerate(path):
        where = ".".join(path[:depth]) or "top level"
        if isinstance(node, dict):
            if part not in node:
                known = ", ".join(str(k) for k in node)
                raise InputError(
                    f"manipulation {manipulation!r}: unknown parameter path {dotted!r} "
                    f"({where} has {known})"
                )
            key: Any = part
        elif isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise InputError(
                    f"manipulation {manipulation!r}: unknown parameter path {dotted!r} "
                    f"({where} is a list of {len(node)}: use an index 0..{len(node) - 1})"
                )
            key = int(part)
        else:
            raise InputError(
                f"manipulation {manipulation!r}: unknown parameter path {dotted!r} "
                f"({where} is a value, not a section)"
            )
        if depth == len(path) - 1:
            return node, key, node[key]
        node = node[key]
    raise AssertionError("unreachable")


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def typed_like(old: Any, new: Any, manipulation: str, path: tuple[str, ...], text: str = "") -> Any:
    """``new`` checked to be of the kind of ``old`` (boolean, number, list of numbers, string).

    ``text`` is the value as written: a string field takes it when YAML read a word such
    as ``yes`` as a boolean. A boolean field takes what YAML reads as one (true/false,
    yes/no, on/off) and the numbers 1 and 0.
    """
    dotted = ".".join(path)
    if isinstance(old, bool):
        if isinstance(new, bool):
            return new
        if is_number(new) and new in (0, 1):
            return bool(new)
        raise InputError(
            f"manipulation {manipulation!r}: {dotted} needs true or false (yes/no, 1/0), "
            f"got {text or new!r}"
        )
    if is_number(old):
        if not is_number(new):
            raise InputError(f"manipulation {manipulation!r}: {dotted} needs a number, got {new!r}")
        return float(new)
    if isinstance(old, list):
        if not isinstance(new, list) or not all(is_number(v) for v in new):
            example = ", ".join("0" for _ in old)
            raise InputError(
                f"manipulation {manipulation!r}: {dotted} needs a list of numbers like "
                f"[{example}], got {new!r}"
            )
        return [float(v) for v in new]
    if isinstance(old, str):
        if isinstance(new, bool) and text:
            return text
        if not isinstance(new, (str, int, float)) or isinstance(new, bool):
            raise InputError(f"manipulation {manipulation!r}: {dotted} needs a string, got {new!r}")
        return new if isinstance(new, str) else format_number(new)
    if isinstance(old, dict):
        fields = ", ".join(str(k) for k in old)
        raise InputError(
            f"manipulation {manipulation!r}: {dotted} is a section; set one of its fields "
            f"({dotted}.FIELD, FIELD one of {fields})"
        )
    raise InputError(
        f"manipulation {manipulation!r}: {dotted} cannot be set (a {type(old).__name__})"
    )


def scaled(old: Any, factor: float, manipulation: str, path: tuple[str, ...]) -> Any:
    if is_number(old):
        return old * factor
    if isinstance(old, list) and all(is_number(v) for v in old):
        return [v * factor for v in old]
    raise InputError(
        f"manipulation {manipulation!r}: {'.'.join(path)} is not numeric and cannot be scaled"
    )


def rebuild(parameters: ModelParameters, data: dict, manipulation: str) -> ModelParameters:
    """Validate an edited mapping as a parameter set; ParameterError naming the manipulation."""
    source = parameters.source or "<parameters>"
    try:
        return parameters_from_dict(data, source=source)
    except ParameterError as err:
        message = str(err)
        if message.startswith(f"{source}: "):
            message = message[len(source) + 2 :]
        raise ParameterError(f"manipulation {manipulation!r}: {message}") from None


__all__ = [
    "editable_dict",
    "format_number",
    "is_number",
    "locate",
    "rebuild",
    "scaled",
    "typed_like",
]
