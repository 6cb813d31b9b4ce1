"""Loading a model and simulating a squat jump to take-off on the Drake Diagram.

>>> model = load_model("revised")
>>> result = simulate(model, switch_times=[0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
>>> result.summary["apex_height_m"]

One Model builds its Diagram once; every ``simulate`` call on it only rewrites the
context (posture, muscle state, controller parameters) and re-initialises the
Simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drake_jump.model import physics
from drake_jump.model.equilibrium import (
    InitialState,
    PostureStatics,
    solve_equilibrium,
    solve_standing_equilibrium,
)
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES, ModelParameters, load_parameters
from drake_jump.model.skeleton import (
    GRAVITY,
    anatomical_angles,
    positions_to_posture,
    posture_to_positions,
    total_mass,
)
from drake_jump.sim.diagram import JumperDiagram, build_jumper_diagram
from drake_jump.util.errors import InputError, NoTakeoffError
from drake_jump.util.version import __version__

N = physics.N_MUSCLES
DEFAULT_ACCURACY = 1e-4
"""Integrator and witness accuracy of the Diagram path: apex within 0.01 mm and each
MTC's work within 0.05 J of a run at 1e-6 (benchmarks/bench_simulate.py)."""
DEFAULT_MAX_TIME = 1.0
"""s: a push-off that has not left the ground by then raises NoTakeoffError."""


