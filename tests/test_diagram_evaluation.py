"""How the Diagram evaluates itself: the cache entries its ports and derivatives share,
the take-off witness against the plant's own reaction force, and the count of
derivative evaluations over the segments of a jump."""

from __future__ import annotations

import numpy as np
import pytest

import drake_jump
from drake_jump.sim import systems
from drake_jump.sim.diagram import build_jumper_diagram
from drake_jump.sim.evaluator import DiagramEvaluator
from drake_jump.sim.simulation import set_initial_context

RUN_A = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]

FORCE_N = 1e-6
"""N: the witness M (a_CM + g) and the plant's reaction force at the toe hinge are two
computations of one force (articulated-body dynamics and CM kinematics, against the
plant's recursive reaction forces): round-off on forces of up to ~3000 N is ~1e-10 N."""


def _counting(monkeypatch, cls, name):
    """Count the calls of ``cls.name`` made by systems built after this (the cache
    entries bind the method when the system is built)."""
    calls = []
    original = getattr(cls, name)

    def counted(self, context, value):
        calls.append(1)
        return original(self, context, value)

    monkeypatch.setattr(cls, name, counted)
    return calls


def _started(jumper):
    context = jumper.diagram.CreateDefaultContext()
    model = drake_jump.load_model("revised")
    control = drake_jump.SwitchTimeControl.create(RUN_A)
    set_initial_context(jumper, context, model.equilibrium(), control)
    context.SetTime(0.2)  # every MTC switched on
    plant = jumper.plant  # and moving: extending ankle, knee and hip
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(context), [0.0, -2.0, 3.0, -2.0])
    return context


def test_ports_and_derivatives_share_one_muscle_evaluation_per_context(monkeypatch):
    calls = _counting(monkeypatch, systems.MuscleTendonSystem, "_calc")
    params = drake_jump.load_model("revised").parameters
    jumper = build_jumper_diagram(params, log=False)
    context = _started(jumper)
    muscles = jumper.muscles
    mc = muscles.GetMyContextFromRoot(context)
    jumper.diagram.EvalTimeDerivatives(context)
    assert len(calls) == 1
    for port in ("generalized_force", "tendon_force", "mtc_power", "ce_power", "ce_velocity"):
        muscles.GetOutputPort(port).Eval(mc)
    jumper.ground_reaction.vertical_force(jumper.ground_reaction.GetMyContextFromRoot(context))
    assert len(calls) == 1
    # the work integrals (the last 12 muscle states) have the power ports as derivatives
    xdot = muscles.EvalTimeDerivatives(mc).get_vector().CopyToVector()
    power = muscles.GetOutputPort("mtc_power").Eval(mc)
    assert np.abs(power).max() > 10.0  # W: the check is not vacuous
    assert np.array_equal(xdot[12:18], power)
    assert np.array_equal(xdot[18:24], muscles.GetOutputPort("ce_power").Eval(mc))
    assert len(calls) == 1
    # a new state is a new evaluation
    x = context.get_continuous_state_vector().CopyToVector()
    x[0] += 1e-3
    context.SetContinuousState(x)
    muscles.GetOutputPort("generalized_force").Eval(mc)
    jumper.diagram.EvalTimeDerivatives(context)
    assert len(calls) == 2


def test_the_witness_and_the_output_share_one_force_per_context(monkeypatch):
    calls = _counting(monkeypatch, systems.GroundReaction, "_calc_total")
    params = drake_jump.load_model("revised").parameters
    jumper = build_jumper_diagram(params, log=False)
    context = _started(jumper)
    ground = jumper.ground_reaction
    gc = ground.GetMyContextFromRoot(context)
    w = ground.vertical_force(gc)
    assert ground.vertical_force(gc) == w
    force = ground.GetOutputPort("ground_reaction_force").Eval(gc)
    assert force[1] == w and w > 100.0
    assert len(calls) == 1
    x = context.get_continuous_state_vector().CopyToVector()
    x[4] += 0.1  # a toe velocity
    context.SetContinuousState(x)
    assert ground.vertical_force(gc) != w
    assert len(calls) == 2


