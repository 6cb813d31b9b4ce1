"""Free-form stimulation: the family's STIM and knots, the one-switch control inside it,
the two engines on free controls, its decision variables and its optimisation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drake_jump.analysis.free import (
    node_convergence_figure,
    stimulation_features,
    stimulation_figure,
)
from drake_jump.cli.main import main
from drake_jump.control.free import (
    DEFAULT_INITIAL_SWITCH_TIMES,
    MAX_NODES,
    FreeStimulationControl,
    FreeStimulationVariables,
    stimulation_knots,
)
from drake_jump.control.registry import control_from_dict
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.ocp.optimizer import CmaesSettings, IpoptSettings, OptimizerSettings, optimize
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.sim.evaluator import DiagramEvaluator
from drake_jump.sim.simulation import simulate
from drake_jump.studies.free import level_losses
from drake_jump.util.errors import InputError

STIM0 = [0.05, 0.06, 0.07, 0.08, 0.09, 0.1]


@pytest.fixture(scope="module")
def start(model):
    return model.initial_state(None, None, FreeStimulationControl)


@pytest.fixture(scope="module")
def compiled(model):
    return CompiledEvaluator(model)


def pulse_control(max_rate: float = math.inf) -> FreeStimulationControl:
    """A control far from one switch: intermediate levels, a pulse and early switch-offs."""
    levels = np.ones((6, 8))
    levels[0, 5:] = 0.3  # SOL off early
    levels[3, 2] = 0.0  # RF pulse down
    levels[3, 3] = 0.6
    levels[5, 4:] = [0.8, 0.5, 0.2, 0.0]  # HAM ramps down
    return FreeStimulationControl.create(
        DEFAULT_INITIAL_SWITCH_TIMES, levels, nodes=8, max_rate=max_rate
    )


# ----------------------------------------------------------------------------- STIM


def test_instant_levels_hold_on_their_node_intervals():
    c = FreeStimulationControl.create([0.1] * 6, [[1.0, 0.4, 0.0]] * 6, [0.0, 0.05, 0.08])
    for t, expected in ((0.05, STIM0), (0.11, [1.0] * 6), (0.16, [0.4] * 6), (0.5, [0.0] * 6)):
        np.testing.assert_array_equal(c.stimulation(t, STIM0), expected)
    # a step: before it (no segment started there) the old level, from it the new one
    step = 0.1 + 0.05
    p = c.parameters(STIM0)
    out, phase = np.empty(6), np.zeros(6)
    c.kernel.segment(0.12, p, phase)
    c.kernel.stimulation(step, p, phase, out)
    assert out[0] == 1.0
    np.testing.assert_array_equal(c.stimulation(step, STIM0), [0.4] * 6)
    np.testing.assert_array_equal(c.breakpoints(STIM0), [0.0, 0.1, step, 0.1 + 0.08])


def test_rate_limited_stim_follows_its_levels_at_the_rate():
    rate = 5.0
    c = FreeStimulationControl.create([0.0] * 6, [[1.0, 0.5, 0.5, 1.0]] * 6,
                                      [0.0, 0.1, 0.2, 0.3], max_rate=rate)  # fmt: skip
    t = np.linspace(0.0, 0.6, 6001)
    stim = np.array([c.stimulation(x, STIM0) for x in t])
    slope = np.diff(stim, axis=0) / np.diff(t)[:, None]
    assert np.abs(slope).max() <= rate * (1 + 1e-9)
    assert stim.min() >= 0.0 and stim.max() <= 1.0
    # SOL rises from 0.05 at 5/s: 0.5 at 0.09 s, turns down at 0.1 s (level 0.55), holds
    # 0.5 from 0.11 s, rises at 0.3 s to 1 at 0.4 s
    assert c.stimulation(0.09, STIM0)[0] == pytest.approx(0.5, abs=1e-12)
    assert c.stimulation(0.1, STIM0)[0] == pytest.approx(0.55, abs=1e-12)
    assert c.stimulation(0.2, STIM0)[0] == pytest.approx(0.5, abs=1e-12)
    assert c.stimulation(0.35, STIM0)[0] == pytest.approx(0.75, abs=1e-12)
    assert c.stimulation(0.45, STIM0)[0] == 1.0
    # every kink is a breakpoint: between two of them STIM is linear
    times, values, slopes = stimulation_knots(0.05, 0.0, c.node_times, c.levels[0], rate)
    np.testing.assert_allclose(times, [0.0, 0.1, 0.11, 0.3, 0.4], atol=1e-12)
    assert set(np.round(times, 12)) <= set(np.round(c.breakpoints(STIM0), 12))
    assert slopes == [5.0, -5.0, 0.0, 5.0, 0.0]


@pytest.mark.parametrize("ramp_rate", [math.inf, 5.0])
def test_one_switch_control_is_inside_the_family_exactly(ramp_rate, model, start, compiled):
    """The switch-time control and the free control with every level 1: the same STIM
    and breakpoints, so the same jump to the last bit."""
    one = SwitchTimeControl.create(DEFAULT_INITIAL_SWITCH_TIMES, ramp_rate)
    free = FreeStimulationControl.from_control(one, nodes=20)
    np.testing.assert_array_equal(one.breakpoints(start.stim0), free.breakpoints(start.stim0))
    for t in np.linspace(0.0, 0.4, 97):
        np.testing.assert_array_equal(
            one.stimulation(t, start.stim0), free.stimulation(t, start.stim0)
        )
    a, b = compiled(one, start), compiled(free, start)
    assert a.took_off and b.took_off
    assert a.apex_height_m == b.apex_height_m


@pytest.mark.parametrize("max_rate", [math.inf, 8.0])
def test_diagram_and_compiled_path_agree_on_free_controls(max_rate, model, start, compiled):
    control = pulse_control(max_rate)
    assert len(control.breakpoints(start.stim0)) > 12
    a = compiled(control, start)
    b = DiagramEvaluator(model)(control, start)
    assert a.took_off and b.took_off
    assert abs(a.apex_height_m - b.apex_height_m) < 1e-5  # 0.01 mm
    one = compiled(FreeStimulationControl.one_switch(DEFAULT_INITIAL_SWITCH_TIMES, max_rate), start)
    assert abs(a.apex_height_m - one.apex_height_m) > 1e-3  # a different jump


def test_control_round_trips_through_its_mapping():
    c = pulse_control(7.0)
    back = control_from_dict(c.to_dict())
    assert back == c
    inf = control_from_dict(pulse_control().to_dict())
    assert math.isinf(inf.max_rate)


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"nodes": 0}, "nodes: must be >= 1"),
        ({"nodes": MAX_NODES + 1}, f"at most {MAX_NODES}"),
        ({"levels": 1.2}, "level 1 of SOL: must lie in [0, 1], got 1.2"),
        ({"levels": -0.1}, "must lie in [0, 1]"),
        ({"max_rate": 0.0}, "maximal rate dSTIM/dt: must be > 0"),
        ({"max_rate": -3}, "maximal rate dSTIM/dt: must be > 0"),
        ({"node_times": [0.0, 0.02, 0.02]}, "node times: must increase strictly"),
        ({"node_times": [0.0, 0.05, 0.03]}, "node times: must increase strictly"),
        ({"node_times": [0.01, 0.05]}, "the first is the switch"),
        ({"levels": [[1.0, 1.0]] * 5}, "expected 6 lists"),
    ],
)
def test_bad_free_controls_are_one_line_errors(kwargs, message):
    kwargs = {"levels": 1.0, "nodes": 3, **kwargs}
    if "node_times" in kwargs:
        kwargs.pop("nodes")
        kwargs["levels"] = 1.0 if kwargs["levels"] == 1.0 else kwargs["levels"]
    with pytest.raises(InputError) as err:
        FreeStimulationControl.create([0.0] * 6, **kwargs)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"nodes": 0}, "nodes: must be >= 1"),
        ({"max_rate": 0}, "must be > 0"),
        ({"initial_levels": 2.0}, "must lie in [0, 1]"),
        ({"minimum_stimulation": 1.5}, "minimum stimulation"),
        ({"node_times": [0.0, 0.1, 0.1]}, "must increase strictly"),
        ({"bounds": {"XYZ.u1": (0, 1)}}, "unknown variable"),
    ],
)
def test_bad_free_variables_are_one_line_errors(kwargs, message):
    with pytest.raises(InputError) as err:
        FreeStimulationVariables.create(**kwargs)
    assert message in str(err.value)


# ----------------------------------------------------------------------------- variables


def test_variables_map_vectors_to_controls_and_back():
    v = FreeStimulationVariables.create(nodes=4, max_rate=6.0)
    assert len(v.names) == 5 + 6 * 4
    assert v.names[:5] == ("SOL", "GAS", "VAS", "RF", "GLU") and v.names[5] == "SOL.u0"
    x = v.initial.copy()
    x[5 + 3 * 4 + 2] = 0.25  # RF.u2
    c = v.control(x)
    assert c.levels[3][2] == 0.25 and c.max_rate == 6.0
    assert min(c.switch_times) == 0.0
    np.testing.assert_allclose(v.decision_vector(c), x)
    one = SwitchTimeControl.create(DEFAULT_INITIAL_SWITCH_TIMES, 6.0)
    np.testing.assert_allclose(v.decision_vector(one), v.initial)
    around = FreeStimulationVariables.around(one, nodes=4)
    assert around.max_rate == 6.0 and np.all(around.initial[5:] == 1.0)


# ----------------------------------------------------------------------------- optimisation


@pytest.fixture(scope="module")
def bang_bang_apex(compiled, start):
    """m: the apex of the bang-bang optimum (the default warm start)."""
    return compiled(SwitchTimeControl.create(DEFAULT_INITIAL_SWITCH_TIMES), start).apex_height_m


@pytest.mark.parametrize("method", ["cmaes", "ipopt"])
def test_free_optimisation_improves_on_a_warm_start_and_never_ends_below_it(
    method, model, compiled, bang_bang_apex
):
    """Warm started at a one-switch control that is not optimal (published run A's
    switch times, 2 cm below the bang-bang optimum), a small budget: whatever the back
    end, the free-form result improves on its start, and is a free control."""
    run_a = SwitchTimeControl.create([0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
    variables = FreeStimulationVariables.around(run_a, nodes=2)
    problem = OptimalControlProblem.create(model, variables)
    start = problem.objective(compiled(problem.control(variables.initial), problem.initial_state))
    assert start < bang_bang_apex - 0.01
    settings = OptimizerSettings(method=method, max_evaluations=80, cmaes=CmaesSettings(popsize=8))
    result = optimize(problem, settings)
    assert result.evaluations <= 80
    # the start is evaluated and the best evaluated point returned: never below it
    assert result.apex_height_m >= start
    # and it is improved on: in 80 evaluations CMA-ES gained 20 mm and IPOPT (one
    # finite-difference gradient, then its first steps) 0.3 mm; 0.1 mm is ten times
    # the engines' agreement, far above round-off
    assert result.apex_height_m > start + 1e-4
    assert isinstance(result.control, FreeStimulationControl)
    assert result.describe()["control"]["family"] == "free"


def test_ipopt_resumes_to_the_result_of_an_uninterrupted_run(model, tmp_path):
    """Interrupted after its second gradient, an IPOPT run resumes (replayed from its
    recorded jumps) to the result of a run that was not."""
    variables = FreeStimulationVariables.create(nodes=1, max_rate=8.0)
    problem = OptimalControlProblem.create(model, variables)
    settings = OptimizerSettings(method="ipopt", max_evaluations=60)
    whole = optimize(problem, settings)
    path = tmp_path / "run.ckpt"

    def interrupt(entry):
        if entry["generation"] == 2:
            raise KeyboardInterrupt

    cut = optimize(problem, settings, checkpoint=path, callback=interrupt)
    assert cut.status == "interrupted" and cut.evaluations < whole.evaluations
    resumed = optimize(problem, settings, checkpoint=path, resume=True)
    assert resumed.resumed
    assert resumed.evaluations == whole.evaluations
    assert resumed.apex_height_m == whole.apex_height_m
    np.testing.assert_array_equal(resumed.decision_vector_s, whole.decision_vector_s)


def test_other_back_ends_keep_their_settings_description():
    """The IPOPT settings are part of an ``ipopt`` run only: the fingerprints of the
    other back ends' runs and checkpoints stay what they were."""
    assert "ipopt" not in OptimizerSettings().describe()
    assert "ipopt" not in OptimizerSettings(method="cmaes+nlopt").as_dict()
    assert "ipopt" in OptimizerSettings(method="ipopt").describe()
    with pytest.raises(InputError, match="fd_step"):
        OptimizerSettings(method="ipopt", ipopt=IpoptSettings(fd_step=0.0))


