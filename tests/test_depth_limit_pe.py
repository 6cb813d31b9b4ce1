"""The depth limit's second half: the parallel elastic (PE) elements stay slack.

A countermovement that keeps its CM above the limit can still fold the trunk forward
over the hip and store its fall in HAM's PE element. ``FOLD`` is such a jump, found by a
wide CMA-ES search under the CM limit alone (GLU switched off 0.2 s before SOL; apex
1.469 m with 15.5 kN in HAM's PE element); ``SLACK`` is a countermovement that leaves
every PE element slack."""

from __future__ import annotations

import numpy as np
import pytest

import drake_jump
from drake_jump.control.countermovement import CountermovementControl, CountermovementVariables
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.model import physics
from drake_jump.ocp.problem import DEPTH_PENALTY, PE_PENALTY, OptimalControlProblem
from drake_jump.sim.evaluator import DiagramEvaluator

HAM = 5
FOLD = (
    [0.2013, -0.0983, 0.2013, 0.1747, 0.0, 0.2013],
    [0.6978, 0.6985, 0.683, 0.1747, 0.595, 0.5301],
)
SLACK = (
    [0.002578, 0.036389, 0.151916, 0.055280, 0.0, 0.035081],
    [0.494957, 0.452134, 0.478201, 0.132693, 0.344836, 0.391011],
)


def _control(times):
    off, on = (np.asarray(t) for t in times)
    first = min(off.min(), on.min())
    return CountermovementControl.create(off_times=off - first, on_times=on - first)


@pytest.fixture(scope="module")
def model():
    return drake_jump.load_countermovement_model("revised")


@pytest.fixture(scope="module")
def fold(model):
    return drake_jump.simulate(model, _control(FOLD))


def test_largest_pe_force_is_the_largest_of_the_six(model):
    table, const = physics.pack(model.parameters)
    lopt = table[:, physics.LCE_OPT]
    lce_rel = np.full(6, 0.9)
    assert physics.largest_pe_force(lce_rel, table, const) == 0.0  # below every PE slack
    lce_rel[HAM] = 1.6
    expected = physics.pe_force(
        1.6 * lopt[HAM], lopt[HAM], const[physics.R_PE], table[HAM, physics.KPE]
    )
    assert expected > 0
    assert physics.largest_pe_force(lce_rel, table, const) == expected


def test_both_engines_see_the_fold_in_the_pe_element(model, fold):
    peak = fold.summary["peak_pe_force_N"]
    assert peak == pytest.approx(float(fold.pe_force[:, HAM].max()))
    assert peak > 10_000.0  # the fold: HAM's PE element holds over 10 kN
    init = model.equilibrium("standing")
    fast = CompiledEvaluator(model)(_control(FOLD), init)
    slow = DiagramEvaluator(model, track_lowest_cm=True)(_control(FOLD), init)
    # the engines step differently: the largest force over their steps agrees to 1 %
    assert fast.peak_pe_force_N == pytest.approx(peak, rel=0.01)
    assert slow.peak_pe_force_N == pytest.approx(peak, rel=0.01)
    assert DiagramEvaluator(model)(_control(FOLD), init).peak_pe_force_N == 0.0  # untracked


def test_the_depth_limit_prices_the_fold_below_a_slack_countermovement(model, fold):
    init = model.equilibrium("standing")
    fast = CompiledEvaluator(model)
    problem = OptimalControlProblem.create(model, CountermovementVariables.create())
    folded, slack = fast(_control(FOLD), init), fast(_control(SLACK), init)
    assert slack.peak_pe_force_N == 0.0
    assert folded.apex_height_m > slack.apex_height_m + 0.02  # the fold jumps higher ...
    below = max(0.0, problem.minimum_cm_height_m - folded.lowest_cm_height_m)
    assert below < 2e-4  # its CM stays at the limit ...
    assert problem.objective(folded) == pytest.approx(
        folded.apex_height_m - DEPTH_PENALTY * below - PE_PENALTY * folded.peak_pe_force_N,
        abs=1e-12,
    )
    assert problem.objective(folded) < problem.objective(slack) - 1.0  # ... but scores lower
    unlimited = OptimalControlProblem.create(
        model, CountermovementVariables.create(), minimum_cm_height=None
    )
    assert unlimited.objective(folded) == folded.apex_height_m
