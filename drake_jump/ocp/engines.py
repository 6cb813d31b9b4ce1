"""The evaluator engines an optimisation can run on, by name.

An evaluator maps (control, initial state) to a
:class:`~drake_jump.sim.evaluator.JumpOutcome`; every engine's has the same call:

- ``compiled`` (default): the compiled fast path,
  :class:`~drake_jump.fast.evaluator.CompiledEvaluator` (about a millisecond a jump);
- ``diagram``: the Drake Diagram itself, :class:`~drake_jump.sim.evaluator.DiagramEvaluator`
  (the reference the compiled path is checked against).

There is no fallback: an engine that cannot be used is an
:class:`EngineUnavailableError` naming the cause, so a comparison of the engines never
compares the Diagram with itself.

>>> evaluate = make_evaluator(model, "compiled")
>>> evaluate(control, model.equilibrium()).apex_height_m
"""

from __future__ import annotations

from typing import Any

from drake_jump.sim.evaluator import DiagramEvaluator
from drake_jump.sim.model import Model
from drake_jump.util.errors import InputError

try:
    from drake_jump.fast.evaluator import CompiledEvaluator
except ImportError as err:  # the compiled path's dependencies are broken or missing
    CompiledEvaluator = None
    _COMPILED_IMPORT_ERROR: str | None = f"{type(err).__name__}: {err}"
else:
    _COMPILED_IMPORT_ERROR = None

DEFAULT_ENGINE = "compiled"
"""The engine an optimisation uses when none is named."""

ENGINES: dict[str, type | None] = {"compiled": CompiledEvaluator, "diagram": DiagramEvaluator}
"""Evaluator class of each engine (None for an engine whose module failed to import)."""


class EngineUnavailableError(InputError):
    """The named engine exists but cannot be used here (its module failed to load)."""


def check_engine(engine: str | None) -> str:
    """The engine name (``engine``, or :data:`DEFAULT_ENGINE` for None) once it is known
    to be usable: InputError for an unknown name, EngineUnavailableError naming the
    cause for one that failed to import."""
    name = DEFAULT_ENGINE if engine is None else engine
    if not isinstance(name, str) or name not in ENGINES:
        raise InputError(f"unknown engine {name!r}: use one of {', '.join(ENGINES)}")
    if ENGINES[name] is None:
        raise EngineUnavailableError(
            f"engine {name} is not available (its module failed to import: "
            f"{_COMPILED_IMPORT_ERROR})"
        )
    return name


def make_evaluator(
    model: Model, engine: str | None = None, *, track_lowest_cm: bool = False, **options: Any
):
    """An evaluator of ``model`` on the named engine, called as
    ``evaluator(control, initial_state) -> JumpOutcome``.

    ``track_lowest_cm``: the outcomes must carry the lowest CM height (the compiled path
    always records it; the Diagram needs a monitor on every step, which costs time, so
    it has one only when asked). ``options`` go to the engine's evaluator (tolerances,
    ``max_time``). An import failure of the compiled path met while building it (its
    generated skeleton module) is an EngineUnavailableError naming the cause."""
    name = check_engine(engine)
    cls = ENGINES[name]
    if cls is DiagramEvaluator:
        options["track_lowest_cm"] = bool(track_lowest_cm)
    try:
        return cls(model, **options)
    except ImportError as err:
        raise EngineUnavailableError(
            f"engine {name} is not available ({type(err).__name__}: {err})"
        ) from None