def test_cli_optimizes_the_free_family(tmp_path, capsys):
    out = tmp_path / "free.json"
    argv = ["optimize", "--control", "free", "--nodes", "2", "--max-rate", "10",
            "--max-evaluations", "17", "--popsize", "8", "--no-progress",
            "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    record = json.loads(out.read_text())
    control = control_from_dict(record["control"])
    assert isinstance(control, FreeStimulationControl)
    assert control.nodes == 2 and control.max_rate == 10.0
    assert "levels SOL" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--nodes", "0"], "--nodes: must be >= 1"),
        (["simulate", "--levels", "1,1.5"], "must lie in [0, 1], got 1.5"),
        (["simulate", "--max-rate", "0"], "--max-rate: must be > 0"),
        (["simulate", "--max-rate", "-2"], "--max-rate: must be > 0"),
        (["simulate", "--node-times", "0,0.1,0.05", "--levels", "1,1,1"], "increase strictly"),
        (["optimize", "--nodes", "0"], "--nodes: must be >= 1"),
        (["optimize", "--max-rate", "0"], "--max-rate: must be > 0"),
        (["optimize", "--node-times", "0,0.1,0.1"], "increase strictly"),
        (["simulate", "--drop-rate", "5"], "option of --control countermovement"),
    ],
)
def test_cli_bad_free_input_is_one_line_and_exit_2(argv, message, capsys):
    command, *rest = argv
    try:
        code = main([command, "--control", "free", *rest])
    except SystemExit as exit:  # argparse's own errors
        code = exit.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err
    assert len(err.splitlines()) == 1