class Model:
    """A parameter set plus, built on first use, its Diagram, context and Simulator."""

    def __init__(self, parameters: ModelParameters, manipulations: Sequence[str] = ()) -> None:
        self.parameters = parameters
        self.manipulations = tuple(manipulations)
        self._jumper: JumperDiagram | None = None
        self._context = None
        self._simulator: Simulator | None = None
        self._equilibria: dict[tuple[float, ...], InitialState] = {}
        self._other_jumpers: dict[str, tuple[JumperDiagram, Any, Simulator]] = {}

    @property
    def name(self) -> str:
        return self.parameters.name

    @property
    def jumper(self) -> JumperDiagram:
        """The built Diagram with its named handles (built once)."""
        if self._jumper is None:
            self._jumper = build_jumper_diagram(self.parameters)
            self._context = self._jumper.diagram.CreateDefaultContext()
        return self._jumper

    @property
    def context(self):
        """The Model's root context (reused across simulations)."""
        _ = self.jumper  # builds the Diagram and its context on first use
        return self._context

    @property
    def total_mass(self) -> float:
        return total_mass(self.jumper.plant)

    def gravity_generalized_forces(self, posture_phi) -> np.ndarray:
        """Gravity's generalized force (toe, ankle, knee, hip; N m) in a posture."""
        plant = self.jumper.plant
        pc = plant.CreateDefaultContext()
        plant.SetPositions(pc, posture_to_positions(posture_phi))
        return plant.CalcGravityGeneralizedForces(pc)

    def resolve_posture(self, posture: str | Sequence[float] | None) -> tuple[str, tuple]:
        """(name, phi) of a named posture, explicit angles, or the default posture."""
        if posture is None or isinstance(posture, str):
            phi = self.parameters.posture(posture)
            return (posture or self.parameters.default_posture), phi
        phi = tuple(float(v) for v in posture)
        if len(phi) != 4 or not all(math.isfinite(v) for v in phi):
            raise InputError(f"posture: expected 4 finite segment angles (rad), got {posture!r}")
        return "explicit posture", phi

    def equilibrium(self, posture: str | Sequence[float] | None = None) -> InitialState:
        """Static-equilibrium initial state (MODEL.md section 3) in a posture (cached).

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

    def posture_statics(self, posture_phi) -> PostureStatics:
        """Gravity's generalized force, the heel's height and its Jacobian in a posture
        at rest, from the plant (the heel point of ``parameters.heel_contact``)."""
        plant = self.jumper.plant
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

    def jumper_for(self, stimulation: str = "switch_time") -> tuple[JumperDiagram, Any, Simulator]:
        """(Diagram handles, root context, Simulator) of the Diagram with the controller
        ``stimulation`` (:data:`~drake_jump.sim.diagram.STIMULATIONS`), each built once."""
        if stimulation == "switch_time":
            return self.jumper, self.context, self.simulator(DEFAULT_ACCURACY)
        if stimulation not in self._other_jumpers:
            jumper = build_jumper_diagram(self.parameters, stimulation=stimulation)
            context = jumper.diagram.CreateDefaultContext()
            simulator = Simulator(jumper.diagram, context)
            configure_simulator(simulator, context, DEFAULT_ACCURACY)
            self._other_jumpers[stimulation] = (jumper, context, simulator)
        return self._other_jumpers[stimulation]

    def simulator(self, accuracy: float) -> Simulator:
        if self._simulator is None:
            self._simulator = Simulator(self.jumper.diagram, self.context)
        configure_simulator(self._simulator, self.context, accuracy)
        return self._simulator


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


def load_model(name_or_path: str | Path = "revised") -> Model:
    """A Model from a parameter-set name (``revised``, ``original``) or a YAML path."""
    return Model(load_parameters(name_or_path))


def check_switch_times(switch_times: Any) -> np.ndarray:
    """Six finite, non-negative switch times (s) as an array, else InputError."""
    if isinstance(switch_times, (str, bytes)) or not hasattr(switch_times, "__len__"):
        raise InputError(f"switch times: expected 6 numbers (SOL..HAM), got {switch_times!r}")
    if len(switch_times) != N:
        raise InputError(f"switch times: expected 6 values (SOL..HAM), got {len(switch_times)}")
    out = np.empty(N)
    for i, v in enumerate(switch_times):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise InputError(f"switch time of {MUSCLE_NAMES[i]}: {v!r} is not a number")
        if not math.isfinite(v):
            raise InputError(f"switch time of {MUSCLE_NAMES[i]}: must be finite, got {v}")
        if v < 0:
            raise InputError(f"switch time of {MUSCLE_NAMES[i]}: must be >= 0 s, got {v}")
        out[i] = float(v)
    return out


def check_ramp_rate(ramp_rate: Any) -> float:
    """A ramp rate (1/s) > 0, ``inf`` for an instant switch, else InputError."""
    try:
        r = float(ramp_rate)
    except (TypeError, ValueError):
        raise InputError(f"ramp rate: expected a number or inf, got {ramp_rate!r}") from None
    if math.isnan(r) or r <= 0:
        raise InputError(f"ramp rate: must be > 0 (1/s) or inf, got {ramp_rate!r}")
    return r


@dataclass
class SimulationResult:
    """One simulated push-off, from t = 0 to take-off, sampled at every integrator step.

    Arrays have one row per sample; per-MTC arrays have six columns (SOL..HAM).
    """

    model: str
    time: np.ndarray
    """s, (n,)."""
    q: np.ndarray
    """Drake joint coordinates (toe, ankle, knee, hip), rad, (n, 4)."""
    v: np.ndarray
    """Joint angular velocities, rad/s, (n, 4)."""
    segment_angles: np.ndarray
    """Absolute angles phi1..phi4 of foot, shank, thigh, HAT, rad, (n, 4)."""
    segment_angular_velocities: np.ndarray
    """rad/s, (n, 4)."""
    joint_angles: np.ndarray
    """Anatomical ankle, knee, hip angles, rad (pi = extended), (n, 3)."""
    cm_position: np.ndarray
    """Whole-body CM (x, z), m, (n, 2)."""
    cm_velocity: np.ndarray
    """Whole-body CM velocity (x, z), m/s, (n, 2)."""
    ground_reaction_force: np.ndarray
    """Force of the floor on the toe (x, z), N, (n, 2); applied at the toe."""
    stim: np.ndarray
    gamma: np.ndarray
    """Free calcium, mol/l."""
    active_state: np.ndarray
    ce_length: np.ndarray
    """m."""
    ce_velocity: np.ndarray
    """m/s, positive when lengthening."""
    ce_force: np.ndarray
    """N."""
    se_force: np.ndarray
    """F_SE = MTC force, N."""
    pe_force: np.ndarray
    mtc_length: np.ndarray
    """l_OI, m."""
    mtc_work: np.ndarray
    """Cumulative MTC work, integral of F_SE d(-l_OI), J."""
    ce_work: np.ndarray
    """Cumulative CE work, integral of F_CE d(-l_CE), J."""
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray
    """J; relative to the floor (z = 0)."""
    switch_times: np.ndarray
    ramp_rate: float
    initial_state: InitialState
    total_mass: float
    parameters: dict[str, Any] = field(repr=False, default_factory=dict)
    manipulations: tuple[str, ...] = ()
    summary: dict[str, Any] = field(default_factory=dict)
    heel_force: np.ndarray | None = None
    """Force of the floor on the heel (x, z), N, (n, 2); None without heel contact."""
    heel_work: np.ndarray | None = None
    """Cumulative work of the heel contact on the body, J, (n,); None without heel contact."""

    @property
    def se_work(self) -> np.ndarray:
        """Cumulative SE work (energy returned by the tendon), J: MTC work - CE work."""
        return self.mtc_work - self.ce_work

    @property
    def total_energy(self) -> np.ndarray:
        return self.kinetic_energy + self.potential_energy

    @property
    def external_work(self) -> np.ndarray:
        """Cumulative work on the segments, J, (n,): total MTC work plus the heel
        contact's (the toe hinge does none). The change of total energy equals it."""
        work = self.mtc_work.sum(axis=1)
        return work if self.heel_work is None else work + self.heel_work

    def record(self, command: str | None = None) -> dict[str, Any]:
        """The result as a JSON-ready mapping: the summary keys at the top level, plus
        ``parameters`` (the full parameter set, so the run can be repeated) and
        ``provenance`` (package version, parameter set, manipulations, command)."""
        out = dict(self.summary)
        out["parameters"] = self.parameters
        out["provenance"] = provenance(self.model, self.manipulations, command)
        return out


