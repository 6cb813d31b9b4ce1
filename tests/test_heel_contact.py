"""Heel contact: structure, contact law, virtual work, standing equilibrium,
standing at rest, and no change of the squat jump when it is off or idle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import drake_jump
from drake_jump.control.registry import FAMILIES
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.model import physics
from drake_jump.model.equilibrium import HEEL_PLACEMENT_TOLERANCE_M, place_heel
from drake_jump.model.params import HeelContactParameters, load_parameters, parameters_from_dict
from drake_jump.model.skeleton import GRAVITY
from drake_jump.sim.diagram import build_jumper_diagram
from drake_jump.sim.model import load_countermovement_model
from drake_jump.sim.simulation import set_initial_context, simulate_standing
from drake_jump.util.errors import EquilibriumError, ParameterError

REST_ANGLE_TOLERANCE_RAD = 1e-6
"""Standing at rest for 1 s: every joint angle within 1e-6 rad of its start, every
velocity below 1e-6 rad/s. The equilibrium is solved to 1e-6 of the balanced moments
and the heel placed to 1e-12 m, so the state is static to round-off; an error of 1 N in
the heel force (0.2 N m about the toe) would tip the body by ~1e-3 rad in that second
(see test_misplaced_heel_does_not_stay_at_rest)."""


@pytest.fixture(scope="module")
def heel_model() -> drake_jump.Model:
    return load_countermovement_model("revised")


@pytest.fixture(scope="module")
def standing(heel_model):
    return heel_model.equilibrium("standing")


def _ports(system, kind):
    n = system.num_input_ports() if kind == "in" else system.num_output_ports()
    get = system.get_input_port if kind == "in" else system.get_output_port
    return [(get(i).get_name(), get(i).size()) for i in range(n)]


# ----------------------------------------------------------------------------- structure


def test_heel_contact_is_off_by_default_and_absent_from_the_diagram(model):
    assert model.parameters.heel_contact.enabled is False
    names = {s.get_name() for s in model.jumper.diagram.GetSystems()}
    assert not names & {"heel_contact", "heel_work", "applied_generalized_force"}
    assert model.jumper.heel_contact is None and model.jumper.heel_work is None
    assert _ports(model.jumper.ground_reaction, "in") == [
        ("multibody_state", 8),
        ("generalized_acceleration", 4),
    ]


def test_heel_contact_structure(heel_model):
    jumper = heel_model.jumper
    names = {s.get_name() for s in jumper.diagram.GetSystems()}
    assert {
        "heel_contact",
        "heel_work",
        "applied_generalized_force",
    } <= names
    assert {"heel_force", "heel_work"} <= set(jumper.recorded)  # logged with the rest
    heel = jumper.heel_contact
    assert _ports(heel, "in") == [("multibody_state", 8)]
    assert _ports(heel, "out") == [
        ("generalized_force", 4),
        ("heel_force", 2),
        ("heel_power", 1),
        ("heel_height", 1),
    ]
    assert heel.CreateDefaultContext().num_continuous_states() == 0
    assert _ports(jumper.ground_reaction, "in") == [
        ("multibody_state", 8),
        ("generalized_acceleration", 4),
        ("heel_force", 2),
    ]
    # 32 states of the reference Diagram + the heel work integral
    assert heel_model.context.num_continuous_states() == 33


def test_heel_parameters_are_validated():
    with pytest.raises(ParameterError, match="stiffness"):
        HeelContactParameters(stiffness=-1.0)
    with pytest.raises(ParameterError, match="foot_flat_angle"):
        HeelContactParameters(foot_flat_angle=0.5)
    with pytest.raises(ParameterError, match="enabled"):
        HeelContactParameters(enabled=1)
    data = load_parameters("revised").to_dict()
    data["heel_contact"]["spring"] = 1.0
    with pytest.raises(ParameterError, match="my.yaml: heel_contact: unknown key 'spring'"):
        parameters_from_dict(data, source="my.yaml")
    del data["heel_contact"]["spring"]
    del data["heel_contact"]["dissipation"]
    with pytest.raises(ParameterError, match="missing key 'dissipation'"):
        parameters_from_dict(data, source="my.yaml")


def test_heel_point_lies_on_the_floor_with_the_foot_flat(heel_model):
    """The heel point of the parameters is toe_to_heel_distance behind the toe on the
    floor at phi1 = foot_flat_angle (read back through the plant)."""
    heel = heel_model.parameters.heel_contact
    plant = heel_model.jumper.plant
    pc = plant.CreateDefaultContext()
    plant.SetPositions(pc, [heel.foot_flat_angle, 0.0, 0.0, 0.0])
    x, z = heel.heel_in_foot
    p = plant.CalcPointsPositions(
        pc, plant.GetBodyByName("foot").body_frame(), np.array([x, 0.0, z]), plant.world_frame()
    )
    assert p[[0, 2], 0] == pytest.approx([-heel.toe_to_heel_distance, 0.0], abs=1e-12)


# ----------------------------------------------------------------------------- contact law


def test_heel_normal_force_law():
    k, c = 1e6, 20.0
    assert physics.heel_normal_force(1e-3, 0.0, k, c) == 0.0  # above the floor
    assert physics.heel_normal_force(0.0, -1.0, k, c) == 0.0  # touching: continuous, zero
    assert physics.heel_normal_force(-4e-4, 0.0, k, c) == pytest.approx(400.0)  # k d at rest
    # penetrating (v_z < 0) it pushes harder, leaving it pushes less ...
    assert physics.heel_normal_force(-4e-4, -0.01, k, c) == pytest.approx(400.0 * 1.2)
    assert physics.heel_normal_force(-4e-4, 0.01, k, c) == pytest.approx(400.0 * 0.8)
    # ... and never pulls, however fast the heel leaves
    assert physics.heel_normal_force(-4e-4, 1.0, k, c) == 0.0
    # continuous in the penetration
    assert physics.heel_normal_force(-1e-12, 0.0, k, c) == pytest.approx(1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_heel_generalized_force_does_virtual_work(heel_model, seed):
    """generalized_force . v == heel_power == F_z v_z (J_heel^T F), and the heel, being
    on the foot, exerts no generalized force on ankle, knee and hip."""
    rng = np.random.default_rng(seed)
    heel = heel_model.jumper.heel_contact
    context = heel.CreateDefaultContext()
    flat = heel_model.parameters.heel_contact.foot_flat_angle
    q = np.array([flat + 0.004, -1.3, 0.2, -0.1]) + rng.normal(0, 0.05, 4) * [0.02, 1, 1, 1]
    v = rng.normal(0, 0.2, 4)
    heel.GetInputPort("multibody_state").FixValue(context, np.concatenate([q, v]))
    tau = heel.GetOutputPort("generalized_force").Eval(context)
    force = heel.GetOutputPort("heel_force").Eval(context)
    power = heel.GetOutputPort("heel_power").Eval(context)[0]
    height = heel.GetOutputPort("heel_height").Eval(context)[0]
    assert height < 0.0 and force[1] > 0.0  # the check is not vacuous
    assert force[0] == 0.0  # frictionless
    assert tau @ v == pytest.approx(power, rel=1e-12, abs=1e-12)
    assert np.all(tau[1:] == 0.0)
    # d height / d q_toe by central differences equals the Jacobian row used
    ev = heel.evaluate(context)
    eps = 1e-7
    heights = []
    for sign in (1, -1):
        c2 = heel.CreateDefaultContext()
        heel.GetInputPort("multibody_state").FixValue(
            c2, np.concatenate([q + sign * eps * np.eye(4)[0], v])
        )
        heights.append(heel.GetOutputPort("heel_height").Eval(c2)[0])
    assert ev.jacobian_z[0] == pytest.approx((heights[0] - heights[1]) / (2 * eps), rel=1e-6)


# ----------------------------------------------------------------------------- standing


def test_standing_equilibrium_balances_toe_and_heel(heel_model, standing):
    """The heel force balances the toe coordinate, toe + heel carry the weight, the
    heel sinks by F/k, and the shank/thigh/HAT orientations are those asked for."""
    requested = heel_model.parameters.posture("standing")
    assert standing.posture_phi[1:] == requested[1:]
    assert abs(standing.posture_phi[0] - requested[0]) < 0.01  # turned, not replaced
    statics = heel_model.posture_statics(standing.posture_phi)
    weight = heel_model.total_mass * GRAVITY
    assert 0.2 * weight < standing.heel_force < 0.8 * weight  # CM between heel and toe
    toe_balance = statics.generalized_gravity[0] + statics.heel_jacobian[0] * standing.heel_force
    assert abs(toe_balance) < 1e-9
    assert statics.heel_height == pytest.approx(
        -standing.heel_force / heel_model.parameters.heel_contact.stiffness, abs=1e-12
    )
    # every state derivative of the Diagram vanishes at the start
    jumper, context = heel_model.jumper, heel_model.context.Clone()
    set_initial_context(jumper, context, standing, SwitchTimeControl.create([5.0] * 6))
    xdot = jumper.diagram.EvalTimeDerivatives(context).get_vector().CopyToVector()
    assert np.abs(xdot[:4]).max() == 0.0
    assert np.abs(xdot[4:8]).max() < 1e-6  # rad/s^2
    force = jumper.ground_reaction.GetOutputPort("ground_reaction_force").Eval(
        jumper.ground_reaction.GetMyContextFromRoot(context)
    )
    assert force[1] + standing.heel_force == pytest.approx(weight, rel=1e-6)


def test_standing_model_stays_at_rest_for_a_second(heel_model, standing):
    """Acceptance: all STIM at the equilibrium levels, 1 s of simulated time,
    at rest to REST_ANGLE_TOLERANCE_RAD; no work is done."""
    result = simulate_standing(heel_model, 1.0, "standing")
    assert result.time[-1] == pytest.approx(1.0)
    assert not result.took_off
    assert np.abs(result.q - result.q[0]).max() < REST_ANGLE_TOLERANCE_RAD
    assert np.abs(result.v).max() < REST_ANGLE_TOLERANCE_RAD
    np.testing.assert_allclose(result.stim, np.tile(standing.stim0, (len(result.time), 1)))
    assert result.heel_force[:, 1].min() > 0.2 * heel_model.total_mass * GRAVITY
    assert np.abs(result.mtc_work[-1]).max() < 1e-3 and abs(result.heel_work[-1]) < 1e-3


def test_misplaced_heel_does_not_stay_at_rest(heel_model, standing):
    """The rest test can fail: the same muscle state with the foot exactly flat (the
    heel touching but not sunk, so bearing no weight) tips the body back onto the heel."""
    flat = dataclasses.replace(
        standing,
        posture_phi=(heel_model.parameters.heel_contact.foot_flat_angle, *standing.posture_phi[1:]),
    )
    result = simulate_standing(heel_model, 0.2, initial_state=flat)
    assert np.abs(result.q - result.q[0]).max() > 100 * REST_ANGLE_TOLERANCE_RAD


def test_postures_that_cannot_stand_are_errors(heel_model):
    standing = heel_model.parameters.posture("standing")
    sunk = (standing[0] + 0.05, *standing[1:])  # heel 10 mm below the floor
    with pytest.raises(EquilibriumError, match="heel is .* mm below the floor"):
        heel_model.equilibrium(sunk)
    leaning = (standing[0], 1.2, 1.35, 1.2)  # body far forward: CM in front of the toe
    with pytest.raises(EquilibriumError, match="CM is in front of the toe"):
        heel_model.equilibrium(leaning)
    behind = (standing[0], 1.9, 1.75, 1.9)  # body leaning back: CM behind the heel
    with pytest.raises(EquilibriumError, match="CM is behind the heel"):
        heel_model.equilibrium(behind)


def test_place_heel_leaves_a_lifted_heel_alone(heel_model):
    squat = heel_model.parameters.posture("squat")
    assert heel_model.posture_statics(squat).heel_height > HEEL_PLACEMENT_TOLERANCE_M
    phi, force = place_heel(squat, heel_model.parameters.heel_contact, heel_model.posture_statics)
    assert phi == squat and force == 0.0


# ----------------------------------------------------------------------------- squat jumps


def test_squat_equilibrium_is_unchanged_with_heel_contact_on(model, heel_model):
    assert heel_model.equilibrium("squat") == model.equilibrium("squat")
    assert heel_model.equilibrium("squat").heel_force == 0.0


def test_squat_jump_with_an_idle_heel_contact_is_the_reference_jump(
    model, heel_model, run_a_switch_times
):
    """In the squat posture the heel is 35 mm above the floor and stays up: with the
    contact on, the push-off is the same jump (its heel force is zero throughout)."""
    off = drake_jump.simulate(model, run_a_switch_times)
    on = drake_jump.simulate(heel_model, run_a_switch_times)
    assert np.all(on.heel_force == 0.0) and np.all(on.heel_work == 0.0)
    for key in ("apex_height_m", "takeoff_time_s", "total_mtc_work_J"):
        assert on.summary[key] == pytest.approx(off.summary[key], rel=1e-9, abs=1e-9), key
    assert on.summary["heel_work_J"] == 0.0 and on.summary["heel_off_time_s"] is None
    assert "heel_work_J" not in off.summary  # the reference summary is unchanged


def test_heel_contact_builds_with_either_controller():
    params = load_parameters("revised").with_heel_contact()
    for family in FAMILIES.values():
        jumper = build_jumper_diagram(params, log=False, kernel=family.kernel)
        assert jumper.heel_contact is not None and jumper.loggers == {}