# ----------------------------------------------------------------------------- analysis


def test_features_and_figures_of_a_free_jump(model, tmp_path):
    """An RF switched off early and a HAM dip are told from one switch; the figures are
    written."""
    nodes = 14  # 20 ms each
    levels = np.ones((6, nodes))
    levels[3, 7:] = 0.0  # RF off 140 ms after its switch (0.25 s, before take-off)
    levels[5, 3:5] = 0.6  # HAM dips for 40 ms
    free = FreeStimulationControl.create(DEFAULT_INITIAL_SWITCH_TIMES, levels, nodes=nodes)
    jump = simulate(model, free)
    one = simulate(model, SwitchTimeControl.create(DEFAULT_INITIAL_SWITCH_TIMES))
    features = stimulation_features(jump)
    assert features["SOL"] == features["VAS"] == "one switch"
    assert "early switch-off" in features["RF"] and "down to 0.00" in features["RF"]
    assert "1 dip" in features["HAM"] and "down to 0.60" in features["HAM"]
    assert stimulation_features(one) == {m: "one switch" for m in features}
    assert stimulation_figure(jump, one, tmp_path / "stim.png").stat().st_size > 10_000
    path = node_convergence_figure([5, 10, 20], [0.0, 0.1, 0.2], tmp_path / "nodes.png")
    assert path.stat().st_size > 5_000