def simulate(
    model: Model,
    switch_times: Sequence[float],
    initial_state: InitialState | dict | None = None,
    ramp_rate: float = math.inf,
    posture: str | Sequence[float] | None = None,
    max_time: float = DEFAULT_MAX_TIME,
    accuracy: float = DEFAULT_ACCURACY,
) -> SimulationResult:
    """Simulate a squat jump from rest to take-off on the model's Diagram.

    ``switch_times`` (6, s) switch each MTC's STIM from STIM0 to maximal, instantly or
    at ``ramp_rate`` (1/s). The start is ``initial_state`` (an InitialState or a
    mapping of its four fields) or, when None, the static equilibrium of ``posture``
    (a name of the parameter set, four segment angles, or its default posture).
    Take-off is located by a witness function on the vertical toe force.
    """
    ts = check_switch_times(switch_times)
    rate = check_ramp_rate(ramp_rate)
    if not (isinstance(max_time, (int, float)) and math.isfinite(max_time) and max_time > 0):
        raise InputError(f"max_time: must be a positive number of seconds, got {max_time!r}")
    init = _initial_state(model, initial_state, posture)
    jumper = model.jumper
    simulator = model.simulator(accuracy)
    context = model.context
    for logger in jumper.loggers.values():
        logger.FindMutableLog(context).Clear()
    if not advance_to_takeoff(jumper, context, simulator, init, ts, rate, max_time):
        raise NoTakeoffError(
            f"no take-off within {max_time} s (switch times {list(ts)}): the vertical "
            "toe force stayed positive"
        )
    return _collect(model, init, ts, rate)


def advance_to_takeoff(
    jumper: JumperDiagram, context, simulator: Simulator, init: InitialState, ts, rate, max_time
) -> bool:
    """Reset ``context`` to the start and simulate; True if the witness found take-off.

    The simulation stops exactly at every switch time and marks the MTCs switched
    there, so no integration step straddles a jump of STIM.
    """
    set_initial_context(jumper, context, init, ts, rate)
    # a fresh integrator: a run must not depend on the previous run's step size
    accuracy = simulator.get_integrator().get_target_accuracy()
    configure_simulator(simulator, context, accuracy)
    controller = jumper.controller
    controller_context = controller.GetMyMutableContextFromRoot(context)
    simulator.Initialize()
    for t_break in [*sorted(set(float(t) for t in ts if t < max_time)), max_time]:
        status = simulator.AdvanceTo(t_break)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            return True
        if t_break < max_time:
            controller.set_switched(controller_context, np.asarray(ts) <= t_break)
            simulator.Initialize()
    return False


