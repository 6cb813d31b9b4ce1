"""Countermovement metrics (drake_jump.analysis.cmj_metrics): exact on an analytic,
piecewise-linear countermovement trial (the truth by sympy in rationals), the kind of
jump detected or given, and the accuracy table of docs/measured_data.md on our simulated
countermovement jump with noise."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from drake_jump import load_countermovement_model, simulate
from drake_jump.analysis.cmj_metrics import countermovement_metrics
from drake_jump.analysis.forceplate import simulated_trial, trial_from_arrays
from drake_jump.cli.main import main
from drake_jump.control.countermovement import CountermovementVariables
from drake_jump.model.skeleton import GRAVITY
from drake_jump.ocp.problem import OptimalControlProblem

EXACT = 1e-9
"""The analytic trial's metrics are exact up to rounding: relative 1e-9 (sums of 1000s
of samples in doubles are good to 1e-12)."""

R = sp.Rational
BW = R(800)
A, B = R(400), R(1200)  # unweighting dip and braking/propulsive plateau above BW, N
DIP = R(100)  # N: the left plate's extra share while the force is held above BW
# knots (s, force N): quiet, a dip and back to BW at 0.3 s, up to BW + B, held, a fall to
# zero at take-off 0.65 s; flight 0.4 s, landing; every kink on a 1 kHz sample
KNOTS = [
    (R(0), BW),
    (R(1, 10), BW - A),
    (R(2, 10), BW - A),
    (R(3, 10), BW),
    (R(35, 100), BW + B),
    (R(6, 10), BW + B),
    (R(65, 100), R(0)),
]
TAKEOFF, FLIGHT = R(65, 100), R(4, 10)
# the left minus the right plate's half: 0 to 0.3 s, up to 2 DIP at 0.35, held, 0 at 0.65
DIFF_KNOTS = [(R(0), R(0)), (R(3, 10), R(0)), (R(35, 100), 2 * DIP), (R(6, 10), 2 * DIP)]
DIFF_KNOTS += [(R(65, 100), R(0))]


def _piecewise(knots, t):
    """Lines between knots: [(t0, t1, expression in t)]."""
    return [
        (t0, t1, f0 + (f1 - f0) * (t - t0) / (t1 - t0))
        for (t0, f0), (t1, f1) in zip(knots[:-1], knots[1:], strict=True)
    ]


def _truth() -> dict[str, float]:
    t = sp.symbols("t", real=True)
    mass = BW / R(981, 100)
    pieces = _piecewise(KNOTS, t)
    v_pieces, x_pieces = [], []
    v0 = x0 = R(0)
    for t0, t1, f in pieces:
        v = v0 + sp.integrate((f - BW) / mass, (t, t0, t))
        x = x0 + sp.integrate(v, (t, t0, t))
        v_pieces.append((t0, t1, v))
        x_pieces.append((t0, t1, x))
        v0, x0 = v.subs(t, t1), x.subs(t, t1)

    def at(pcs, when):
        for t0, t1, e in pcs:
            if t0 <= when <= t1:
                return e.subs(t, when)
        raise ValueError(when)

    t_min = R(3, 10)
    v_min = at(v_pieces, t_min)
    t_zero = next(
        r
        for t0, t1, v in v_pieces
        if t0 >= t_min
        for r in sp.solve(sp.Eq(v, 0), t)
        if t0 <= r <= t1
    )

    def force(when):
        return at(pieces, when)

    def integral(pcs, a, b):
        return sum(
            sp.integrate(e, (t, max(t0, a), min(t1, b))) for t0, t1, e in pcs if t1 > a and t0 < b
        )

    v_to = at(v_pieces, TAKEOFF)
    brake = t_zero - t_min
    prop = TAKEOFF - t_zero
    # peak power in the propulsion: the largest F v on its pieces
    best = R(0)
    for (t0, t1, f), (_, _, v) in zip(pieces, v_pieces, strict=True):
        a, b = max(t0, t_zero), min(t1, TAKEOFF)
        if b <= a:
            continue
        p = sp.expand(f * v)
        xs = [a, b] + [r for r in sp.solve(sp.diff(p, t), t) if r.is_real and a < r < b]
        best = sp.Max(best, *(p.subs(t, x) for x in xs))
    diff = _piecewise(DIFF_KNOTS, t)
    height = v_to**2 / (2 * R(981, 100))
    return {
        "peak_negative_velocity_m_s": v_min,
        "zero_velocity_time_s": t_zero,
        "countermovement_depth_m": -at(x_pieces, t_zero),
        "unweighting_duration_s": t_min,
        "braking_duration_s": brake,
        "propulsion_duration_s": prop,
        "braking_impulse_ns": integral(pieces, t_min, t_zero) - BW * brake,
        "propulsive_impulse_ns": integral(pieces, t_zero, TAKEOFF) - BW * prop,
        "mean_braking_force_n": integral(pieces, t_min, t_zero) / brake,
        "peak_braking_force_n": BW + B,
        "mean_propulsive_force_n": integral(pieces, t_zero, TAKEOFF) / prop,
        "peak_propulsive_force_n": BW + B,
        "force_at_zero_velocity_n": force(t_zero),
        "braking_rfd_n_s": (force(t_zero) - BW) / brake,
        "takeoff_velocity_m_s": v_to,
        "jump_height_impulse_m": height,
        "jump_height_flight_m": R(981, 100) * FLIGHT**2 / 8,
        "time_to_takeoff_s": TAKEOFF,
        "takeoff_time_s": TAKEOFF,
        "onset_time_s": R(0),
        "peak_power_w": best,
        "modified_rsi_m_s": height / TAKEOFF,
        # each plate's impulse net of its half of BW: left - right is the integral of diff
        "braking_asymmetry_pct": 100
        * integral(diff, t_min, t_zero)
        / (integral(pieces, t_min, t_zero) - BW * brake),
        "propulsive_asymmetry_pct": 100
        * integral(diff, t_zero, TAKEOFF)
        / (integral(pieces, t_zero, TAKEOFF) - BW * prop),
    }


def _force(knots, t: np.ndarray) -> np.ndarray:
    return np.interp(t, [float(a) for a, _ in knots], [float(b) for _, b in knots])


def _analytic_cmj(two_plates: bool = False):
    t = np.round(np.arange(-1.0, 1.5 + 5e-4, 0.001), 9)
    f = _force(KNOTS, t)
    flight_end = float(TAKEOFF + FLIGHT)
    f[t >= float(TAKEOFF)] = 0.0
    land = t > flight_end
    f[land] = np.minimum(5e5 * (t[land] - flight_end), 2 * float(BW))
    legs = None
    if two_plates:
        d = _force(DIFF_KNOTS, t) * (t < float(TAKEOFF))
        legs = np.column_stack([f / 2 + d / 2, f / 2 - d / 2])
    return trial_from_arrays(t, f, legs, "analytic cmj")


def test_countermovement_metrics_are_exact_on_an_analytic_trial():
    truth = _truth()
    assert GRAVITY == 9.81  # the truth uses g = 981/100
    m = countermovement_metrics(_analytic_cmj(two_plates=True))
    assert m.kind == "cmj"
    # the onset: the first sample off BW by more than the threshold (1 % of BW, 8 N: the
    # dip falls 4 N per ms, so 3 ms) moved back 30 ms; the unweighting and the time to
    # take-off are counted from it
    onset = 0.003 - 0.030
    truth["onset_time_s"] = onset
    for key in ("unweighting_duration_s", "time_to_takeoff_s"):
        truth[key] = float(truth[key]) - onset
    truth["modified_rsi_m_s"] = float(truth["jump_height_impulse_m"]) / truth["time_to_takeoff_s"]
    got = m.to_dict()
    for key, value in truth.items():
        assert got[key] == pytest.approx(float(value), rel=EXACT, abs=1e-12), key


def test_the_kind_of_jump_is_detected_or_given(capsys, tmp_path):
    cmj = _analytic_cmj()
    assert countermovement_metrics(cmj).kind == "cmj"
    assert countermovement_metrics(cmj, "sj").kind == "sj"
    # a squat jump: no dip
    t = cmj.time
    squat = _force([(R(0), BW), (R(1, 100), BW + B), (R(3, 10), BW + B), (R(33, 100), R(0))], t)
    squat[t >= 0.33] = 0.0
    squat[t > 0.8] = float(BW)
    sj = countermovement_metrics(trial_from_arrays(t, squat, source="squat"))
    assert sj.kind == "sj" and sj.countermovement_depth_m is None
    assert sj.propulsion_duration_s == pytest.approx(0.33 + 0.029, rel=EXACT)
    with pytest.raises(Exception, match="squat: no countermovement"):
        countermovement_metrics(trial_from_arrays(t, squat, source="squat"), "cmj")
    path = tmp_path / "squat.csv"
    path.write_text("time,fz\n" + "".join(f"{a},{b}\n" for a, b in zip(t, squat, strict=True)))
    assert main(["forceplate", str(path), "--jump", "cmj"]) == 2
    assert "no countermovement" in capsys.readouterr().err
    assert main(["forceplate", str(path)]) == 0
    assert "squat jump" in capsys.readouterr().out


# ----------------------------------------------------------------------------- accuracy

CMJ_ACCURACY = {
    # (rate Hz, noise per plate N, plates): bounds on the errors of (jump height by
    # impulse mm, countermovement depth mm, peak negative velocity m/s, braking impulse
    # N s, propulsive impulse N s, peak power %) against the simulation's own values:
    # the table of docs/measured_data.md (benchmarks/cmj_accuracy.py, the largest error
    # on seeds 0-19), each rounded up by some 10 %
    (500, 0.0, 1): (1.4, 0.02, 0.0005, 0.04, 0.42, 0.01),  # 1.24 mm: the hinge take-off
    (1000, 0.0, 1): (0.5, 0.01, 0.0002, 0.02, 0.15, 0.01),
    (2000, 0.0, 1): (0.1, 0.01, 0.0001, 0.01, 0.04, 0.01),
    (500, 4.0, 2): (2.8, 2.7, 0.006, 0.5, 0.8, 1.0),
    (1000, 4.0, 2): (2.6, 2.0, 0.0042, 0.39, 0.66, 1.15),
    (2000, 4.0, 2): (1.35, 1.75, 0.0029, 0.25, 0.36, 1.12),
    (500, 8.0, 2): (4.3, 4.8, 0.009, 0.75, 1.21, 2.2),
    (1000, 8.0, 2): (5.7, 4.1, 0.0085, 0.8, 1.5, 2.41),
    (2000, 8.0, 2): (2.7, 3.4, 0.0051, 0.48, 0.73, 2.6),
}
SEEDS = 3
"""Seeds checked per noisy row (0-2: a subset of the table's 0-19, so within its maxima
by construction unless the method changes)."""


@pytest.fixture(scope="module")
def cmj():
    model = load_countermovement_model("revised")
    problem = OptimalControlProblem.create(model, CountermovementVariables.create())
    control = problem.control(problem.variables.initial)
    return simulate(model, control, initial_state=problem.initial_state)


def _errors(result, rate, noise, plates, seed) -> np.ndarray:
    z, vz = result.cm_position[:, 1], result.cm_velocity[:, 1]
    mass = result.total_mass
    force = result.ground_reaction_force[:, 1]
    if result.heel_force is not None:
        force = force + result.heel_force[:, 1]
    truth = np.array(
        [
            vz[-1] ** 2 / (2 * GRAVITY),
            z[0] - z.min(),
            vz.min(),
            mass * -vz.min(),
            mass * vz[-1],
            np.max(force * vz),
        ]
    )
    trial = simulated_trial(result, rate_hz=rate, noise_n=noise, both_legs=plates == 2, seed=seed)
    m = countermovement_metrics(trial.trial)
    assert m.kind == "cmj"
    got = np.array(
        [
            m.jump_height_impulse_m,
            m.countermovement_depth_m,
            m.peak_negative_velocity_m_s,
            m.braking_impulse_ns,
            m.propulsive_impulse_ns,
            m.peak_power_w,
        ]
    )
    out = np.abs(got - truth)
    out[:2] *= 1000.0
    out[5] *= 100.0 / truth[5]
    return out


@pytest.mark.parametrize("row", sorted(CMJ_ACCURACY))
def test_accuracy_on_the_simulated_countermovement_jump(cmj, row):
    rate, noise, plates = row
    bounds = np.array(CMJ_ACCURACY[row])
    for seed in range(SEEDS if noise else 1):
        errors = _errors(cmj, rate, noise, plates, seed)
        assert np.all(errors <= bounds), (seed, errors, bounds)
