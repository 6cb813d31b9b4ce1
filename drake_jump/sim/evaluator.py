"""Fast evaluation of a jump's apex height, for optimisers and sweeps.

An *evaluator* maps (switch times, initial state, ramp rate) to a :class:`JumpOutcome`
without recording time series. Two engines:

- ``diagram``: the Drake Diagram itself (no loggers), the reference;
- ``compiled``: :mod:`drake_jump.fast.compiled`, a compiled right-hand side derived from the
  same MultibodyPlant, checked against the Diagram in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_jump.model.equilibrium import InitialState
from drake_jump.sim.diagram import build_jumper_diagram
from drake_jump.sim.simulation import (
    DEFAULT_ACCURACY,
    DEFAULT_MAX_TIME,
    Model,
    advance_to_takeoff,
    apex_height,
    configure_simulator,
)
from drake_jump.util.errors import InputError

ENGINES = ("compiled", "diagram")


@dataclass(frozen=True)
class JumpOutcome:
    """What an optimiser needs of one jump."""

    apex_height_m: float
    """Apex of the CM (m); for a jump that never took off, the CM height at the time limit."""
    takeoff_time_s: float
    """s; ``inf`` when the jump did not take off."""
    took_off: bool


class DiagramEvaluator:
    """Apex heights from the model's Drake Diagram (built once, without loggers)."""

    def __init__(
        self, model: Model, accuracy: float = DEFAULT_ACCURACY, max_time: float = DEFAULT_MAX_TIME
    ) -> None:
        self.model = model
        self.jumper = build_jumper_diagram(model.parameters, log=False)
        self.context = self.jumper.diagram.CreateDefaultContext()
        self.simulator = Simulator(self.jumper.diagram, self.context)
        configure_simulator(self.simulator, self.context, accuracy)
        self.max_time = max_time

    def __call__(
        self, switch_times, initial_state: InitialState, ramp_rate: float = math.inf
    ) -> JumpOutcome:
        took_off = advance_to_takeoff(
            self.jumper,
            self.context,
            self.simulator,
            initial_state,
            np.asarray(switch_times, float),
            ramp_rate,
            self.max_time,
        )
        plant = self.jumper.plant
        pc = plant.GetMyContextFromRoot(self.context)
        z = plant.CalcCenterOfMassPositionInWorld(pc)[2]
        vz = plant.CalcCenterOfMassTranslationalVelocityInWorld(pc)[2]
        if not took_off:
            return JumpOutcome(float(z), math.inf, False)
        return JumpOutcome(apex_height(z, vz), self.context.get_time(), True)


def make_evaluator(model: Model, engine: str = "compiled", **options):
    """An evaluator of ``model`` on the named engine (see module docstring)."""
    if engine == "diagram":
        return DiagramEvaluator(model, **options)
    if engine == "compiled":
        from drake_jump.fast.compiled import CompiledEvaluator

        return CompiledEvaluator(model, **options)
    raise InputError(f"unknown engine {engine!r}: use one of {', '.join(ENGINES)}")