def _initial_state(model: Model, initial_state, posture) -> InitialState:
    if initial_state is None:
        return model.equilibrium(posture)
    if isinstance(initial_state, InitialState):
        return initial_state
    return InitialState.from_mapping(dict(initial_state))


def set_initial_context(jumper: JumperDiagram, context, init: InitialState, ts, rate) -> None:
    """Write time 0, posture at rest, muscle state and control into a root context."""
    set_initial_body_state(jumper, context, init)
    jumper.controller.set_control(
        jumper.controller.GetMyMutableContextFromRoot(context), ts, rate, init.stim0
    )


def set_initial_body_state(jumper: JumperDiagram, context, init: InitialState) -> None:
    """Write time 0, the posture at rest, the muscle state and zero work integrals into a
    root context (everything but the controller's parameters)."""
    context.SetTime(0.0)
    plant = jumper.plant
    pc = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(pc, posture_to_positions(init.posture_phi))
    plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
    lopt = np.array([row[physics.LCE_OPT] for row in jumper.muscles._table])
    jumper.muscles.set_state(
        jumper.muscles.GetMyMutableContextFromRoot(context),
        init.gamma0,
        np.asarray(init.lce_rel0) * lopt,
    )
    for integ in (jumper.mtc_work, jumper.ce_work):
        integ.set_integral_value(integ.GetMyMutableContextFromRoot(context), np.zeros(N))
    if jumper.heel_work is not None:
        jumper.heel_work.set_integral_value(
            jumper.heel_work.GetMyMutableContextFromRoot(context), np.zeros(1)
        )


def _collect(
    model: Model,
    init: InitialState,
    ts,
    rate,
    jumper=None,
    context=None,
    result_type=None,
    **extra,
) -> SimulationResult:
    """The logged samples of the last run on ``jumper``/``context`` (default: the Model's
    squat-jump Diagram) as a ``result_type`` (default SimulationResult) with ``extra``
    fields."""
    if jumper is None:
        jumper, context = model.jumper, model.context
    logs = {k: lg.FindLog(context) for k, lg in jumper.loggers.items()}
    time = logs["multibody_state"].sample_times().copy()
    data = {k: log.data().T.copy() for k, log in logs.items()}
    # keep one sample per time (an event step can record the same instant twice)
    keep = np.concatenate([np.diff(time) > 0, [True]])
    time = time[keep]
    data = {k: v[keep] for k, v in data.items()}
    plant = jumper.plant
    pc = plant.CreateDefaultContext()
    nq = plant.num_positions()
    x = data["multibody_state"]
    n = len(time)
    cm_p, cm_v = np.zeros((n, 2)), np.zeros((n, 2))
    ke, pe = np.zeros(n), np.zeros(n)
    for k in range(n):
        plant.SetPositionsAndVelocities(pc, x[k])
        p = plant.CalcCenterOfMassPositionInWorld(pc)
        vcm = plant.CalcCenterOfMassTranslationalVelocityInWorld(pc)
        cm_p[k] = p[0], p[2]
        cm_v[k] = vcm[0], vcm[2]
        ke[k] = plant.CalcKineticEnergy(pc)
        pe[k] = plant.CalcPotentialEnergy(pc)
    q, v = x[:, :nq], x[:, nq:]
    if "heel_force" in data:
        extra["heel_force"] = data["heel_force"]
        extra["heel_work"] = data["heel_work"][:, 0]
    result = (result_type or SimulationResult)(
        model=model.name,
        time=time,
        q=q,
        v=v,
        segment_angles=positions_to_posture(q),
        segment_angular_velocities=np.cumsum(v, axis=1),
        joint_angles=anatomical_angles(q),
        cm_position=cm_p,
        cm_velocity=cm_v,
        ground_reaction_force=data["ground_reaction_force"],
        stim=data["stimulation"],
        gamma=data["calcium"],
        active_state=data["active_state"],
        ce_length=data["ce_length"],
        ce_velocity=data["ce_velocity"],
        ce_force=data["ce_force"],
        se_force=data["tendon_force"],
        pe_force=data["pe_force"],
        mtc_length=data["mtc_length"],
        mtc_work=data["mtc_work"],
        ce_work=data["ce_work"],
        kinetic_energy=ke,
        potential_energy=pe,
        switch_times=np.asarray(ts, float),
        ramp_rate=rate,
        initial_state=init,
        total_mass=model.total_mass,
        parameters=model.parameters.to_dict(),
        manipulations=model.manipulations,
        **extra,
    )
    result.summary = summarize(result)
    return result


