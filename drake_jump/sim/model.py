"""A Model: a parameter set with its Diagram, built once, and its equilibria.

>>> model = load_model("revised")
>>> model.equilibrium("squat")          # the static initial state (docs/model.md section 3)
>>> model.with_heel_contact()           # the same set standing on toe and heel
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drake_jump.control.base import Control, StimulationKernel
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.model.equilibrium import (
    InitialState,
    PostureStatics,
    solve_equilibrium,
    solve_standing_equilibrium,
)
from drake_jump.model.manipulations import AppliedManipulations
from drake_jump.model.params import ModelParameters, load_parameters
from drake_jump.model.skeleton import GRAVITY, posture_to_positions, total_mass
from drake_jump.sim.diagram import JumperDiagram, build_jumper_diagram
from drake_jump.util.errors import EquilibriumError, InputError

DEFAULT_ACCURACY = 1e-4
"""Integrator and witness accuracy of the Diagram path: apex within 0.01 mm and each
MTC's work within 0.05 J of a run at 1e-6 (benchmarks/bench_simulate.py)."""


def configure_simulator(simulator: Simulator, context, accuracy: float) -> None:
    """RK3 with error control at ``accuracy`` for states and witness (a new integrator).

    RK3 was the fastest of Drake's integrators for this mildly stiff system; explicit
    steps are stability-limited near 1.2 ms, so the maximum step only guards the start.
    """
    if not (isinstance(accuracy, float | int) and 0 < accuracy < 1):
        raise InputError(f"accuracy: must lie in (0, 1), got {accuracy!r}")
    config = SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=float(accuracy), max_step_size=0.01
    )
    ApplySimulatorConfig(config, simulator)
    context.SetAccuracy(float(accuracy))