def test_level_losses_at_the_one_switch_optimum(model):
    """At the bang-bang optimum, lowering one node's level of VAS or RF costs height (the
    levels sit on their upper bound for a reason); nodes after take-off are not probed."""
    one = FreeStimulationControl.one_switch(DEFAULT_INITIAL_SWITCH_TIMES, nodes=4)
    jump = simulate(model, one)
    losses = level_losses(model, jump)
    assert set(losses) == {"SOL", "GAS", "VAS", "RF", "GLU", "HAM"}
    assert losses["VAS"][0] > 0.005 and losses["RF"][0] > 0.005
    takeoff_ms = jump.summary["takeoff_time_s"] * 1000.0
    for i, (_, node_ms) in enumerate(losses.values()):
        assert node_ms + one.switch_times[i] * 1000.0 < takeoff_ms


def test_cli_warm_start_from_a_result_file(tmp_path):
    """A one-switch jump's result file starts a free optimisation: its switch times, its
    ramp rate as the rate limit, and a result never below it."""
    start = tmp_path / "one.json"
    times = ",".join(f"{t:g}" for t in DEFAULT_INITIAL_SWITCH_TIMES)
    assert (
        main(["simulate", "--switch-times", times, "--ramp-rate", "6", "--json", str(start)]) == 0
    )
    out = tmp_path / "free.json"
    argv = ["optimize", "--control", "free", "--warm-start", str(start), "--nodes", "2",
            "--max-evaluations", "9", "--popsize", "8", "--no-progress",
            "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    one, free = json.loads(start.read_text()), json.loads(out.read_text())
    assert free["control"]["max_rate_per_s"] == 6.0
    initial = free["optimization"]["variables"]["free"]["SOL"]["initial_s"]
    assert initial == pytest.approx(DEFAULT_INITIAL_SWITCH_TIMES[0], abs=1e-6)  # %g above
    assert free["apex_height_m"] >= one["apex_height_m"] - 5e-5
