"""Simulating a jump to take-off on the Drake Diagram, and its recorded result.

>>> model = load_model("revised")
>>> result = simulate(model, SwitchTimeControl.create([0.111, 0.109, 0.098, 0.101, 0.096, 0.088]))
>>> result = simulate(model, switch_times=[0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
>>> result.summary["apex_height_m"]

One Model builds its Diagram once per stimulation family; every ``simulate`` call on it
only rewrites the context (posture, muscle state, controller parameters) and
re-initialises the Simulator. The control may be of any family (:mod:`drake_jump.control`):
the simulation stops exactly at each of its breakpoints and starts the controller's next
segment there, so no step straddles a jump or kink of STIM.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_jump.control.base import Control
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.model import physics
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.skeleton import anatomical_angles, positions_to_posture, posture_to_positions
from drake_jump.sim.diagram import JumperDiagram
from drake_jump.sim.model import DEFAULT_ACCURACY, Model, configure_simulator
from drake_jump.sim.result import SimulationResult
from drake_jump.sim.summary import summarize
from drake_jump.util.errors import InputError, NoTakeoffError, WorkLimitError

N = physics.N_MUSCLES
DEFAULT_MAX_TIME = SwitchTimeControl.max_time_s
"""s: a squat push-off that has not left the ground by then raises NoTakeoffError."""
MAX_DERIVATIVE_EVALUATIONS = 50_000
"""The most right-hand-side evaluations one jump may take on the Diagram, over all its
segments (about 15 s here): the reference squat jump takes 1287, one with 2000 1/s
activation 1965; more means a model too stiff for the explicit integrator (1e9 1/s
activation would take ~1e9 evaluations, days), answered with WorkLimitError instead."""


def as_control(control: Any, ramp_rate: float = math.inf) -> Control:
    """A Control, or six switch times (with ``ramp_rate``) as a SwitchTimeControl."""
    if isinstance(control, Control):
        if ramp_rate != math.inf:
            raise InputError("ramp rate: give it to the control, not beside it")
        return control
    return SwitchTimeControl.create(control, ramp_rate)


def check_max_time(max_time: Any) -> float:
    if not (
        isinstance(max_time, (int, float))
        and not isinstance(max_time, bool)
        and math.isfinite(max_time)
        and max_time > 0
    ):
        raise InputError(f"max_time: must be a positive number of seconds, got {max_time!r}")
    return float(max_time)


def simulate(
    model: Model,
    control: Control | Sequence[float] | None = None,
    initial_state: InitialState | dict | None = None,
    ramp_rate: float = math.inf,
    posture: str | Sequence[float] | None = None,
    max_time: float | None = None,
    accuracy: float = DEFAULT_ACCURACY,
    *,
    switch_times: Sequence[float] | None = None,
) -> SimulationResult:
    """Simulate a jump from rest to take-off on the model's Diagram.

    ``control`` is a :class:`~drake_jump.control.base.Control` of any family, or six
    switch times (s, SOL..HAM; also as ``switch_times=``) that switch each MTC's STIM
    from STIM0 to maximal, instantly or at ``ramp_rate`` (1/s). The start is
    ``initial_state`` (an InitialState or a mapping of its four fields) or, when None,
    the static equilibrium of ``posture`` (a name of the parameter set, four segment
    angles, or the family's start posture: ``standing`` for countermovement jumps, else
    the set's default). Take-off is located by a witness function on the vertical
    ground force; ``max_time`` defaults to the family's. Raises NoTakeoffError when the
    jump has not left the floor by then.
    """
    if switch_times is not None:
        if control is not None:
            raise InputError("give either a control or switch_times, not both")
        control = switch_times
    if control is None:
        raise InputError("simulate: a control (or switch_times) is required")
    control = as_control(control, ramp_rate)
    init = model.initial_state(initial_state, posture, control)
    max_time = check_max_time(control.max_time_s if max_time is None else max_time)
    result = _run(model, control, init, max_time, accuracy)
    if not result.took_off:
        raise NoTakeoffError(
            f"no take-off within {max_time} s ({control.describe()}): the vertical "
            "ground force stayed positive"
        )
    return result


def simulate_standing(
    model: Model,
    duration: float = 1.0,
    posture: str | Sequence[float] | None = None,
    accuracy: float = DEFAULT_ACCURACY,
    initial_state: InitialState | dict | None = None,
) -> SimulationResult:
    """Stand for ``duration`` s with STIM at the initial levels throughout (every switch
    after the end): the test of a standing equilibrium. The start is ``initial_state``
    or the equilibrium of ``posture`` (default: the set's ``standing`` posture, else its
    default posture)."""
    duration = check_max_time(duration)
    later = SwitchTimeControl.create([2.0 * duration + 1.0] * N)
    if posture is None and "standing" in model.parameters.postures:
        posture = "standing"
    init = model.initial_state(initial_state, posture, later)
    return _run(model, later, init, duration, accuracy)


def _run(model: Model, control: Control, init: InitialState, max_time, accuracy):
    jumper, context, simulator = model.jumper_for(control)
    configure_simulator(simulator, context, accuracy)
    for logger in jumper.loggers.values():
        logger.FindMutableLog(context).Clear()
    run = advance(jumper, context, simulator, init, control, max_time)
    result = collect(model, init, control, jumper, context, run.took_off)
    result.derivative_evaluations = run.derivative_evaluations
    return result


class Advanced(NamedTuple):
    """What :func:`advance` reports of a run."""

    took_off: bool
    """True if the witness found take-off."""
    derivative_evaluations: int
    """Right-hand-side evaluations of the whole run (all segments)."""


def advance(
    jumper: JumperDiagram,
    context,
    simulator: Simulator,
    init: InitialState,
    control: Control,
    max_time: float,
    on_step: Callable[[Any], None] | None = None,
) -> Advanced:
    """Reset ``context`` to the start and simulate; whether the witness found take-off,
    and the derivative evaluations it took.

    The simulation stops exactly at every breakpoint of the control and starts the
    controller's segment there, so no integration step straddles a jump or kink of STIM.
    The Simulator is initialised again there (which records the new level in the
    loggers); that keeps the integrator's step size but resets its statistics, so the
    evaluations are summed over the segments. A monitor, called after every step (and
    calling ``on_step(root_context)`` when given), stops the run with WorkLimitError
    once it has taken :data:`MAX_DERIVATIVE_EVALUATIONS`.
    """
    set_initial_context(jumper, context, init, control)
    # a fresh integrator: a run must not depend on the previous run's step size
    accuracy = simulator.get_integrator().get_target_accuracy()
    configure_simulator(simulator, context, accuracy)
    controller = jumper.controller
    controller_context = controller.GetMyMutableContextFromRoot(context)
    integrator = simulator.get_integrator()
    done = [0]  # evaluations of the finished segments
    limit = MAX_DERIVATIVE_EVALUATIONS

    def monitor(root_context):
        if on_step is not None:
            on_step(root_context)
        if done[0] + integrator.get_num_derivative_evaluations() > limit:
            return EventStatus.Failed(jumper.diagram, "work limit")
        return EventStatus.DidNothing()

    simulator.set_monitor(monitor)
    simulator.Initialize()
    breaks = [float(t) for t in control.breakpoints(init.stim0) if 0.0 < t < max_time]
    evaluations = 0
    for t_break in [*breaks, max_time]:
        try:
            status = simulator.AdvanceTo(t_break)
        except RuntimeError:
            if done[0] + integrator.get_num_derivative_evaluations() <= limit:
                raise
            raise WorkLimitError(
                f"the simulation took more than {limit} right-hand-side evaluations by "
                f"t = {context.get_time():.4g} s of the jump (the reference takes about "
                "1300): the model is too stiff for the integrator; check its parameters"
            ) from None
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            return Advanced(True, evaluations + integrator.get_num_derivative_evaluations())
        if t_break < max_time:
            evaluations += integrator.get_num_derivative_evaluations()
            done[0] = evaluations
            controller.start_segment(controller_context, t_break)
            simulator.Initialize()
    return Advanced(False, evaluations + integrator.get_num_derivative_evaluations())


def set_initial_context(jumper: JumperDiagram, context, init: InitialState, control) -> None:
    """Write time 0, posture at rest, muscle state and control into a root context."""
    set_initial_body_state(jumper, context, init)
    jumper.controller.set_control(
        jumper.controller.GetMyMutableContextFromRoot(context), control, init.stim0
    )


def set_initial_body_state(jumper: JumperDiagram, context, init: InitialState) -> None:
    """Write time 0, the posture at rest, the muscle state with zero work and a zero
    heel work integral into a root context (everything but the controller's
    parameters)."""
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
    if jumper.heel_work is not None:
        jumper.heel_work.set_integral_value(
            jumper.heel_work.GetMyMutableContextFromRoot(context), np.zeros(1)
        )


def collect(
    model: Model, init: InitialState, control: Control, jumper, context, took_off: bool
) -> SimulationResult:
    """The logged samples of the last run on ``jumper``/``context`` as a result."""
    extra: dict[str, Any] = {}
    log = jumper.loggers["recorded"].FindLog(context)
    time = log.sample_times().copy()
    # keep one sample per time (an event step can record the same instant twice)
    keep = np.concatenate([np.diff(time) > 0, [True]])
    time = time[keep]
    samples = log.data().T[keep]
    data = {k: samples[:, rows].copy() for k, rows in jumper.recorded.items()}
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
    result = SimulationResult(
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
        control=control,
        took_off=took_off,
        initial_state=init,
        total_mass=model.total_mass,
        parameters=model.parameters.to_dict(),
        manipulations=model.manipulations,
        **extra,
    )
    result.summary = summarize(result)
    return result