class Model:
    """A parameter set plus, built on first use, its Diagrams (one per stimulation
    family, each with its context and Simulator) and its equilibria."""

    def __init__(self, parameters: ModelParameters, manipulations: Sequence[str] = ()) -> None:
        self.parameters = parameters
        self.manipulations = tuple(manipulations)
        self._equilibria: dict[tuple[float, ...], InitialState] = {}
        self._jumpers: dict[StimulationKernel, tuple[JumperDiagram, Any, Simulator]] = {}

    @property
    def name(self) -> str:
        return self.parameters.name

    def with_heel_contact(self, enabled: bool = True) -> Model:
        """The model of the same parameter set with the heel contact on (or off)."""
        if self.parameters.heel_contact.enabled == enabled:
            return self
        return Model(self.parameters.with_heel_contact(enabled), self.manipulations)

    def for_control(self, control: Control | type[Control]) -> Model:
        """The model a jump of ``control``'s family starts from: with the heel contact on
        for a family whose jumps start flat-footed (countermovement), else this model."""
        return self.with_heel_contact() if control.heel_contact else self

    def jumper_for(self, control: Control | type[Control]) -> tuple[JumperDiagram, Any, Simulator]:
        """(Diagram handles, root context, Simulator) of the logging Diagram whose
        controller computes ``control``'s family, each built once."""
        kernel = control.kernel
        if kernel not in self._jumpers:
            jumper = build_jumper_diagram(self.parameters, kernel=kernel)
            context = jumper.diagram.CreateDefaultContext()
            simulator = Simulator(jumper.diagram, context)
            configure_simulator(simulator, context, DEFAULT_ACCURACY)
            self._jumpers[kernel] = (jumper, context, simulator)
        return self._jumpers[kernel]

    @property
    def jumper(self) -> JumperDiagram:
        """The built Diagram of squat jumps (switch-time controller) with its handles."""
        return self.jumper_for(SwitchTimeControl)[0]

    @property
    def context(self):
        """The root context of :attr:`jumper` (reused across simulations)."""
        return self.jumper_for(SwitchTimeControl)[1]

    @property
    def plant(self):
        """The MultibodyPlant built from the SDF (the same in every Diagram of the model)."""
        return self.jumper.plant

    @property
    def total_mass(self) -> float:
        return total_mass(self.plant)

    def gravity_generalized_forces(self, posture_phi) -> np.ndarray:
        """Gravity's generalized force (toe, ankle, knee, hip; N m) in a posture."""
        plant = self.plant
        pc = plant.CreateDefaultContext()
        plant.SetPositions(pc, posture_to_positions(posture_phi))
        return plant.CalcGravityGeneralizedForces(pc)

    def cm_height(self, posture_phi) -> float:
        """CM height (m) in a posture (absolute segment angles, rad)."""
        plant = self.plant
        pc = plant.CreateDefaultContext()
        plant.SetPositions(pc, posture_to_positions(posture_phi))
        return float(plant.CalcCenterOfMassPositionInWorld(pc)[2])

    def resolve_posture(self, posture: str | Sequence[float] | None) -> tuple[str, tuple]:
        """(name, phi) of a named posture, explicit angles, or the default posture."""
        if posture is None or isinstance(posture, str):
            phi = self.parameters.posture(posture)
            return (posture or self.parameters.default_posture), phi
        phi = tuple(float(v) for v in posture)
        if len(phi) != 4 or not all(math.isfinite(v) for v in phi):
            raise InputError(f"posture: expected 4 finite segment angles (rad), got {posture!r}")
        return "explicit posture", phi

    def start_posture(self, control: Control | type[Control]) -> str | None:
        """The posture a jump of ``control``'s family starts from by default: the
        family's (when the set has it), else None (the set's default posture)."""
        name = control.default_posture
        return name if name in self.parameters.postures else None

    def equilibrium(self, posture: str | Sequence[float] | None = None) -> InitialState:
        """Static-equilibrium initial state (docs/model.md section 3) in a posture (cached).

        With the heel contact on, a posture whose heel is on the floor stands on toe and
        heel (:func:`~drake_jump.model.equilibrium.solve_standing_equilibrium`: its foot angle
        is set so the heel carries its share of the weight)."""
        name, phi = self.resolve_posture(posture)
        if phi not in self._equilibria:
            if self.parameters.heel_contact.enabled:
                self._equilibria[phi] = solve_standing_equilibrium(
                    self.parameters, phi, self.posture_statics, name
                )
            else:
                self._equilibria[phi] = solve_equilibrium(
                    self.parameters, phi, self.gravity_generalized_forces(phi), name
                )
        return self._equilibria[phi]

    def initial_state(
        self,
        initial_state: InitialState | dict | None = None,
        posture: str | Sequence[float] | None = None,
        control: Control | type[Control] = SwitchTimeControl,
    ) -> InitialState:
        """``initial_state`` (an InitialState or a mapping of its fields) or, when None,
        the equilibrium of ``posture`` (default: the family's start posture)."""
        if initial_state is None:
            if posture is None:
                posture = self.start_posture(control)
            return self.equilibrium(posture)
        if isinstance(initial_state, InitialState):
            return initial_state
        return InitialState.from_mapping(dict(initial_state))

    def posture_statics(self, posture_phi) -> PostureStatics:
        """Gravity's generalized force, the heel's height and its Jacobian in a posture
        at rest, from the plant (the heel point of ``parameters.heel_contact``)."""
        plant = self.plant
        pc = plant.CreateDefaultContext()
        plant.SetPositions(pc, posture_to_positions(posture_phi))
        x, z = self.parameters.heel_contact.heel_in_foot
        point = np.array([x, 0.0, z])
        foot, world = plant.GetBodyByName("foot").body_frame(), plant.world_frame()
        p = plant.CalcPointsPositions(pc, foot, point, world)
        jac = plant.CalcJacobianTranslationalVelocity(
            pc, JacobianWrtVariable.kV, foot, point, world, world
        )
        return PostureStatics(
            generalized_gravity=plant.CalcGravityGeneralizedForces(pc),
            heel_height=float(p[2, 0]),
            heel_jacobian=jac[2].copy(),
            weight=self.total_mass * GRAVITY,
        )

    def simulator(self, accuracy: float) -> Simulator:
        """The Simulator of :attr:`jumper`, configured at ``accuracy``."""
        _, context, simulator = self.jumper_for(SwitchTimeControl)
        configure_simulator(simulator, context, accuracy)
        return simulator


def load_model(name_or_path: str | Path = "revised") -> Model:
    """A Model from a parameter-set name (``revised``, ``original``) or a YAML path."""
    return Model(load_parameters(name_or_path))


def load_countermovement_model(
    name_or_path: str | Path | ModelParameters = "revised", manipulations: Sequence[str] = ()
) -> Model:
    """A Model of a parameter set with the heel contact on (countermovement jumps start
    flat-footed)."""
    if not isinstance(name_or_path, ModelParameters):
        name_or_path = load_parameters(name_or_path)
    return Model(name_or_path.with_heel_contact(True), manipulations)


def manipulated_model(applied: AppliedManipulations, check_equilibrium: bool = False) -> Model:
    """The Model of an :func:`~drake_jump.model.manipulations.apply_manipulations`
    result, recording its manipulations.

    With ``check_equilibrium`` the static equilibrium of the start posture is solved
    (and cached in the Model); EquilibriumError if there is none.
    """
    model = Model(applied.parameters, manipulations=applied.manipulations)
    if check_equilibrium:
        try:
            model.equilibrium(applied.settings.posture_name)
        except EquilibriumError as err:
            label = ", ".join(applied.manipulations) or "no manipulation"
            raise EquilibriumError(f"[{label}] {err}") from None
    return model
