"""The state of one optimisation run: its phase, counters, history, best candidate and
each back end's checkpoint record. A checkpoint (:mod:`drake_jump.ocp.checkpoint`)
stores a :class:`RunState`; the run's loop (:mod:`drake_jump.ocp.optimizer`) and the
back ends (:mod:`drake_jump.ocp.backends`) update it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np


class Phase(StrEnum):
    """What a run is doing: one back end's phase, or done. A :class:`RunState` and a
    history entry hold the plain string (``Phase.CMAES.value``: a checkpoint holds no
    enum, which its reader would have to call to rebuild)."""

    CMAES = "cmaes"
    NLOPT = "nlopt"
    IPOPT = "ipopt"
    GRADIENT = "gradient"
    DONE = "done"


@dataclass
class RunState:
    """The state of one optimisation: what a checkpoint stores."""

    phase: str
    """A :class:`Phase` value: ``cmaes``, ``nlopt``, ``ipopt`` or ``done``."""
    initial_state: dict[str, Any]
    """:meth:`InitialState.to_dict` of the start, to the last bit (a resumed run starts
    where the first session did)."""
    es: Any = None
    """The CMA-ES back end's record: pycma's CMAEvolutionStrategy (None before the CMA-ES
    phase starts)."""
    nlopt: Any = None
    """The NLopt back end's record, a
    :class:`~drake_jump.ocp.backends.nlopt.NloptRecord` (None before its phase). Checkpoints
    written before IPOPT had its own field hold IPOPT's record here:
    :func:`~drake_jump.ocp.checkpoint.read_checkpoint` moves it to :attr:`ipopt`."""
    evaluations: int = 0
    generations: int = 0
    """CMA-ES generations and NLopt checkpoint blocks."""
    failed_evaluations: int = 0
    wall_time_s: float = 0.0
    """s, over all sessions, at the last save."""
    history: list[dict[str, Any]] = field(default_factory=list)
    best_apex_m: float = -math.inf
    """m: the best objective so far."""
    best_x: np.ndarray | None = None
    """The decision vector of the best objective."""
    stop_reason: dict[str, Any] = field(default_factory=dict)
    ipopt: Any = None
    """The IPOPT back end's record, an :class:`~drake_jump.ocp.backends.ipopt.IpoptRecord`
    (None before its phase; a class attribute too, so a state unpickled from an older
    checkpoint, whose ``__dict__`` lacks it, reads None)."""
    gradient: Any = None
    """The gradient back end's record, a
    :class:`~drake_jump.ocp.backends.gradient.GradientRecord` (None before its phase; a
    class attribute too, for states of older checkpoints)."""
