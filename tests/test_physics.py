"""Unit physics: the pure functions of drake_jump.model.physics against docs/model.md section 2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_jump.model import physics
from drake_jump.model.params import load_parameters
from drake_jump.model.skeleton import geometry_angles, posture_to_positions
from drake_jump.sim.systems import MuscleTendonSystem

WIDTH = 0.56
CE = dict(a_rel=0.41, b_rel=5.2, slopfac=2.0, fasympt=1.5, sloplin=200.0, f_min=1e-5, q_full=0.3)


def v_of(f, q=1.0, l_rel=1.0):
    return physics.ce_velocity(f, q, l_rel, WIDTH, *CE.values())


def f_of(v, q=1.0, l_rel=1.0):
    return physics.ce_force(v, q, l_rel, WIDTH, *CE.values())


def test_force_length_is_one_at_optimum_and_zero_at_width():
    assert physics.force_length(1.0, WIDTH) == 1.0
    # the lower bound 1e-5 is the published guard against zero force
    assert physics.force_length(1.0 + WIDTH, WIDTH) == pytest.approx(1e-5)
    assert physics.force_length(1.0 - WIDTH / 2, WIDTH) == pytest.approx(0.75)


@pytest.mark.parametrize("q,l_rel", [(1.0, 1.0), (0.6, 0.8), (0.9, 1.2)])
def test_force_velocity_continuous_at_zero_with_designed_kink(q, l_rel):
    f_isom = physics.force_length(l_rel, WIDTH)
    eps = 1e-7
    assert v_of(q * f_isom, q, l_rel) == pytest.approx(0.0, abs=1e-12)
    v_below = v_of(q * f_isom * (1 - eps), q, l_rel)
    v_above = v_of(q * f_isom * (1 + eps), q, l_rel)
    assert abs(v_below) < 1e-5 and abs(v_above) < 1e-5  # continuous in value
    # df/dv just above v = 0 is slopfac times df/dv just below (the kink by design)
    df = q * f_isom * eps
    slope_conc = df / (0.0 - v_below)
    slope_ecc = df / v_above
    assert slope_ecc / slope_conc == pytest.approx(CE["slopfac"], rel=1e-4)


@pytest.mark.parametrize("q", [1.0, 0.5, 0.2])
def test_eccentric_linear_tail_continuous_in_value_and_slope(q):
    l_rel = 1.1
    f_isom = physics.force_length(l_rel, WIDTH)
    a_star = CE["a_rel"] * f_isom
    vfact = min(1.0, q / CE["q_full"])
    b_star = CE["b_rel"] * vfact
    p2 = -CE["fasympt"] * f_isom
    p1 = -(1 / CE["slopfac"]) * b_star * (f_isom + p2) ** 2 / (f_isom + a_star)
    fq_switch = -math.sqrt(-p1 / (vfact * CE["sloplin"])) - p2
    eps = 1e-7
    lo, hi = v_of(q * (fq_switch - eps), q, l_rel), v_of(q * (fq_switch + eps), q, l_rel)
    assert hi - lo == pytest.approx(vfact * CE["sloplin"] * 2 * eps, rel=1e-3)  # slope
    mid = v_of(q * fq_switch, q, l_rel)
    assert abs(hi - mid) < 1e-4 and abs(mid - lo) < 1e-4  # value
    # beyond the switch the relation is exactly linear with slope vfact * sloplin
    d1 = v_of(q * (fq_switch + 0.01), q, l_rel) - v_of(q * (fq_switch + 0.005), q, l_rel)
    assert d1 == pytest.approx(vfact * CE["sloplin"] * 0.005, rel=1e-9)


@pytest.mark.parametrize("q", [1.0, 0.45, 0.1])
@pytest.mark.parametrize("l_rel", [0.7, 1.0, 1.3])
def test_force_velocity_inverse_round_trips(q, l_rel):
    f_isom = physics.force_length(l_rel, WIDTH)
    for f in np.linspace(0.02, 1.7, 25) * q * f_isom:
        v = v_of(f, q, l_rel)
        assert f_of(v, q, l_rel) == pytest.approx(f, rel=1e-10, abs=1e-12)


def test_vfact_branch_scales_maximal_shortening_velocity():
    # Below q = 0.3 the maximal velocity falls in proportion to q / 0.3 (docs/model.md 2.3).
    v_max_full = -v_of(0.0, 0.3, 1.0)
    assert v_max_full == pytest.approx(CE["b_rel"] / CE["a_rel"])  # b / a at l_opt
    for q in (0.05, 0.15, 0.25):
        assert -v_of(0.0, q, 1.0) == pytest.approx(v_max_full * q / 0.3, rel=1e-12)
    # above 0.3 no reduction: same velocity at the same relative force f / q
    assert v_of(0.5 * 0.6, 0.6, 1.0) == pytest.approx(v_of(0.5 * 0.9, 0.9, 1.0))
    # and below it the velocity at a given f/q is reduced by the same factor
    assert v_of(0.5 * 0.1, 0.1, 1.0) == pytest.approx(v_of(0.5 * 0.9, 0.9, 1.0) / 3.0)


def test_series_elastic_element():
    p = load_parameters("revised")
    for m in p.muscles:
        slack = m.tendon_slack_length
        assert physics.se_force(slack, slack, m.se_stiffness) == 0.0
        assert physics.se_force(0.9 * slack, slack, m.se_stiffness) == 0.0
        assert physics.se_force(1.04 * slack, slack, m.se_stiffness) == pytest.approx(
            m.max_isometric_force, rel=1e-12
        )
        assert physics.se_length(m.max_isometric_force, slack, m.se_stiffness) == pytest.approx(
            1.04 * slack
        )


def test_parallel_elastic_element_half_fmax_at_one_plus_width():
    p = load_parameters("revised")
    table, const = physics.pack(p)
    for i, m in enumerate(p.muscles):
        lopt = m.optimal_ce_length
        r_pe = const[physics.R_PE]
        assert physics.pe_force(r_pe * lopt, lopt, r_pe, table[i, physics.KPE]) == 0.0
        assert physics.pe_force((1 + WIDTH) * lopt, lopt, r_pe, table[i, physics.KPE]) == (
            pytest.approx(0.5 * m.max_isometric_force)
        )


def test_active_state_inverse():
    for nu, eta in ((2.0, 66200.0), (3.0, 52700.0)):
        for q in (0.01, 0.3, 0.9):
            gamma = physics.calcium_for_active_state(q, 1.1, eta, 2.9, nu, 0.005)
            assert physics.active_state(gamma, 1.1, eta, 2.9, nu, 0.005) == pytest.approx(q)


def test_hatze_dynamics_reach_analytic_steady_state():
    """The MuscleTendonSystem's gamma relaxes to c STIM with rate m and its active
    state to the Hatze formula; the plant is held fixed so that CE lengths move only
    by the CE-SE dynamics (their steady state is isometric)."""
    p = load_parameters("revised")
    system = MuscleTendonSystem(p)
    context = system.CreateDefaultContext()
    stim = np.array([0.2, 0.4, 0.6, 0.8, 1.0, 0.5])
    system.get_input_port(0).FixValue(context, stim)
    q = posture_to_positions(p.posture("squat"))
    system.get_input_port(1).FixValue(context, np.concatenate([q, np.zeros(4)]))
    lopt = np.array([m.optimal_ce_length for m in p.muscles])
    system.set_state(context, np.zeros(6), 1.1 * lopt)
    sim = Simulator(system, context)
    sim.get_mutable_integrator().set_target_accuracy(1e-8)
    m_rate, c = p.activation.rate_constant, p.activation.max_calcium
    sim.AdvanceTo(0.1)
    expected_gamma = c * stim * (1 - math.exp(-m_rate * 0.1))
    assert system.state(context).calcium == pytest.approx(expected_gamma, rel=1e-6)
    sim.AdvanceTo(3.0)  # 34 time constants: at steady state
    x = system.state(context)
    assert x.calcium == pytest.approx(c * stim, rel=1e-9)
    l_rel = x.ce_length / lopt
    act = p.activation
    rho = (
        act.calcium_sensitivity
        * (act.length_sensitivity_k - 1)
        * l_rel
        / (act.length_sensitivity_k - l_rel)
    )
    pw = (rho * c * stim) ** act.hill_exponent
    expected_q = (act.min_active_state + pw) / (1 + pw)
    assert system.GetOutputPort("active_state").Eval(context) == pytest.approx(expected_q)
    # and the CEs have come to rest: isometric steady state
    assert np.abs(system.GetOutputPort("ce_velocity").Eval(context)).max() < 1e-6


def test_mtc_lengths_at_squat_posture():
    """l_OI at the squat posture against docs/model.md 2.1 (given to 4 decimals)."""
    p = load_parameters("revised")
    table, _ = physics.pack(p)
    angles = geometry_angles(posture_to_positions(p.posture("squat")))
    lengths = [physics.mtc_length(table[i, physics.COEF :], angles) for i in range(6)]
    assert lengths == pytest.approx([0.3127, 0.4501, 0.2848, 0.4272, 0.3661, 0.5030], abs=6e-5)


def test_moment_arms_by_finite_difference():
    p = load_parameters("revised")
    table, _ = physics.pack(p)
    angles = np.array([-1.2, 1.5, 1.9])
    grad = np.zeros(3)
    for i in range(6):
        coefs = table[i, physics.COEF :]
        physics.mtc_length_gradient(coefs, angles, grad)
        for j in range(3):
            d = np.zeros(3)
            d[j] = 1e-6
            fd = (
                physics.mtc_length(coefs, angles + d) - physics.mtc_length(coefs, angles - d)
            ) / 2e-6
            assert grad[j] == pytest.approx(fd, abs=1e-8)
