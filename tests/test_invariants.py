"""Physical invariants: static equilibrium, virtual work, energy balance."""

from __future__ import annotations

import numpy as np
import pytest

from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.sim.simulation import set_initial_context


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


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_virtual_work(model, seed):
    """generalized_force . v == sum over MTCs of F_SE * (-dl_OI/dt), at random states."""
    rng = np.random.default_rng(seed)
    jumper = model.jumper
    muscles = jumper.muscles
    context = muscles.CreateDefaultContext()
    q = np.array([2.4, -1.6, 1.5, -1.6]) + rng.normal(0, 0.2, 4)
    v = rng.normal(0, 3.0, 4)
    muscles.GetInputPort("stimulation").FixValue(context, rng.uniform(0, 1, 6))
    muscles.GetInputPort("multibody_state").FixValue(context, np.concatenate([q, v]))
    lopt = np.array([m.optimal_ce_length for m in model.parameters.muscles])
    muscles.set_state(context, rng.uniform(2e-5, 1.3e-4, 6), rng.uniform(0.8, 1.2, 6) * lopt)
    tau = muscles.GetOutputPort("generalized_force").Eval(context)
    power = muscles.GetOutputPort("mtc_power").Eval(context)
    f_se = muscles.GetOutputPort("tendon_force").Eval(context)
    assert np.abs(f_se).max() > 100.0  # the check is not vacuous
    assert tau @ v == pytest.approx(power.sum(), rel=1e-12, abs=1e-9)
    assert tau[0] == 0.0  # no muscle at the toe


def test_energy_balance_over_push_off(run_a):
    """Change of total mechanical energy == total MTC work (the toe hinge does no
    work). 0.5 % is the issue's bar; the integrals are exact to the integrator's
    accuracy, so the residual is far smaller."""
    total_work = run_a.mtc_work[-1].sum()
    energy_change = run_a.total_energy[-1] - run_a.total_energy[0]
    assert abs(energy_change - total_work) < 0.005 * total_work
    assert run_a.summary["energy_balance_residual_J"] == pytest.approx(energy_change - total_work)
    # and all along the push-off, not only at its end
    residual = (run_a.total_energy - run_a.total_energy[0]) - run_a.mtc_work.sum(axis=1)
    assert np.abs(residual).max() < 0.005 * total_work


def test_mtc_work_splits_into_ce_and_se_work(run_a):
    np.testing.assert_allclose(run_a.se_work + run_a.ce_work, run_a.mtc_work)
    # the SE returns at take-off what little it stores beyond its start (nearly zero net)
    assert np.all(np.abs(run_a.summary["se_work_J"]["SOL"]) < 10.0)


def test_takeoff_is_where_vertical_force_crosses_zero(run_a):
    grf_z = run_a.ground_reaction_force[:, 1]
    assert grf_z[:-1].min() > 0.0
    assert abs(grf_z[-1]) < 1.0  # N, of a peak of ~2200 N: located by the witness
    # the horizontal toe force at take-off is not zero (about +100 N, docs/model.md 1)
    assert 50.0 < run_a.ground_reaction_force[-1, 0] < 150.0