def _reaction_on_toe(plant, pc) -> np.ndarray:
    """The plant's reaction force of its toe hinge on the foot, in world (x, z), N."""
    joint = plant.GetJointByName("toe")
    forces = plant.get_reaction_forces_output_port().Eval(pc)
    f_jc = forces[int(joint.index())].translational()
    r_wjc = plant.CalcRelativeTransform(pc, plant.world_frame(), joint.frame_on_child()).rotation()
    f = r_wjc.matrix() @ f_jc
    return np.array([f[0], f[2]])


@pytest.mark.parametrize("heel", [False, True])
def test_the_witness_is_the_reaction_force_of_the_plant(heel):
    """Along run A (and the same jump standing on toe and heel) the witness, M (a_CM + g)
    minus nothing, equals the plant's reaction force at the toe hinge plus the heel's
    force, up to the take-off where both reach zero: the witness locates the take-off
    the reaction force defines."""
    model = drake_jump.load_model("revised").with_heel_contact(heel)
    result = drake_jump.simulate(model, RUN_A)
    jumper, context, _ = model.jumper_for(drake_jump.SwitchTimeControl)
    plant, ground = jumper.plant, jumper.ground_reaction
    pc, gc = plant.GetMyContextFromRoot(context), ground.GetMyContextFromRoot(context)
    n = len(result.time)
    checked = []
    for k in [*range(0, n, max(1, n // 12)), n - 2, n - 1]:
        set_initial_context(jumper, context, result.initial_state, result.control)
        context.SetTime(result.time[k])
        jumper.controller.start_segment(
            jumper.controller.GetMyMutableContextFromRoot(context), result.time[k]
        )
        plant.SetPositionsAndVelocities(
            plant.GetMyMutableContextFromRoot(context), np.concatenate([result.q[k], result.v[k]])
        )
        jumper.muscles.set_state(
            jumper.muscles.GetMyMutableContextFromRoot(context),
            result.gamma[k],
            result.ce_length[k],
        )
        toe = _reaction_on_toe(plant, pc)
        total = toe.copy()
        if heel:
            total += jumper.heel_contact.GetOutputPort("heel_force").Eval(
                jumper.heel_contact.GetMyContextFromRoot(context)
            )
        assert ground.vertical_force(gc) == pytest.approx(total[1], abs=FORCE_N), k
        toe_output = ground.GetOutputPort("ground_reaction_force").Eval(gc)
        np.testing.assert_allclose(toe_output, toe, rtol=0, atol=FORCE_N)
        checked.append(total[1])
    assert max(checked) > 1000.0 and abs(checked[-1]) < 1.0  # push-off to take-off


def test_derivative_evaluations_are_counted_over_every_segment():
    model = drake_jump.load_model("revised")
    control = drake_jump.SwitchTimeControl.create(RUN_A)
    evaluator = DiagramEvaluator(model)
    outcome = evaluator(control, model.equilibrium())
    simulator = evaluator._for(control.kernel)[2]
    last_segment = simulator.get_integrator().get_num_derivative_evaluations()
    result = drake_jump.simulate(model, control)
    assert outcome.apex_height_m == result.summary["apex_height_m"]
    assert evaluator.derivative_evaluations == result.derivative_evaluations
    # six switches: the last segment (from the last switch to take-off) is a part
    assert 0 < last_segment < evaluator.derivative_evaluations


@pytest.mark.parametrize("heel", [False, True])
def test_every_python_system_defines_its_derivatives(heel):
    """The Diagram calls DoCalcTimeDerivatives on every subsystem at every derivative
    evaluation; a Python system that does not define it costs a C++ exception there
    (pydrake's override lookup raises and catches one), so each defines it."""
    params = drake_jump.load_model("revised").with_heel_contact(heel).parameters
    jumper = build_jumper_diagram(params)
    python_systems = [
        s for s in jumper.diagram.GetSystems() if type(s).__module__.startswith("drake_jump")
    ]
    assert len(python_systems) == (4 if heel else 3)
    for system in python_systems:
        defined = [k for k in type(system).__mro__ if "DoCalcTimeDerivatives" in vars(k)]
        assert defined and defined[0].__module__.startswith("drake_jump"), type(system)
