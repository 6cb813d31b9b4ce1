"""The jump's gradient (drake_jump.fast.gradient) and the gradient back end.

Gradients are checked against central differences of whole jumps, both at tight
integration tolerances (rtol 1e-10), where the derivative of the discrete jump and the
true derivative agree. The tolerances are written next to each check with their reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import drake_jump
from drake_jump.cli import main
from drake_jump.control.free import FreeStimulationVariables
from drake_jump.control.switch_time import SwitchTimeVariables
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.fast.gradient import GradientEvaluator
from drake_jump.ocp.backends.gradient import GradientRecord
from drake_jump.ocp.checkpoint import read_checkpoint
from drake_jump.ocp.multistart import multistart
from drake_jump.ocp.optimizer import GradientSettings, OptimizerSettings, optimize
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.util.errors import InputError

TIGHT = {"rtol": 1e-10, "atol": 1e-12}
"""Tolerances at which the apex's own integration error (about 1e-10 m) is far below a
central difference's signal over its step (2e-5 s of a switch time: about 1e-4 m)."""


@pytest.fixture(scope="module")
def model():
    return drake_jump.load_model("revised")


def _central(problem, evaluator, x, i, step):
    v = problem.variables
    a, b = x.copy(), x.copy()
    a[i] -= step
    b[i] += step
    fa = problem.objective(evaluator(v.control(a), problem.initial_state))
    fb = problem.objective(evaluator(v.control(b), problem.initial_state))
    return (fb - fa) / (2 * step)


def _check(problem, x, names, relative):
    tight = CompiledEvaluator(problem.model, **TIGHT)
    found = GradientEvaluator(tight)(problem.variables, x, problem.initial_state, problem.objective)
    assert found.outcome.took_off
    all_names = problem.variables.names
    largest = 0.0
    for name in names:
        i = all_names.index(name)
        scale = problem.variables.variables[i].scale
        reference = _central(problem, tight, x, i, 1e-3 * scale)
        if reference == 0.0:  # a level that acts only after take-off: exactly no effect
            assert found.gradient[i] == 0.0, name
            continue
        error = abs(found.gradient[i] - reference) / abs(reference)
        largest = max(largest, error)
        assert error <= relative, (name, found.gradient[i], reference)
    return found, largest


@pytest.mark.heavy
@pytest.mark.parametrize("ramp_rate", [math.inf, 10.0])
def test_switch_time_gradient_equals_central_differences(model, ramp_rate):
    # 1e-3: the largest error of 20 random controls at these tolerances was 1.4e-4
    # (benchmarks/bench_gradient.py); a wrong jump condition at a switch or a wrong
    # take-off correction gives errors of order one
    problem = OptimalControlProblem.create(model, SwitchTimeVariables.create(ramp_rate=ramp_rate))
    rng = np.random.default_rng(3)
    v = problem.variables
    x = np.clip(v.initial + rng.normal(size=v.initial.size) * v.scale, v.lower, v.upper)
    found, _ = _check(problem, x, v.names, 1e-3)
    assert found.whole_jumps == ()


@pytest.mark.heavy
def test_free_form_gradient_of_switch_times_and_levels(model):
    # levels at 1 next to levels at 1 add breakpoints when perturbed (one-sided, at the
    # bound): the steps are split there. 2e-3: the free family's derivative of the
    # discrete jump converges to the true one more slowly (STIM steps at every node);
    # at rtol 1e-10 the largest error seen was 2e-4
    variables = FreeStimulationVariables.create(nodes=4)
    problem = OptimalControlProblem.create(model, variables)
    rng = np.random.default_rng(5)
    v = problem.variables
    x = np.clip(v.initial + rng.normal(size=v.initial.size) * v.scale, v.lower, v.upper)
    names = ["GAS", "VAS", "GLU"] + [n for n in v.names if ".u" in n][::5]
    interior = [n for n in names if v.lower[v.names.index(n)] < x[v.names.index(n)] < 1.0]
    _check(problem, x, interior, 2e-3)


def test_tied_switches_are_differentiated_on_split_steps(model):
    # two MTCs switching at the same time share one breakpoint, which a perturbation of
    # either splits: both controls are replayed on the steps split there (1e-3, as for
    # untied switches; the apex curves strongly near a tie: central differences over
    # 0.2 ms differ from those over 0.02 ms by 0.7 %, so the reference takes 0.02 ms)
    problem = OptimalControlProblem.create(model)
    v = problem.variables
    x = v.initial.copy()
    x[v.names.index("GAS")] = x[v.names.index("SOL")]
    found, _ = _check(problem, x, ["SOL", "GAS", "VAS"], 1e-3)
    assert found.whole_jumps == ()


def test_gradient_of_the_jump_is_the_derivative_of_the_jump_it_scores(model):
    # at the compiled engine's own tolerances the gradient is that of the discrete jump
    # the objective is computed from: along it, a central difference of whole jumps
    # over 0.1 ms changes the objective at the rate of its norm (to 1 %: the adaptive
    # steps of the two jumps differ, about 1e-8 m of apex over 2e-4 m of change)
    problem = OptimalControlProblem.create(model)
    v = problem.variables
    evaluator = CompiledEvaluator(problem.model)
    found = GradientEvaluator(evaluator)(v, v.initial, problem.initial_state, problem.objective)
    direction = found.gradient / found.norm
    step = 1e-4

    def along(s):
        control = v.control(v.initial + s * direction)
        return problem.objective(evaluator(control, problem.initial_state))

    assert (along(step) - along(-step)) / (2 * step) == pytest.approx(found.norm, rel=0.01)


