"""Physical invariants: static equilibrium, virtual work, energy balance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.sim.simulation import set_initial_context


def se_force_law():
    """The package's SE force law ``se_force(l_se, slack, k_se)`` (N): the one internal
    module this file adds to those it imported before."""
    from drake_jump.model.physics import se_force

    return se_force


def test_equilibrium_state_is_static(model):
    """At the equilibrium initial state all muscle-state derivatives vanish and the
    joint accelerations are ~0. Tolerance 0.03 rad/s^2: the residue of the posture's
    four-decimal angles (the CM is 1e-5 m off the toe; docs/model.md gives 0.02 rad/s^2)."""
    init = model.equilibrium("squat")
    jumper, context = model.jumper, model.context.Clone()
    set_initial_context(jumper, context, init, SwitchTimeControl.create([0.1] * 6))
    derivatives = jumper.diagram.EvalTimeDerivatives(context)
    muscles = jumper.muscles.GetMyContextFromRoot(context)
    xdot = derivatives.get_vector().CopyToVector()
    plant_part = xdot[:8]
    assert np.abs(plant_part[:4]).max() == 0.0  # at rest
    assert np.abs(plant_part[4:]).max() < 0.03
    muscle_part = jumper.muscles.EvalTimeDerivatives(muscles).CopyToVector()
    # relative calcium and relative CE length rates (1/s): zero up to round-off
    assert np.abs(muscle_part).max() < 1e-10
    assert jumper.muscles.GetOutputPort("ce_velocity").Eval(muscles) == pytest.approx(
        np.zeros(6), abs=1e-12
    )


# ------------------------------------------------------------------ virtual work
# The muscles' generalized force is -sum F_SE dl_OI/dq (docs/model.md): checked against
# derivatives of the MTC lengths taken here by finite differences of the system's
# ``mtc_length`` output, not against the kernel's own gradient or its own power output.

FD_STEP_RAD = 1e-6
"""Central differences of l_OI, which is quadratic in the joint angles: exact up to
round-off, ~1e-16 m / 1e-6 rad = 1e-10 m/rad."""
MOMENT_ARM_TOLERANCE_M = 1e-8
"""m, of moment arms of up to ~0.06 m: 100 times the round-off of the differences."""


def _muscle_context(muscles, q, v, stim=None):
    context = muscles.CreateDefaultContext()
    stim = np.full(6, 0.5) if stim is None else stim
    muscles.GetInputPort("stimulation").FixValue(context, stim)
    muscles.GetInputPort("multibody_state").FixValue(context, np.concatenate([q, v]))
    return context


def _mtc_lengths(muscles, q) -> np.ndarray:
    context = _muscle_context(muscles, q, np.zeros(4))
    return muscles.GetOutputPort("mtc_length").Eval(context).copy()


def _tendon_law(model) -> tuple[np.ndarray, np.ndarray]:
    """(slack length, SE stiffness) per MTC of the SE law F = k (l_SE - l_slack)^2."""
    ms = model.parameters.muscles
    return (
        np.array([m.tendon_slack_length for m in ms]),
        np.array([m.se_stiffness for m in ms]),
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_moment_arms_are_the_derivatives_of_the_mtc_lengths(model, seed):
    """At 20 random postures, one MTC at a time carrying 1 kN (the CE lengths of the
    other five leave their tendons slack): the generalized force per newton of tendon
    force is that MTC's -dl_OI/dq, by central differences of the lengths."""
    rng = np.random.default_rng(seed)
    muscles = model.jumper.muscles
    slack, k_se = _tendon_law(model)
    gamma = np.full(6, 1e-4)
    for _ in range(20):
        q = np.array([2.4, -1.6, 1.5, -1.6]) + rng.normal(0, 0.2, 4)
        v = rng.normal(0, 3.0, 4)
        lengths = _mtc_lengths(muscles, q)
        arms = np.zeros((6, 4))  # -dl_OI/dq for toe, ankle, knee, hip
        for j in range(4):
            dq = np.zeros(4)
            dq[j] = FD_STEP_RAD
            plus, minus = _mtc_lengths(muscles, q + dq), _mtc_lengths(muscles, q - dq)
            arms[:, j] = -(plus - minus) / (2 * FD_STEP_RAD)
        assert np.all(arms[:, 0] == 0.0)  # no MTC crosses the toe
        assert np.abs(arms).max() > 0.02  # m: the check is not vacuous
        context = _muscle_context(muscles, q, v)
        for i in range(6):
            ce_length = lengths - slack + 0.01  # every tendon 1 cm slack, but one
            ce_length[i] = lengths[i] - slack[i] - np.sqrt(1000.0 / k_se[i])
            muscles.set_state(context, gamma, ce_length)
            f_se = muscles.GetOutputPort("tendon_force").Eval(context)
            assert f_se[i] == pytest.approx(1000.0, rel=1e-9)
            assert np.all(np.delete(f_se, i) == 0.0)
            tau = muscles.GetOutputPort("generalized_force").Eval(context)
            assert tau / f_se[i] == pytest.approx(arms[i], abs=MOMENT_ARM_TOLERANCE_M), i


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_virtual_work_at_random_states(model, seed):
    """generalized_force . v == sum over MTCs of F_SE * (-dl_OI/dt) at random states,
    dl_OI/dt by central differences of the lengths along v: exact up to round-off
    (~1e-9 m/s, times forces of ~1e3 N: 1e-6 W, of powers of ~1e2-1e3 W); bar 1e-3 W."""
    rng = np.random.default_rng(seed)
    muscles = model.jumper.muscles
    q = np.array([2.4, -1.6, 1.5, -1.6]) + rng.normal(0, 0.2, 4)
    v = rng.normal(0, 3.0, 4)
    context = _muscle_context(muscles, q, v, stim=rng.uniform(0, 1, 6))
    lopt = np.array([m.optimal_ce_length for m in model.parameters.muscles])
    muscles.set_state(context, rng.uniform(2e-5, 1.3e-4, 6), rng.uniform(0.8, 1.2, 6) * lopt)
    tau = muscles.GetOutputPort("generalized_force").Eval(context)
    f_se = muscles.GetOutputPort("tendon_force").Eval(context)
    assert np.abs(f_se).max() > 100.0  # the check is not vacuous
    dt = FD_STEP_RAD / np.abs(v).max()
    dl_dt = (_mtc_lengths(muscles, q + v * dt) - _mtc_lengths(muscles, q - v * dt)) / (2 * dt)
    power = f_se @ -dl_dt
    assert abs(power) > 10.0  # W
    assert tau @ v == pytest.approx(power, abs=1e-3)
    assert tau[0] == 0.0  # no muscle at the toe


