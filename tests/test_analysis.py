"""The analysis framework (docs/model.md section 4): energies, work, efficacy.

Run A (published initial state and switch times, conftest) and a second condition with
VAS and RF 20 % stronger (its own parameter set, from its own equilibrium) are each
simulated once; every test reads those results.
"""

from __future__ import annotations

import numpy as np
import pytest

import drake_jump
from drake_jump.analysis import bookkeeping as analysis
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES, SEGMENT_NAMES
from drake_jump.sim.simulation import DEFAULT_ACCURACY
from drake_jump.util.errors import InputError

ROUNDING_J = 1e-9
"""J. Identities between two float64 evaluations of the same state (e.g. König's
theorem against the plant's CalcKineticEnergy) differ by rounding only, ~1e-13 J on
energies of ~1000 J; 1e-9 J leaves four orders of margin and is still nine orders
below any missing or doubled term (the smallest kinetic part at take-off is ~1 J)."""


@pytest.fixture(scope="module")
def stronger():
    """VAS and RF with F_max x 1.2 (the seed's thought experiment), own equilibrium."""
    base = drake_jump.load_parameters("revised")
    params = base
    for name in ("VAS", "RF"):
        params = params.with_muscle(
            name, max_isometric_force=1.2 * base.muscle(name).max_isometric_force
        )
    model = drake_jump.Model(params, ("strengthen:VAS,RF:1.2",))
    result = drake_jump.simulate(model, [0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
    return model, result


@pytest.fixture(scope="module")
def runs(model, run_a, stronger):
    """(model, result) of each condition."""
    return {"run A": (model, run_a), "stronger": stronger}


@pytest.fixture(scope="module")
def energies(runs):
    return {name: analysis.energy_bookkeeping(r, m) for name, (m, r) in runs.items()}


@pytest.fixture(scope="module")
def works(runs):
    return {name: analysis.work_bookkeeping(r, m) for name, (m, r) in runs.items()}


def integration_tolerance(work: np.ndarray) -> np.ndarray:
    """J: the error of a work integral computed by the Diagram's integrators, whose
    relative accuracy target is DEFAULT_ACCURACY, on work of magnitude |work|."""
    return DEFAULT_ACCURACY * np.abs(work)


def richardson(rule, *arrays, exact):
    """(rule on all samples at take-off, its tolerance |coarse - fine| + integrator's).

    ``rule(*arrays)`` is a cumulative trapezoidal rule over the samples. Its error falls
    as h^2: on every second sample it is about four times that on all samples, so
    |coarse - fine| is about three times the fine rule's own error (an estimate from
    the data, not a chosen number); the integrator's error of ``exact`` is added.
    """
    fine = rule(*arrays)[-1]
    coarse = rule(*(a[::2] for a in arrays))[-1]
    if (len(arrays[0]) - 1) % 2:  # every second sample misses the last step: add it
        coarse = coarse + rule(*(a[-2:] for a in arrays))[-1]
    return fine, np.abs(coarse - fine) + integration_tolerance(exact)


# ----------------------------------------------------------------------------- energies


@pytest.mark.parametrize("name", ["run A", "stronger"])
def test_energy_decomposition_sums_to_total_energy_at_every_sample(energies, runs, name):
    e, (_, r) = energies[name], runs[name]
    parts = sum(e.component(c) for c in analysis.ENERGY_COMPONENTS)
    # the plant's own energies (its mass matrix, not the segment sums of analysis)
    np.testing.assert_allclose(
        parts, r.kinetic_energy + r.potential_energy, rtol=0, atol=ROUNDING_J
    )
    np.testing.assert_allclose(e.total, r.total_energy, rtol=0, atol=ROUNDING_J)
    np.testing.assert_allclose(e.potential, r.potential_energy, rtol=0, atol=ROUNDING_J)
    np.testing.assert_allclose(e.kinetic, r.kinetic_energy, rtol=0, atol=ROUNDING_J)
    # every kinetic part is present at take-off, so none can stand in for another
    for c in ("cm_horizontal_kinetic", "rotational", "relative_motion"):
        assert np.all(e.component(c) >= 0)
        assert e.component(c)[-1] > 0.1, c
    # the jumper starts at rest: effective energy = potential energy there
    assert e.effective[0] == pytest.approx(e.potential[0], abs=ROUNDING_J)


def test_segment_kinematics_agree_with_the_result_and_the_skeleton(runs, energies):
    model, r = runs["run A"]
    seg = energies["run A"].segments
    np.testing.assert_allclose(seg.whole_body_cm_position, r.cm_position, atol=1e-12)
    np.testing.assert_allclose(seg.whole_body_cm_velocity, r.cm_velocity, atol=1e-12)
    # counter-clockwise angular velocities: the result's cumulative joint velocities
    np.testing.assert_allclose(seg.angular_velocities, r.segment_angular_velocities, atol=1e-12)
    lengths = np.linalg.norm(np.diff(seg.joint_positions, axis=1), axis=2)
    np.testing.assert_allclose(
        lengths, np.broadcast_to(model.jumper.skeleton.segment_lengths, lengths.shape), atol=1e-12
    )
    # the toe is pinned; each segment points along its absolute angle phi
    assert np.ptp(seg.joint_positions[:, 0], axis=0) == pytest.approx([0, 0], abs=1e-12)
    direction = np.diff(seg.joint_positions, axis=1)
    phi = np.arctan2(direction[..., 1], direction[..., 0]) % (2 * np.pi)
    np.testing.assert_allclose(phi, r.segment_angles % (2 * np.pi), atol=1e-9)
    assert seg.masses.sum() == pytest.approx(r.total_mass, rel=1e-12)
    assert seg.masses.shape == (len(SEGMENT_NAMES),)


def test_kinematics_at_chosen_instants_interpolate_the_state(runs):
    model, r = runs["run A"]
    k = len(r.time) // 2
    at = analysis.segment_kinematics(r, model, times=[r.time[k], r.time[-1]])
    every = analysis.segment_kinematics(r, model)
    np.testing.assert_allclose(at.joint_positions[0], every.joint_positions[k], atol=1e-12)
    np.testing.assert_allclose(at.joint_positions[1], every.joint_positions[-1], atol=1e-12)
    with pytest.raises(InputError, match="within the push-off"):
        analysis.segment_kinematics(r, model, times=[r.time[-1] + 0.1])


@pytest.mark.parametrize("name", ["run A", "stronger"])
def test_efficacy_lies_in_the_unit_interval_and_matches_the_summary(energies, runs, name):
    e, (_, r) = energies[name], runs[name]
    assert 0.0 < e.efficacy_ratio <= 1.0
    assert e.efficacy_ratio == pytest.approx(r.summary["efficacy_ratio"], rel=1e-9)
    numbers = e.at_takeoff()
    assert numbers["effective_energy_gain_J"] == pytest.approx(
        r.summary["effective_energy_gain_J"], rel=1e-9
    )
    # the work not turned into effective energy is in the other three parts (+ residual)
    rest = (
        numbers["cm_horizontal_kinetic_energy_J"]
        + numbers["rotational_energy_J"]
        + numbers["relative_motion_energy_J"]
    )
    assert numbers["total_mtc_work_J"] - numbers["effective_energy_gain_J"] == pytest.approx(
        rest - numbers["energy_balance_residual_J"], abs=1e-6
    )


@pytest.mark.parametrize("name", ["run A", "stronger"])
def test_energy_balance_residual_below_half_a_percent(energies, runs, name):
    e, (_, r) = energies[name], runs[name]
    work = e.total_mtc_work[-1]
    assert work > 500.0  # a real jump, so that the relative residual means something
    assert np.max(np.abs(e.residual)) < 0.005 * work
    assert e.at_takeoff()["energy_balance_residual_fraction"] == pytest.approx(
        e.residual[-1] / work
    )
    assert e.residual[-1] == pytest.approx(r.summary["energy_balance_residual_J"], abs=ROUNDING_J)


# ----------------------------------------------------------------------------- work


@pytest.mark.parametrize("name", ["run A", "stronger"])
def test_work_of_force_over_length_equals_integral_of_power_over_time(works, runs, name):
    w, (_, r) = works[name], runs[name]

    def force_length(_, pair):
        return analysis.work_from_force_and_length(*pair)

    checks = {
        "MTC": (r.se_force, r.mtc_length, w.mtc.power, r.mtc_work[-1]),
        "CE": (r.ce_force, r.ce_length, w.ce.power, r.ce_work[-1]),
    }
    for label, (force, length, power, exact) in checks.items():
        by_length, tol_l = richardson(
            analysis.work_from_force_and_length, force, length, exact=exact
        )
        by_time, tol_t = richardson(
            lambda p, t: analysis.cumulative_trapezoid(t, p), power, r.time, exact=exact
        )
        assert np.all(np.abs(by_length - exact) <= tol_l), (label, by_length - exact, tol_l)
        assert np.all(np.abs(by_time - exact) <= tol_t), (label, by_time - exact, tol_t)
        assert np.all(np.abs(by_length - by_time) <= tol_l + tol_t), label
        assert np.all(np.abs(exact) > 1.0)  # every MTC does work: the test has content


@pytest.mark.parametrize("name", ["run A", "stronger"])
def test_mtc_work_is_ce_work_plus_se_work(works, runs, name):
    w, (m, r) = works[name], runs[name]
    for part in ("total", "power"):  # (positive and negative parts do not add up)
        np.testing.assert_allclose(
            getattr(w.mtc, part), getattr(w.ce, part) + getattr(w.se, part), rtol=0, atol=1e-9
        )
    np.testing.assert_allclose(w.mtc.total, r.mtc_work, rtol=0, atol=0)
    np.testing.assert_allclose(w.ce.total, r.ce_work, rtol=0, atol=0)
    # independently: the SE (and PE) are elastic, so their work is the decrease of the
    # energy they store, a function of the state alone (no quadrature)
    stored_se, stored_pe = analysis.elastic_energies(r, m)
    returned = (stored_se + stored_pe)[0] - (stored_se + stored_pe)
    tol = integration_tolerance(np.max(np.abs(r.mtc_work), axis=0))
    assert np.all(np.abs(w.se.total - returned) <= tol)
    assert np.max(np.abs(w.se.total)) > 0.5  # the tendons do measurable work


@pytest.mark.parametrize("name", ["run A", "stronger"])
def test_positive_and_negative_work(works, runs, name):
    w, (m, r) = works[name], runs[name]
    for series in (w.mtc, w.ce, w.se, w.joint):
        np.testing.assert_allclose(series.positive + series.negative, series.total, atol=1e-9)
        assert np.all(series.positive >= -1e-9) and np.all(series.negative <= 1e-9)
        assert np.all(np.diff(series.positive, axis=0) >= -1e-9)
        assert np.all(np.diff(series.negative, axis=0) <= 1e-9)
    # the tendon absorbs at least what it stores above its start and returns at least
    # what it gives back after its peak
    stored, _ = analysis.elastic_energies(r, m)
    tol = integration_tolerance(np.max(np.abs(r.mtc_work), axis=0))
    assert np.all(w.se.negative[-1] <= -(stored.max(axis=0) - stored[0]) + tol)
    assert np.all(w.se.positive[-1] >= stored.max(axis=0) - stored[-1] - tol)
    # SOL is stretched before it shortens in these jumps: it has a negative phase
    assert w.mtc.at_takeoff("negative")["SOL"] < -1.0


def test_joint_power_and_work(works, runs):
    w, (_, r) = works["run A"], runs["run A"]
    # virtual work: sum over joints of M_j dx_j/dt = sum over MTCs of F_SE (-dl_OI/dt)
    np.testing.assert_allclose(w.joint.power.sum(axis=1), w.mtc.power.sum(axis=1), atol=1e-8)
    total = w.joint.power.sum(axis=1, keepdims=True)
    exact = np.array([r.mtc_work[-1].sum()])
    by_time, tol = richardson(
        lambda p, t: analysis.cumulative_trapezoid(t, p), total, r.time, exact=exact
    )
    assert abs(w.joint.total[-1].sum() - exact[0]) <= tol[0]
    assert w.joint.total[-1].sum() == pytest.approx(by_time[0], rel=1e-12)
    assert np.all(w.joint.total[-1] > 100.0)  # ankle, knee and hip all extend
    assert w.joint.names == JOINT_NAMES and w.mtc.names == MUSCLE_NAMES


def test_joint_moments_equal_the_muscle_system_generalized_force(works, runs):
    """The analysis' moments against the Diagram's MuscleTendonSystem, evaluated at
    recorded samples through its ports."""
    w, (model, r) = works["run A"], runs["run A"]
    muscles = model.jumper.muscles
    context = muscles.CreateDefaultContext()
    for k in (0, len(r.time) // 3, 2 * len(r.time) // 3, len(r.time) - 1):
        muscles.set_state(context, r.gamma[k], r.ce_length[k])
        muscles.GetInputPort("stimulation").FixValue(context, r.stim[k])
        muscles.GetInputPort("multibody_state").FixValue(context, np.concatenate([r.q[k], r.v[k]]))
        tau = muscles.GetOutputPort("generalized_force").Eval(context)
        np.testing.assert_allclose(tau[1:], w.net_joint_moments[k], rtol=1e-9, atol=1e-9)
        assert tau[0] == 0.0  # no MTC spans the toe


def test_takeoff_numbers_collect_summary_energy_and_work(runs):
    model, r = runs["run A"]
    numbers = analysis.analyse(r, model).takeoff_numbers()
    assert numbers["apex_height_m"] == r.summary["apex_height_m"]
    assert numbers["mtc_work_total_J"] == pytest.approx(r.summary["mtc_work_J"], rel=1e-12)
    assert numbers["ce_work_total_J"] == pytest.approx(r.summary["ce_work_J"], rel=1e-12)
    assert numbers["se_work_total_J"] == pytest.approx(r.summary["se_work_J"], rel=1e-9)
    assert set(numbers["joint_work_total_J"]) == set(JOINT_NAMES)


def test_the_model_must_hold_the_results_parameter_set(runs):
    model, _ = runs["run A"]
    _, strong = runs["stronger"]
    with pytest.raises(InputError, match="does not hold the parameter set"):
        analysis.energy_bookkeeping(strong, model)
    # without a model, the result's own parameter set is rebuilt (once) and used
    rebuilt = analysis.model_for(strong)
    assert rebuilt.parameters.muscle("VAS").max_isometric_force == pytest.approx(1.2 * 9000)
    assert analysis.model_for(strong) is rebuilt
    e = analysis.energy_bookkeeping(strong)
    assert e.efficacy_ratio == pytest.approx(strong.summary["efficacy_ratio"], rel=1e-9)


def test_kinematics_at_the_samples_are_computed_once_per_result_and_plant(model):
    """A report reads one result's kinematics many times (energies, ground reaction,
    figures): they are computed once per plant, read-only, and recomputed for a new
    result or another plant."""
    result = drake_jump.simulate(model, [0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
    first = analysis.segment_kinematics(result, model)
    assert analysis.segment_kinematics(result, model) is first  # the same plant
    own = analysis.segment_kinematics(result)  # the result's own cached model's plant
    assert analysis.segment_kinematics(result) is own
    with pytest.raises(ValueError, match="read-only"):
        first.cm_positions[0, 0, 0] = 0.0
    other = drake_jump.load_model("revised")  # the same set, another plant
    again = analysis.segment_kinematics(result, other)
    assert again is not first
    np.testing.assert_array_equal(again.cm_positions, first.cm_positions)
    rerun = drake_jump.simulate(model, [0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
    assert analysis.segment_kinematics(rerun, model) is not first
    at = analysis.segment_kinematics(result, times=result.time[:3])
    assert at is not first and at.cm_positions.flags.writeable
