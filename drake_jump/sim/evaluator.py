"""What an optimiser needs of one jump, from the Drake Diagram.

An *evaluator* maps (control, initial state) to a :class:`JumpOutcome` without
recording time series. Every engine has one with the same call: this module's
:class:`DiagramEvaluator` (the reference) and the compiled path's
:class:`~drake_jump.fast.evaluator.CompiledEvaluator`, checked against it in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydrake.systems.analysis import Simulator

from drake_jump.control.base import Control, StimulationKernel
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.skeleton import apex_height
from drake_jump.sim.diagram import build_jumper_diagram
from drake_jump.sim.model import DEFAULT_ACCURACY, Model, configure_simulator
from drake_jump.sim.simulation import advance, check_max_time


@dataclass(frozen=True)
class JumpOutcome:
    """What an optimiser needs of one jump."""

    apex_height_m: float
    """Apex of the CM (m); for a jump that never took off, the CM height at the time limit."""
    takeoff_time_s: float
    """s; ``inf`` when the jump did not take off."""
    took_off: bool
    lowest_cm_height_m: float = math.inf
    """m: the lowest CM height over the integrator's steps (inf when not tracked)."""
    peak_pe_force_N: float = 0.0
    """N: the largest parallel elastic force over the integrator's steps (0 when not
    tracked)."""


class DiagramEvaluator:
    """Apex heights from the model's Drake Diagram (built once per stimulation family,
    without loggers). ``max_time`` (s) defaults to each control family's; with
    ``track_lowest_cm`` a monitor records the lowest CM height and the largest PE force
    over the steps (what a depth limit checks)."""

    def __init__(
        self,
        model: Model,
        accuracy: float = DEFAULT_ACCURACY,
        max_time: float | None = None,
        track_lowest_cm: bool = False,
    ) -> None:
        self.model = model
        self.accuracy = accuracy
        self.max_time = None if max_time is None else check_max_time(max_time)
        self.track_lowest_cm = track_lowest_cm
        self._built: dict[StimulationKernel, tuple] = {}
        self._lowest = math.inf
        self._peak_pe = 0.0
        self.derivative_evaluations = 0
        """Right-hand-side evaluations of the last jump (all its segments)."""

    def _for(self, kernel: StimulationKernel):
        if kernel not in self._built:
            jumper = build_jumper_diagram(self.model.parameters, log=False, kernel=kernel)
            context = jumper.diagram.CreateDefaultContext()
            simulator = Simulator(jumper.diagram, context)
            configure_simulator(simulator, context, self.accuracy)
            if self.track_lowest_cm:
                plant, muscles = jumper.plant, jumper.muscles

                def monitor(root_context) -> None:
                    pc = plant.GetMyContextFromRoot(root_context)
                    z = float(plant.CalcCenterOfMassPositionInWorld(pc)[2])
                    self._lowest = min(self._lowest, z)
                    mc = muscles.GetMyContextFromRoot(root_context)
                    pe = muscles.largest_pe_force(mc)
                    self._peak_pe = max(self._peak_pe, pe)
            else:
                monitor = None
            self._built[kernel] = (jumper, context, simulator, monitor)
        return self._built[kernel]

    def __call__(self, control: Control, initial_state: InitialState) -> JumpOutcome:
        jumper, context, simulator, on_step = self._for(control.kernel)
        max_time = control.max_time_s if self.max_time is None else self.max_time
        self._lowest, self._peak_pe = math.inf, 0.0
        took_off, self.derivative_evaluations = advance(
            jumper, context, simulator, initial_state, control, max_time, on_step
        )
        plant = jumper.plant
        pc = plant.GetMyContextFromRoot(context)
        z = float(plant.CalcCenterOfMassPositionInWorld(pc)[2])
        vz = float(plant.CalcCenterOfMassTranslationalVelocityInWorld(pc)[2])
        if not took_off:
            return JumpOutcome(z, math.inf, False, self._lowest, self._peak_pe)
        return JumpOutcome(
            apex_height(z, vz), context.get_time(), True, self._lowest, self._peak_pe
        )