def _muscle_outputs_along(model, result, port: str) -> np.ndarray:
    """An output of the muscles system re-evaluated at every logged sample of ``result``
    (from its logged STIM, q, v, calcium and CE lengths)."""
    muscles = model.jumper.muscles
    out = []
    for k in range(result.time.size):
        context = _muscle_context(muscles, result.q[k], result.v[k], stim=result.stim[k])
        muscles.set_state(context, result.gamma[k], result.ce_length[k])
        out.append(muscles.GetOutputPort(port).Eval(context).copy())
    return np.array(out)


def test_joint_power_equals_mtc_power_along_run_a(model, run_a):
    """Along run A: generalized_force . v (the muscles' output at the logged states)
    against sum F_SE * (-dl_OI/dt), dl_OI/dt by second-order central differences of the
    logged MTC lengths in time (unevenly spaced). The quotient is accurate to ~h^2 l'''
    (steps of up to 3 ms): measured 0.5 W of a 4.4 kW peak; the bar is 0.1 % of the
    peak. And the MTC work by the trapezoid rule on the logged forces and lengths against
    the work integrated as a state: measured within 2.5 mJ; the bar is 0.02 J."""
    tau = _muscle_outputs_along(model, run_a, "generalized_force")
    f_se = _muscle_outputs_along(model, run_a, "tendon_force")
    np.testing.assert_allclose(f_se, run_a.se_force, rtol=1e-12)
    joint_power = np.einsum("ij,ij->i", tau, run_a.v)
    dl_dt = np.gradient(run_a.mtc_length, run_a.time, axis=0)
    mtc_power = np.sum(run_a.se_force * -dl_dt, axis=1)
    peak = np.abs(joint_power).max()
    assert peak > 4000.0  # W: the push-off, not a standstill
    assert np.abs(joint_power - mtc_power).max() < 1e-3 * peak
    trapezoid = np.sum(
        -0.5 * (run_a.se_force[1:] + run_a.se_force[:-1]) * np.diff(run_a.mtc_length, axis=0),
        axis=0,
    )
    np.testing.assert_allclose(trapezoid, run_a.mtc_work[-1], atol=0.02)


# ------------------------------------------------------------------ energy balance