def provenance(model: str, manipulations=(), command: str | None = None) -> dict[str, Any]:
    """Where a result came from: package version, parameter set, manipulations, command."""
    import sys
    import time

    return {
        "package": "drake_jump",
        "version": __version__,
        "parameter_set": model,
        "manipulations": list(manipulations),
        "command": command if command is not None else " ".join(sys.argv),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def _keyed(values) -> dict[str, float]:
    return {name: float(v) for name, v in zip(MUSCLE_NAMES, values, strict=True)}


def apex_height(z: float, vz: float) -> float:
    """Apex of the CM (m) after take-off at height ``z`` with vertical velocity ``vz``."""
    return z + max(vz, 0.0) ** 2 / (2.0 * GRAVITY)


def summarize(r: SimulationResult) -> dict[str, Any]:
    """The summary of a push-off: the keys of ``drake-jump simulate --json``."""
    mass, weight = r.total_mass, r.total_mass * GRAVITY
    z0, z1 = r.cm_position[0, 1], r.cm_position[-1, 1]
    vz1 = r.cm_velocity[-1, 1]
    e_eff = mass * GRAVITY * r.cm_position[:, 1] + 0.5 * mass * r.cm_velocity[:, 1] ** 2
    total_work = float(r.mtc_work[-1].sum())
    energy_change = float(r.total_energy[-1] - r.total_energy[0])
    external_work = total_work if r.heel_work is None else total_work + float(r.heel_work[-1])
    apex = apex_height(z1, vz1)
    vertical_grf = r.ground_reaction_force[:, 1]
    if r.heel_force is not None:
        vertical_grf = vertical_grf + r.heel_force[:, 1]  # toe + heel
    peak = float(np.max(vertical_grf))
    return {
        "model": r.model,
        "version": __version__,
        "manipulations": list(r.manipulations),
        "apex_height_m": float(apex),
        "initial_cm_height_m": float(z0),
        "rise_m": float(apex - z0),
        "takeoff_time_s": float(r.time[-1]),
        "takeoff_cm_height_m": float(z1),
        "takeoff_vertical_velocity_m_s": float(vz1),
        "takeoff_horizontal_velocity_m_s": float(r.cm_velocity[-1, 0]),
        "peak_vertical_grf_N": peak,
        "peak_vertical_grf_body_weights": peak / weight,
        "mtc_work_J": _keyed(r.mtc_work[-1]),
        "ce_work_J": _keyed(r.ce_work[-1]),
        "se_work_J": _keyed(r.mtc_work[-1] - r.ce_work[-1]),
        "total_mtc_work_J": total_work,
        "effective_energy_gain_J": float(e_eff[-1] - e_eff[0]),
        "efficacy_ratio": float((e_eff[-1] - e_eff[0]) / total_work) if total_work > 0 else 0.0,
        "energy_balance_residual_J": energy_change - external_work,
        "takeoff_joint_angles_deg": {
            j: float(np.degrees(a)) for j, a in zip(JOINT_NAMES, r.joint_angles[-1], strict=True)
        },
        "switch_times_s": _keyed(r.switch_times),
        "ramp_rate_per_s": r.ramp_rate if math.isfinite(r.ramp_rate) else "inf",
        "stim0": _keyed(r.initial_state.stim0),
        "initial_state": r.initial_state.to_dict(),
        **_heel_summary(r),
    }


def _heel_summary(r: SimulationResult) -> dict[str, Any]:
    """Summary keys of the heel contact (none without it)."""
    if r.heel_force is None:
        return {}
    loaded = np.flatnonzero(r.heel_force[:, 1] > 0.0)
    last = int(loaded[-1]) if loaded.size else None
    return {
        "heel_contact": True,
        "heel_work_J": float(r.heel_work[-1]),
        "initial_heel_force_N": float(r.heel_force[0, 1]),
        "peak_heel_force_N": float(np.max(r.heel_force[:, 1])),
        "heel_off_time_s": (
            float(r.time[last + 1]) if last is not None and last + 1 < r.time.size else None
        ),
    }
