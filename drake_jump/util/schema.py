"""Dataclasses as the schema of the files the package reads, and of the options its
commands share.

A schema is a frozen dataclass whose fields are annotated with their types (``int``,
``float``, ``str``, ``bool``, ``Literal[...]``, ``X | None``, ``list[X]``,
``tuple[X, ...]``, ``dict[str, X]``, nested schema dataclasses, unions of those) and
described by :func:`key` (help text, unit, command-line aliases). From that one
description come:

- :func:`load_typed`: a file's mapping checked strictly (unknown keys, wrong types,
  ranges) into the dataclass, every problem one line naming the file and the key. The
  checking is pydantic's (pydantic-core), run in its strict JSON mode: a number is not
  read from a string, nor a whole number from ``true``, a mapping is never taken for a
  list; ``inf`` and ``.nan`` stay numbers.
- :func:`schema_markdown`: the documentation of the format (a table per dataclass), so
  that the documentation cannot drift from the loader.
- :func:`add_options` and :func:`given_options`: command-line flags of the scalar
  fields (``--max-evaluations`` for ``max_evaluations``), so that a setting has one name
  in a file and on the command line.

Ranges are ``Annotated[int, Ge(1)]`` (``annotated_types``, which pydantic reads) in the
annotation. pydantic itself is imported when a file is first checked, not with this
module, so that a command that reads no file does not pay for it.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Literal, Union, dataclass_transform, get_args, get_origin

from drake_jump.util.errors import InputError

__all__ = [
    "schema",
    "add_options",
    "given_options",
    "key",
    "load_typed",
    "option_flag",
    "schema_markdown",
    "scalar_fields",
]


@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field,))
def schema[C](cls: type[C]) -> type[C]:
    """A frozen dataclass that is a schema: a key it does not name is an error."""
    cls.__pydantic_config__ = {"extra": "forbid"}  # type: ignore[attr-defined]
    return dataclasses.dataclass(frozen=True)(cls)


def key(
    default: Any = dataclasses.MISSING,
    *,
    help: str,  # noqa: A002 - the word argparse and readers use
    unit: str | None = None,
    aliases: Sequence[str] = (),
    default_factory: Any = dataclasses.MISSING,
    cli: bool = True,
) -> Any:
    """A schema field: its default, its ``help`` (one sentence), its ``unit`` and the
    extra command-line flags that also set it (``aliases``, e.g. ``--budget``);
    ``cli=False`` keeps it off the command line."""
    metadata = {"help": help, "unit": unit, "aliases": tuple(aliases), "cli": cli}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


# ----------------------------------------------------------------------------- types


def _strip(tp: Any) -> Any:
    """``tp`` without ``Annotated[...]``."""
    while get_origin(tp) is typing.Annotated:
        tp = get_args(tp)[0]
    return tp


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (Union, types.UnionType)


def _optional(tp: Any) -> Any:
    """``tp`` without ``Annotated`` and without the ``None`` of ``X | None`` (pydantic
    names no branch for it)."""
    tp = _strip(tp)
    if _is_union(tp):
        rest = [a for a in get_args(tp) if a is not type(None)]
        if len(rest) == 1:
            return _strip(rest[0])
        if len(rest) < len(get_args(tp)):
            return Union[tuple(rest)]  # noqa: UP007 - built from a tuple
    return tp


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def _constraints(tp: Any) -> dict[str, Any]:
    """The ``ge``, ``gt``, ``le``, ``lt``, ``min_length`` of an ``Annotated`` type."""
    out: dict[str, Any] = {}
    while get_origin(tp) is typing.Annotated:
        for extra in get_args(tp)[1:]:
            for item in (extra, *getattr(extra, "metadata", ())):
                for name in ("ge", "gt", "le", "lt", "min_length", "max_length"):
                    if getattr(item, name, None) is not None:
                        out[name] = getattr(item, name)
        tp = get_args(tp)[0]
    return out


def type_text(tp: Any) -> str:
    """How a reader would name the type ``tp`` (documentation, messages)."""
    bounds = _constraints(tp)
    tp = _strip(tp)
    if tp is type(None):
        return "null"
    if tp is bool:
        return "true or false"
    if tp is int:
        text = "whole number"
    elif tp is float:
        text = "number"
    elif tp is str:
        text = "text"
    elif tp is Any:
        return "anything"
    elif get_origin(tp) is Literal:
        return "one of " + ", ".join(f"`{v}`" for v in get_args(tp))
    elif _is_union(tp):
        return " or ".join(type_text(a) for a in get_args(tp))
    elif get_origin(tp) in (list, tuple, Sequence):
        text = "list of " + type_text(get_args(tp)[0])
    elif get_origin(tp) in (dict, Mapping):
        value = get_args(tp)[1]
        text = "mapping" if value is Any else "mapping of " + type_text(value)
    elif dataclasses.is_dataclass(tp):
        return f"mapping ({tp.__name__})"
    else:
        text = getattr(tp, "__name__", str(tp))
    limits = [
        f"{op} {bounds[k]:g}"
        for k, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
        if k in bounds
    ]
    if "min_length" in bounds:
        limits.append(f"at least {bounds['min_length']}")
    return text + (f" ({', '.join(limits)})" if limits else "")


# ----------------------------------------------------------------------------- loading


@functools.cache
def _adapter(cls: type) -> Any:
    from pydantic import TypeAdapter  # noqa: PLC0415 - on first use (module docstring)

    return TypeAdapter(cls)


def _json(data: Any) -> str:
    """``data`` (a YAML file's mapping) as JSON; anything JSON has no type for (a date,
    a YAML-tagged object) becomes its text, which the schema then refuses by type."""
    return json.dumps(data, allow_nan=True, default=str)


def load_typed[T](cls: type[T], data: Any, where: str = "", top: str = "top level") -> T:
    """``data`` checked against the schema dataclass ``cls`` and built into it;
    InputError of one line (``where: key: key[2]: what is wrong``) otherwise; ``top``
    names the mapping itself (none for a mapping inside another, named by ``where``)."""
    from pydantic import ValidationError  # noqa: PLC0415 - on first use (module docstring)

    try:
        return _adapter(cls).validate_json(_json(data), strict=True)
    except ValidationError as err:
        path, text = _message(cls, err.errors())
        parts = [p for p in (where, path or top) if p]
        raise InputError(": ".join([*parts, text])) from None


def _walk(cls: type, loc: Sequence[Any]) -> tuple[str, Any, Any]:
    """The path text of ``loc`` (pydantic's location of an error) in ``cls``, the type
    found there and the type of its parent (union branches named by pydantic skipped)."""
    path = ""
    tp: Any = cls
    parent: Any = None
    for item in loc:
        tp = _optional(tp)
        if _is_union(tp):
            branches = [a for a in get_args(tp) if _branch_name(a) == item]
            if branches:
                tp = branches[0]
                continue
        parent = tp
        if dataclasses.is_dataclass(tp) and isinstance(item, str):
            path += f": {item}" if path else item
            tp = _hints(tp).get(item, Any)
        elif isinstance(item, int):
            path += f"[{item}]"
            args = get_args(tp)
            tp = args[0] if args else Any
        else:
            path += f": {item}" if path else str(item)
            args = get_args(tp)
            tp = args[-1] if args else Any
    return path, tp, parent


def _branch_name(tp: Any) -> str:
    """The name pydantic gives the branch ``tp`` of a union in an error's location."""
    tp = _strip(tp)
    if tp is Any:
        return "any"
    if dataclasses.is_dataclass(tp) or tp in (int, float, str, bool):
        return tp.__name__
    if get_origin(tp) is Literal:
        return "literal[" + ",".join(repr(a) for a in get_args(tp)) + "]"
    origin = get_origin(tp)
    if origin is not None:
        args = ",".join("..." if a is Ellipsis else _branch_name(a) for a in get_args(tp))
        return f"{getattr(origin, '__name__', str(origin))}[{args}]"
    return str(tp)


_TYPES = {
    "int_type": "a whole number",
    "int_from_float": "a whole number",
    "float_type": "a number",
    "string_type": "text",
    "bool_type": "true or false",
    "list_type": "a list",
    "tuple_type": "a list",
    "dict_type": "a mapping",
    "dataclass_type": "a mapping",
    "model_type": "a mapping",
    "none_required": "nothing (null)",
}


def _got(value: Any) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return repr(value)


def _one(cls: type, error: Mapping[str, Any]) -> tuple[str, str]:
    """(path, message) of one pydantic error."""
    kind, ctx, value = error["type"], error.get("ctx") or {}, error.get("input")
    loc = tuple(error["loc"])
    if kind == "unexpected_keyword_argument":
        path, _, parent = _walk(cls, loc)
        where, _, name = path.rpartition(": ")
        allowed = ""
        if dataclasses.is_dataclass(parent):
            allowed = f" (allowed: {', '.join(f.name for f in dataclasses.fields(parent))})"
        return where, f"unknown key {name!r}{allowed}"
    path, tp, _ = _walk(cls, loc)
    if kind in ("missing", "missing_argument", "missing_keyword_argument"):
        where, _, name = path.rpartition(": ")
        return where, f"missing key {name!r}"
    if kind in _TYPES:
        return path, f"expected {_TYPES[kind]}, got {_got(value)}"
    if kind == "literal_error":
        return path, f"{_got(value)} is not one of {ctx.get('expected', '')}"
    for name, op in (
        ("greater_than_equal", ">="),
        ("greater_than", ">"),
        ("less_than_equal", "<="),
        ("less_than", "<"),
    ):
        if kind == name:
            limit = next(iter(ctx.values())) if ctx else "?"
            limit = f"{limit:g}" if isinstance(limit, (int, float)) else limit
            return path, f"must be {op} {limit}, got {_got(value)}"
    if kind == "too_short":
        got, least = ctx.get("actual_length", 0), ctx.get("min_length", 1)
        return (
            path,
            f"expected at least {least} entr{'y' if least == 1 else 'ies'}, got {got or 'none'}",
        )
    if kind == "too_long":
        return (
            path,
            f"expected at most {ctx.get('max_length')} entries, got {ctx.get('actual_length')}",
        )
    if kind == "finite_number":
        return path, f"expected a finite number, got {_got(value)}"
    return path, f"{error['msg']} (got {_got(value)})" if value is not None else error["msg"]


def _message(cls: type, errors: Sequence[Mapping[str, Any]]) -> tuple[str, str]:
    """(where, what) of pydantic's ``errors`` (where empty: the top level): the first
    error, or, when the first errors are the branches of one union (the same place),
    what that place accepts."""
    # a key the schema does not know explains more than the missing one it stands for
    errors = sorted(errors, key=lambda e: e["type"] != "unexpected_keyword_argument")
    first = _one(cls, errors[0])
    same = [e for e in errors if _walk(cls, e["loc"])[0] == first[0]]
    if len(same) > 1:
        _, tp, _ = _walk(cls, tuple(errors[0]["loc"])[:-1])
        value = errors[0].get("input")
        path = first[0]
        _, union, _ = _walk(cls, _union_loc(cls, errors[0]["loc"]))
        accepted = type_text(union) if _is_union(_strip(union)) else type_text(tp)
        return path, f"expected {accepted}, got {_got(value)}"
    return first


def _union_loc(cls: type, loc: Sequence[Any]) -> tuple[Any, ...]:
    """The location of the union whose branch the error at ``loc`` names."""
    tp: Any = cls
    for k, item in enumerate(loc):
        tp = _optional(tp)
        if _is_union(tp):
            branches = [a for a in get_args(tp) if _branch_name(a) == item]
            if branches:
                return tuple(loc[:k])
        if dataclasses.is_dataclass(tp) and isinstance(item, str):
            tp = _hints(tp).get(item, Any)
        else:
            args = get_args(tp)
            tp = (args[0] if isinstance(item, int) else args[-1]) if args else Any
    return tuple(loc)


# ----------------------------------------------------------------------------- documentation


def _default_text(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if dataclasses.is_dataclass(value):
        return "its defaults"
    if isinstance(value, (list, tuple)) and not value:
        return "[]"
    return f"`{value}`"


def _nested(tp: Any) -> Iterable[type]:
    tp = _strip(tp)
    if dataclasses.is_dataclass(tp):
        yield tp
    for arg in get_args(tp):
        if arg is not Ellipsis:
            yield from _nested(arg)


def schema_markdown(cls: type, title: str, level: int = 2) -> str:
    """Markdown documentation of the schema ``cls`` and every schema it nests: per
    dataclass its docstring's first paragraph and a table of its keys (type, default,
    unit, meaning)."""
    seen: list[type] = []
    queue = [cls]
    while queue:
        current = queue.pop(0)
        if current in seen:
            continue
        seen.append(current)
        for f in dataclasses.fields(current):
            queue += [t for t in _nested(_hints(current)[f.name]) if t not in seen]
    parts = [f"{'#' * level} {title}\n\n"]
    for current in seen:
        doc = " ".join((current.__doc__ or "").strip().split("\n\n")[0].split())
        doc = doc.replace("``", "`")
        name = "the top level" if current is cls else f"`{current.__name__}`"
        parts.append(f"{'#' * (level + 1)} Keys of {name}\n\n{doc}\n\n")
        parts.append("| key | type | default | unit | meaning |\n|---|---|---|---|---|\n")
        for f in dataclasses.fields(current):
            meta = f.metadata
            help_text = str(meta.get("help", "")).replace("|", "\\|")
            kind = type_text(_hints(current)[f.name]).replace("|", "\\|")
            parts.append(
                f"| `{f.name}` | {kind} | {_default_text(f)} | {meta.get('unit') or ''} | "
                f"{help_text} |\n"
            )
        parts.append("\n")
    return "".join(parts)


# ----------------------------------------------------------------------------- command line


def option_flag(name: str, prefix: str = "") -> str:
    """The command-line flag of the field ``name``: ``--max-evaluations``."""
    return "--" + (prefix + name).replace("_", "-")


def scalar_fields(cls: type) -> list[dataclasses.Field]:
    """The fields of ``cls`` that the command line can set (a scalar, optional or not,
    and not ``cli=False``)."""
    out = []
    for f in dataclasses.fields(cls):
        tp = _strip(_hints(cls)[f.name])
        args = [a for a in get_args(tp) if a is not type(None)] if _is_union(tp) else [tp]
        if not f.metadata.get("cli", True) or len(args) != 1:
            continue
        base = _strip(args[0])
        if base in (int, float, str, bool) or get_origin(base) is Literal:
            out.append(f)
    return out


def _parser_of(tp: Any) -> Any:
    tp = _strip(tp)
    if _is_union(tp):
        tp = _strip(next(a for a in get_args(tp) if a is not type(None)))
    if tp is float:
        return _number
    if tp is int:
        return int
    return str


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def add_options(
    parser: argparse._ActionsContainer, cls: type, prefix: str = "", default_note: str = ""
) -> None:
    """A flag per :func:`scalar_fields` field of ``cls`` (and its aliases), absent from
    the namespace unless given (:func:`given_options` collects them). ``default_note``
    replaces the default in the help (e.g. "default: the study's")."""
    for f in scalar_fields(cls):
        tp = _hints(cls)[f.name]
        meta = f.metadata
        unit = f", {meta['unit']}" if meta.get("unit") else ""
        default = default_note or f"default {_default_text(f).strip('`')}"
        extra: dict[str, Any] = {}
        base = _strip(tp)
        if _is_union(base):
            base = _strip(next(a for a in get_args(base) if a is not type(None)))
        if get_origin(base) is Literal:
            extra["choices"] = [str(v) for v in get_args(base)]
        optional = _is_union(_strip(tp))
        if base is bool:
            extra["type"] = _bool
            extra["metavar"] = "true|false"
        elif "choices" not in extra:
            parse = _parser_of(tp)
            extra["type"] = _or_none(parse) if optional else parse
            name = {int: "N", float: (meta.get("unit") or "X").upper()}.get(base, "NAME")
            extra["metavar"] = f"{name}|none" if optional else name
        parser.add_argument(
            option_flag(f.name, prefix),
            *meta.get("aliases", ()),
            dest=f"{prefix}{f.name}",
            default=argparse.SUPPRESS,
            help=f"{meta.get('help', '')}{unit} ({default})",
            **extra,
        )


def _or_none(parse: Any) -> Any:
    def parse_or_none(text: str) -> Any:
        return None if text.strip().lower() in ("none", "null") else parse(text)

    return parse_or_none


def _bool(text: str) -> bool:
    value = text.strip().lower()
    if value in ("true", "yes", "1"):
        return True
    if value in ("false", "no", "0"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def given_options(args: argparse.Namespace, cls: type, prefix: str = "") -> dict[str, Any]:
    """The fields of ``cls`` given on the command line (by :func:`add_options`)."""
    return {
        f.name: getattr(args, f"{prefix}{f.name}")
        for f in scalar_fields(cls)
        if hasattr(args, f"{prefix}{f.name}")
    }