def test_energy_balance_over_push_off(model, run_a):
    """Change of total mechanical energy == total MTC work, all along the push-off (the
    toe hinge does no work): the energies from the plant's own CalcKineticEnergy and
    CalcPotentialEnergy at the logged states, the work integrated as a state. 0.5 % is
    the issue's bar. The work integrals are states of the same error-controlled
    integration as the motion, so the residual is the integrator's error: measured
    5e-4 J at the default accuracy; the bar is 0.05 J (a force of 1 N left out of the
    balance over the 0.36 m of the push-off would show as 0.36 J)."""
    plant = model.jumper.plant
    context = plant.CreateDefaultContext()
    energy = []
    for q, v in zip(run_a.q, run_a.v, strict=True):
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        energy.append(plant.CalcKineticEnergy(context) + plant.CalcPotentialEnergy(context))
    energy = np.array(energy)
    work = run_a.mtc_work.sum(axis=1)
    assert work[-1] > 600.0  # J: the check is not vacuous
    residual = (energy - energy[0]) - work
    assert np.abs(residual).max() < 0.005 * work[-1]
    assert np.abs(residual).max() < 0.05
    # at take-off at least the CM's kinetic energy and its rise have been gained
    v_cm, rise = run_a.cm_velocity[-1], run_a.cm_position[-1, 1] - run_a.cm_position[0, 1]
    gained = run_a.total_mass * (0.5 * v_cm @ v_cm + 9.81 * rise)
    assert energy[-1] - energy[0] > 0.99 * gained


def se_energy(l_se, slack, k_se):
    """Elastic energy stored in an SE at length ``l_se``, J: the integral of the SE law
    F = k (l - l_slack)^2 from the slack length, k (l_SE - l_slack)^3 / 3."""
    stretch = np.maximum(np.asarray(l_se) - slack, 0.0)
    return k_se * stretch**3 / 3.0


def test_se_energy_is_the_integral_of_the_se_force_law(model):
    """The closed form of :func:`se_energy` against quadrature of the package's SE law."""
    se_force = se_force_law()
    slack, k_se = _tendon_law(model)
    for i in range(6):
        for stretch in (0.0, 0.002, 0.01, 0.03):
            length = slack[i] + stretch
            # from below the slack length (no force there) through the kink at slack
            integral, _ = quad(
                se_force, slack[i] - 0.01, length, args=(slack[i], k_se[i]), points=[slack[i]]
            )
            assert se_energy(length, slack[i], k_se[i]) == pytest.approx(
                integral, rel=1e-10, abs=1e-12
            )


def test_se_work_is_the_change_of_stored_elastic_energy(model, run_a):
    """MTC work - CE work (``se_work``) against the elastic energy given up by the SEs,
    from their force-length law at the logged lengths l_SE = l_OI - l_CE. With
    -dl_OI = -dl_SE - dl_CE and F_CE = F_SE - F_PE, MTC work - CE work = -dE_SE - dE_PE;
    run A's PEs stay slack (their rest length is 1.5 l_opt), so it is -dE_SE. The work
    integrals are integrated as states, the energies are functions of the state:
    measured within 3e-5 J, of SE work of 1-3.4 J; the bar is 1e-3 J."""
    slack, k_se = _tendon_law(model)
    l_se = run_a.mtc_length - run_a.ce_length
    # the logged tendon force is the SE law at the logged lengths
    np.testing.assert_allclose(run_a.se_force, k_se * np.maximum(l_se - slack, 0.0) ** 2, rtol=1e-9)
    assert run_a.pe_force.max() == 0.0
    stored = se_energy(l_se, slack, k_se)
    released = stored[0] - stored
    assert np.abs(run_a.se_work[-1]).min() > 1.0  # J: the check is not vacuous
    np.testing.assert_allclose(run_a.se_work, released, atol=1e-3)
    # the SE returns at take-off what little it stores beyond its start (nearly zero net)
    assert np.all(np.abs(run_a.summary["se_work_J"]["SOL"]) < 10.0)


def test_takeoff_is_where_vertical_force_crosses_zero(run_a):
    grf_z = run_a.ground_reaction_force[:, 1]
    assert grf_z[:-1].min() > 0.0
    assert abs(grf_z[-1]) < 1.0  # N, of a peak of ~2200 N: located by the witness
    # the horizontal toe force at take-off is not zero (about +100 N, docs/model.md 1)
    assert 50.0 < run_a.ground_reaction_force[-1, 0] < 150.0