@pytest.mark.heavy
@pytest.mark.parametrize("solver", ["lbfgs", "snopt"])
def test_gradient_back_end_ends_at_a_stationary_point_above_its_start(model, solver):
    problem = OptimalControlProblem.create(model)
    settings = OptimizerSettings(method="gradient", gradient=GradientSettings(solver=solver))
    result = optimize(problem, settings)
    v = problem.variables
    evaluator = CompiledEvaluator(problem.model)
    start = problem.objective(evaluator(v.control(v.initial), problem.initial_state))
    assert result.apex_height_m > start
    # the default optimum and its neighbours (README): a local optimum within 0.5 mm
    assert result.apex_height_m == pytest.approx(1.4365, abs=5e-4)
    found = GradientEvaluator(evaluator)(
        v, result.decision_vector_s, problem.initial_state, problem.objective
    )
    # stationary: per unit of each variable's scale (0.02 s), the apex changes by less
    # than 0.1 mm near the optimum where it changed by 100 mm at the start
    assert np.linalg.norm(found.gradient * v.scale) < 1e-4 * 10
    assert result.evaluations < 300


def test_gradient_back_end_refuses_the_diagram_engine_in_one_line(model):
    problem = OptimalControlProblem.create(model, engine="diagram")
    with pytest.raises(InputError, match="needs the compiled engine") as raised:
        optimize(problem, OptimizerSettings(method="gradient"))
    assert "\n" not in str(raised.value)


def test_unknown_gradient_solver_is_refused():
    with pytest.raises(InputError, match="gradient solver 'newton'"):
        GradientSettings(solver="newton")


@pytest.mark.heavy
def test_multistart_maps_the_default_optimum_and_a_lower_one(model, tmp_path):
    # twelve starts around run A's switch times reach the CMA-ES optimum (1.43652 m,
    # README: VAS first, RF last; two of the twelve end there on this machine, so one
    # start's path may differ on another CPU) and lower local optima; each optimum is
    # stationary (projected gradient under 1 mm per scale) and the table is best first
    problem = OptimalControlProblem.create(model)
    optima = multistart(problem, 12)
    apexes = [o.apex_height_m for o in optima]
    assert apexes == sorted(apexes, reverse=True)
    assert apexes[0] == pytest.approx(1.43652, abs=5e-5)  # the README's optimum, 0.05 mm
    assert optima[0].switch_order[0] == "VAS" and optima[0].switch_order[-1] == "RF"
    assert len(optima) >= 2 and all(o.gradient_norm_m < 1e-3 for o in optima)
    assert sum(o.starts for o in optima) <= 12
    out = tmp_path / "optima.csv"
    assert main(["optimize", "--starts", "2", "--optima", str(out), "--no-progress"]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:2] == ["apex_height_m", "below_best_mm"] and header[-1] == "GLU_s"
    assert main(["optimize", "--starts", "2", "--json", str(tmp_path / "r.json")]) == 2


def test_a_gradient_run_interrupted_and_resumed_ends_where_one_run_ends(model, tmp_path):
    # the solvers are deterministic and replayed from the recorded jumps and gradients:
    # a run stopped by Ctrl-C and resumed from its checkpoint ends at the point and apex
    # of one uninterrupted run, with the same count of evaluations
    problem = OptimalControlProblem.create(model)
    settings = OptimizerSettings(method="gradient", max_evaluations=40)
    whole = optimize(problem, settings)
    path = tmp_path / "run.ckpt"

    def interrupt(entry):
        if entry["generation"] == 8:
            raise KeyboardInterrupt

    cut = optimize(problem, settings, checkpoint=path, callback=interrupt)
    assert cut.status == "interrupted" and cut.evaluations < whole.evaluations
    record = read_checkpoint(path).state.gradient
    assert type(record) is GradientRecord and len(record.gradients) == len(record.cache) >= 8
    resumed = optimize(problem, settings, checkpoint=path, resume=True)
    assert resumed.resumed and resumed.evaluations == whole.evaluations
    np.testing.assert_array_equal(resumed.decision_vector_s, whole.decision_vector_s)
    assert resumed.apex_height_m == whole.apex_height_m


def test_a_stiff_jump_is_differentiated_by_whole_jumps(model):
    # these switch times load the PE elements with 13.6 kN: the steps are limited by the
    # explicit integrator's stability and a replay's quotient is 1159 m/s where the jump's
    # derivative is 0.24 m/s; the gradient is then central differences of whole jumps
    # (1 %: their step, 0.2 ms, against the apex's curvature there)
    problem = OptimalControlProblem.create(model)
    v = problem.variables
    x = np.array([0.1182319, 0.13508, 0.11694162, 0.0869253, 0.07069157])
    evaluator = CompiledEvaluator(problem.model)
    found = GradientEvaluator(evaluator)(v, x, problem.initial_state, problem.objective)
    assert found.outcome.peak_pe_force_N > 10_000
    assert found.whole_jumps == v.names
    i = v.names.index("VAS")
    tight = CompiledEvaluator(problem.model, **TIGHT)
    reference = _central(problem, tight, x, i, 1e-3 * v.scale[i])
    assert found.gradient[i] == pytest.approx(reference, rel=0.01)
