"""Countermovement jumps: the stimulation, its controller, the Diagram
simulation with exact switches, the energy balance, and the compiled fast path."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from drake_jump.control import countermovement as family
from drake_jump.control.countermovement import (
    NO_TAKEOFF_PENALTY_M,
    CountermovementControl,
    CountermovementVariables,
)
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.model import physics
from drake_jump.ocp.optimizer import CmaesSettings, OptimizerSettings, optimize
from drake_jump.ocp.parallel import PopulationEvaluator
from drake_jump.ocp.problem import (
    DEPTH_PENALTY,
    PE_PENALTY,
    OptimalControlProblem,
    constrained_apex,
)
from drake_jump.ocp.records import result_record, simulate_optimum
from drake_jump.sim.evaluator import DiagramEvaluator
from drake_jump.sim.model import load_countermovement_model, load_model
from drake_jump.sim.simulation import simulate
from drake_jump.sim.summary import lowest_cm
from drake_jump.studies.format import builtin_study, study_from_dict
from drake_jump.util.errors import InputError

N = physics.N_MUSCLES
HOLD, DROP, RISE = family.PHASE_HOLD, family.PHASE_DROP, family.PHASE_RISE

PLAIN_CMJ = ([0.0] * 6, [0.25] * 6)
"""s: every MTC off at 0 and on at 0.25 s: a (poor but) complete countermovement jump."""
COUNTERMOVEMENT_OPTIMIZE_JSON_KEYS = {
    "active_state_at_lowest_cm", "active_state_at_start_of_shortening", "apex_height_m",
    "ce_work_J", "control", "countermovement_depth_m", "effective_energy_gain_J",
    "efficacy_ratio", "energy_balance_residual_J", "heel_contact", "heel_off_time_s",
    "heel_work_J", "initial_cm_height_m", "initial_heel_force_N", "initial_state", "jump",
    "lowest_cm_height_m", "lowest_cm_time_s", "manipulations", "model", "mtc_work_J",
    "optimization", "parameters", "peak_heel_force_N", "peak_vertical_grf_N",
    "peak_vertical_grf_body_weights", "provenance", "ramp_rate_per_s", "rise_m", "se_work_J",
    "start_of_shortening_s", "stim0", "switch_times_s", "takeoff_cm_height_m",
    "takeoff_horizontal_velocity_m_s", "takeoff_joint_angles_deg", "takeoff_time_s",
    "takeoff_vertical_velocity_m_s", "took_off", "total_mtc_work_J", "version",
}  # fmt: skip
"""The keys of ``drake-jump countermovement optimize --json`` (drake_jump 0.1.0)."""
COUNTERMOVEMENT_OPTIMIZATION_KEYS = {
    "backend", "control", "decision_vector_s", "engine", "engine_apex_height_m",
    "evaluations", "failed_evaluations", "fingerprint", "generations", "history", "method",
    "minimum_cm_height_m", "resumed", "status", "stop_reason", "variables", "wall_time_s",
}  # fmt: skip
"""The keys of its ``optimization``."""


@pytest.fixture(scope="module")
def cmj_model():
    return load_countermovement_model("revised")


@pytest.fixture(scope="module")
def cmj(cmj_model):
    return simulate(cmj_model, CountermovementControl.create(*PLAIN_CMJ))


def _stim(t, stim0, low, off, on, drop, rise, phase=None):
    out = np.empty(N)
    phase = np.zeros(N) if phase is None else np.asarray(phase, float)
    control = CountermovementControl.create(
        [off] * N, [on] * N, drop_rate=drop, rise_rate=rise, minimum_stimulation=low
    )
    family.stimulation_kernel(t, control.parameters(np.full(N, stim0)), phase, out)
    return out[0]


# ----------------------------------------------------------------------------- STIM


def test_instant_countermovement_stimulation():
    assert _stim(0.10, 0.05, 0.0, 0.1, 0.3, math.inf, math.inf) == 0.05  # at t_off: not yet
    assert _stim(0.1001, 0.05, 0.0, 0.1, 0.3, math.inf, math.inf) == 0.0
    assert _stim(0.30, 0.05, 0.0, 0.1, 0.3, math.inf, math.inf) == 0.0
    assert _stim(0.3001, 0.05, 0.0, 0.1, 0.3, math.inf, math.inf) == 1.0
    # forced phases: a loop stopped exactly at a switch applies it to the next steps
    assert _stim(0.10, 0.05, 0.0, 0.1, 0.3, math.inf, math.inf, [DROP] * N) == 0.0
    assert _stim(0.30, 0.05, 0.0, 0.1, 0.3, math.inf, math.inf, [RISE] * N) == 1.0


def test_ramped_countermovement_stimulation():
    s0, low, off, on, r = 0.05, 0.01, 0.1, 0.3, 0.2  # 1/s: the drop takes 0.2 s
    assert _stim(0.15, s0, low, off, on, r, 5.0) == pytest.approx(s0 - r * 0.05)
    assert _stim(0.29, s0, low, off, on, r, 5.0) == pytest.approx(s0 - r * 0.19)
    # the rise starts from the level the drop had reached at the switch-on
    reached = s0 - r * (on - off)
    assert _stim(0.35, s0, low, off, on, r, 5.0) == pytest.approx(reached + 5.0 * 0.05)
    assert _stim(0.60, s0, low, off, on, r, 5.0) == 1.0
    # a drop that reaches the minimum stays there
    assert _stim(0.29, s0, low, off, on, 1.0, 5.0) == pytest.approx(low)
    # a minimum above STIM0 is approached from below
    assert _stim(0.2, 0.01, 0.05, off, on, 0.2, 5.0) == pytest.approx(0.01 + 0.2 * 0.1)


def test_switch_on_level_is_continuous_in_the_times():
    """An instant drop at t_on == t_off still drops: the level at the switch-on is
    continuous as t_on approaches t_off (a ramped rise starts from the minimum)."""
    at = _stim(0.35, 0.05, 0.0, 0.3, 0.3, math.inf, 2.0)
    after = _stim(0.35, 0.05, 0.0, 0.3, 0.3 + 1e-9, math.inf, 2.0)
    assert at == pytest.approx(after, abs=1e-8)
    assert at == pytest.approx(2.0 * 0.05)


def test_control_validation():
    with pytest.raises(
        InputError,
        match="inconsistent times of VAS: switch-on at 0.1 s is before its switch-off at 0.2 s",
    ):
        CountermovementControl.create([0.0, 0.0, 0.2, 0.0, 0.0, 0.0], [0.1] * 6)
    with pytest.raises(InputError, match="switch-off time of SOL: must be >= 0 s"):
        CountermovementControl.create([-0.1] + [0.0] * 5, [0.1] * 6)
    with pytest.raises(InputError, match="expected 6 values"):
        CountermovementControl.create([0.0] * 5, [0.1] * 6)
    with pytest.raises(InputError, match="ramp rate"):
        CountermovementControl.create([0.0] * 6, [0.1] * 6, drop_rate=0.0)
    with pytest.raises(InputError, match="minimum stimulation of SOL: must lie in"):
        CountermovementControl.create([0.0] * 6, [0.1] * 6, minimum_stimulation=1.5)
    with pytest.raises(InputError, match="expected 12 values"):
        CountermovementControl.from_vector([0.1] * 6)
    c = CountermovementControl.create(
        {m: 0.0 for m in ("SOL", "GAS", "VAS", "RF", "GLU", "HAM")}, [0.1] * 6, drop_rate=4.0
    )
    assert c.rise_rate == 4.0  # one dSTIM/dt unless told otherwise
    assert np.array_equal(
        CountermovementControl.from_vector(c.vector(), drop_rate=4.0).vector(), c.vector()
    )


def test_controller_ports_and_parameters(cmj_model):
    jumper, _, _ = cmj_model.jumper_for(CountermovementControl)
    controller = jumper.controller
    assert controller.get_name() == "controller"
    assert controller.num_input_ports() == 0
    assert [
        (controller.get_output_port(i).get_name(), controller.get_output_port(i).size())
        for i in range(controller.num_output_ports())
    ] == [("stimulation", 6)]
    # the control's parameter vector and the phase of its segment
    context = controller.CreateDefaultContext()
    assert context.num_numeric_parameter_groups() == 2
    assert context.get_numeric_parameter(0).size() == family.N_PARAMETERS
    assert context.get_numeric_parameter(1).size() == N


# ----------------------------------------------------------------------------- simulation


def test_simulation_stops_exactly_at_each_switch(cmj_model):
    """A step ends exactly at every switch time (a sample lies there), the sample before
    it has the old level and the one there, recorded as the next step starts, the new
    level: no step straddles a switch."""
    control = CountermovementControl.create(
        [0.02, 0.03, 0.0, 0.05, 0.04, 0.01], [0.27, 0.26, 0.25, 0.28, 0.24, 0.23]
    )
    result = simulate(cmj_model, control)
    stim0 = np.asarray(result.initial_state.stim0)
    for i in range(N):
        for t_switch, before, after in (
            (control.off_times[i], stim0[i], 0.0),
            (control.on_times[i], 0.0, 1.0),
        ):
            if t_switch == 0.0:
                continue
            k = int(np.flatnonzero(result.time == t_switch)[0])
            assert result.stim[k - 1, i] == pytest.approx(before)
            assert result.stim[k, i] == pytest.approx(after)
    assert result.summary["control"]["on_times_s"]["HAM"] == 0.23


def test_countermovement_sinks_then_takes_off_with_heel_lifting_first(cmj):
    s = cmj.summary
    k, t_low, z_low = lowest_cm(cmj)
    assert s["lowest_cm_height_m"] == z_low < cmj.cm_position[0, 1] - 0.05  # a real dip
    assert 0.0 < t_low < s["takeoff_time_s"]
    assert s["countermovement_depth_m"] == pytest.approx(cmj.cm_position[0, 1] - z_low)
    assert s["heel_off_time_s"] is not None and s["heel_off_time_s"] < s["takeoff_time_s"]
    assert cmj.heel_force[-1, 1] == 0.0  # the heel is off the floor at take-off
    total_vertical = cmj.ground_reaction_force[:, 1] + cmj.heel_force[:, 1]
    assert total_vertical[:-1].min() > 0.0 and abs(total_vertical[-1]) < 1.0
    assert s["apex_height_m"] > s["initial_cm_height_m"]


def test_energy_balance_of_a_countermovement_jump(cmj):
    """Acceptance: change of total mechanical energy == MTC work + heel work,
    within 0.5 % of the MTC work, at take-off and all along the jump."""
    total_work = cmj.mtc_work[-1].sum()
    assert total_work > 100.0
    residual = (cmj.total_energy - cmj.total_energy[0]) - cmj.external_work
    assert abs(residual[-1]) < 0.005 * total_work
    assert np.abs(residual).max() < 0.005 * total_work
    assert cmj.summary["energy_balance_residual_J"] == pytest.approx(residual[-1])
    # the heel did work (its spring and damper), and it is accounted for
    assert cmj.heel_work.min() < -0.05
    assert cmj.summary["heel_work_J"] == pytest.approx(cmj.heel_work[-1])


@pytest.mark.parametrize("rate", [math.inf, 5.0])
def test_compiled_countermovement_agrees_with_the_diagram(cmj_model, rate):
    """The compiled path (skeleton and heel kinematics from the plant's symbolic form)
    and the Diagram at tight accuracy: apex within 0.01 mm, take-off time within
    0.01 ms, each MTC's work and the heel's work within 0.01 J."""
    init = cmj_model.equilibrium("standing")
    times = np.concatenate(PLAIN_CMJ)
    control = CountermovementControl.from_vector(times, drop_rate=rate)
    diagram = simulate(cmj_model, control, accuracy=1e-7)
    fast = CompiledEvaluator(cmj_model).takeoff(control, init)
    assert fast.took_off
    assert fast.apex_height_m == pytest.approx(diagram.summary["apex_height_m"], abs=1e-5)
    assert fast.time_s == pytest.approx(diagram.summary["takeoff_time_s"], abs=1e-5)
    np.testing.assert_allclose(fast.mtc_work_J, diagram.mtc_work[-1], atol=0.01)
    assert fast.heel_work_J == pytest.approx(diagram.heel_work[-1], abs=0.01)


def test_diagram_evaluator_matches_the_logged_simulation(cmj_model, cmj):
    evaluator = DiagramEvaluator(cmj_model)
    outcome = evaluator(CountermovementControl.create(*PLAIN_CMJ), cmj.initial_state)
    assert outcome.took_off
    assert outcome.apex_height_m == pytest.approx(cmj.summary["apex_height_m"], abs=1e-9)


# ----------------------------------------------------------------------------- optimisation


def test_variables_round_trip_and_keep_every_switch_on_after_its_switch_off():
    """The decision vector: free switch-off times (GAS, GLU) and six switch-on times on a
    clock on which SOL switches off at 0.3 s; every vector in the bounds is a valid
    control (a switch-on before its switch-off means no drop), and a control maps back
    to its vector."""
    v = CountermovementVariables.create()
    assert v.names == (
        "GAS.off", "GLU.off", "SOL.on", "GAS.on", "VAS.on", "RF.on", "GLU.on", "HAM.on"
    )  # fmt: skip
    assert v.free_off == ("GAS", "GLU") and v.reference_muscle == "SOL"
    own_on = [v.names.index(f"{m}.on") for m in v.free_off]
    rng = np.random.default_rng(0)
    for _ in range(50):
        x = rng.uniform(v.lower, v.upper)
        times = v.simulated_switch_times(x)
        assert np.all(times[N:] >= times[:N]) and times[:N].min() == 0.0
        control = v.control(x)
        assert np.array_equal(control.vector(), times)
        CountermovementControl.create(control.off_times, control.on_times)  # valid
        # VAS, RF and HAM switch off with SOL (or at their switch-on, if that is earlier)
        raw = v.switch_times(x)
        for m in ("VAS", "RF", "HAM"):
            i = family.MUSCLES.index(m)
            assert raw[i] == min(v.reference_off_s, raw[N + i])
        if np.all(raw[N:] >= v.reference_off_s) and np.all(x[:2] <= x[own_on]):
            np.testing.assert_allclose(v.decision_vector(control), x, atol=1e-12)
    # any clock: the initial times are shifted so that SOL switches off at 0.3 s
    shifted = CountermovementVariables.create(
        initial_off_s=[0.1, 0.12, 0.1, 0.1, 0.08, 0.1], initial_on_s=[0.5] * 6
    )
    np.testing.assert_allclose(shifted.initial, [0.32, 0.28] + [0.7] * 6, atol=1e-12)
    with pytest.raises(InputError, match="unknown variable 'VAS.off'"):
        CountermovementVariables.create(bounds={"VAS.off": (0.0, 0.1)})
    with pytest.raises(InputError, match="bounds of GAS.on are inverted"):
        CountermovementVariables.create(bounds={"GAS.on": (0.3, 0.1)})
    with pytest.raises(InputError, match=r"initial value of GAS.off \(0.8 s\) lies outside"):
        CountermovementVariables.create(initial_off_s=[0.0, 0.5, 0, 0, 0, 0])
    with pytest.raises(InputError, match="free switch-off times: unknown muscle 'TA'"):
        CountermovementVariables.create(free_off=["TA"])
    everyone = CountermovementVariables.create(free_off=family.MUSCLES, reference_muscle="HAM")
    assert len(everyone.names) == 11 and "HAM.off" not in everyone.names


def test_the_default_start_is_a_countermovement_within_the_depth_limit(cmj_model):
    """The default initial values are an optimum (the study's at dSTIM/dt inf): a jump
    that takes off, sinks to the depth limit but not beyond it by more than 0.1 mm, and
    beats the plain countermovement of the command line."""
    problem = OptimalControlProblem.create(cmj_model, CountermovementVariables.create())
    v = problem.variables
    evaluate = CompiledEvaluator(cmj_model)
    start = evaluate(problem.control(v.initial), problem.initial_state)
    assert start.took_off
    assert abs(start.lowest_cm_height_m - problem.minimum_cm_height_m) < 1e-3
    assert problem.objective(start) > start.apex_height_m - 1e-3
    plain = evaluate(CountermovementControl.create(*PLAIN_CMJ), problem.initial_state)
    assert problem.objective(start) > problem.objective(plain)


def test_tied_switch_offs_change_nothing_in_standing(cmj_model):
    """The MTCs whose switch-off is tied to SOL's are those without stimulation in
    standing (a switch-off to the minimum level changes nothing for them), and those
    with a free one are stimulated."""
    stim0 = dict(zip(family.MUSCLES, cmj_model.equilibrium("standing").stim0, strict=True))
    v = CountermovementVariables.create()
    for m in family.MUSCLES:
        if m in v.free_off or m == v.reference_muscle:
            assert stim0[m] > 0.01, m
        else:
            assert stim0[m] < 1e-6, m


def test_population_evaluator_takes_eight_variables(cmj_model):
    variables = CountermovementVariables.create(drop_rate=5.0)
    problem = OptimalControlProblem.create(cmj_model, variables)
    spec = problem.spec()
    assert spec.variables.family is CountermovementControl and spec.size == 8
    control = CountermovementControl.create(*PLAIN_CMJ, drop_rate=5.0)
    x = variables.decision_vector(control)
    np.testing.assert_allclose(variables.control(x).vector(), control.vector(), atol=1e-15)
    control = variables.control(x)
    with PopulationEvaluator(spec) as evaluate:
        (outcome,) = evaluate(x[np.newaxis])
        with pytest.raises(InputError, match=r"expected \(n, 8\)"):
            evaluate(np.zeros((1, 6)))
    direct = CompiledEvaluator(cmj_model)(control, problem.initial_state)
    assert outcome == direct


def test_a_jump_that_never_leaves_the_floor_scores_below_standing(cmj_model):
    """Standing still must not beat jumping: the objective puts a jump without take-off
    below the CM height where it ended."""
    init = cmj_model.equilibrium("standing")
    standing_cm = cmj_model.cm_height(init.posture_phi)
    problem = OptimalControlProblem.create(cmj_model, CountermovementVariables.create())
    never = CountermovementControl.create([5.0] * 6, [5.0] * 6)  # the model stands
    outcome = CompiledEvaluator(cmj_model, max_time=0.3)(never, init)
    assert not outcome.took_off and outcome.takeoff_time_s == math.inf
    assert problem.objective(outcome) == pytest.approx(standing_cm - NO_TAKEOFF_PENALTY_M, abs=1e-6)


def test_optimiser_improves_on_its_initial_countermovement(cmj_model):
    """Two CMA-ES generations on the compiled path from a plain countermovement: the best
    candidate beats the initial guess, respects its bounds, and the Diagram re-simulation
    gives the same apex."""
    plain = CountermovementVariables.create(initial_off_s=0.0, initial_on_s=PLAIN_CMJ[1])
    problem = OptimalControlProblem.create(cmj_model, plain)
    v = problem.variables
    initial = problem.objective(
        CompiledEvaluator(cmj_model)(problem.control(v.initial), problem.initial_state)
    )
    # the start, then two generations of 8
    settings = OptimizerSettings(seed=3, max_evaluations=17, cmaes=CmaesSettings(popsize=8))
    result = optimize(problem, settings)
    assert result.evaluations == 17
    assert result.apex_height_m > initial
    x = result.decision_vector_s
    assert np.all(x >= v.lower) and np.all(x <= v.upper)
    assert result.control == problem.control(x)
    jump = simulate_optimum(result)
    record = result_record(result, command="test", jump=jump)
    seen = constrained_apex(
        jump.summary["apex_height_m"],
        jump.summary["lowest_cm_height_m"],
        problem.minimum_cm_height_m,
        jump.summary["peak_pe_force_N"],
    )
    assert seen == pytest.approx(result.apex_height_m, abs=1e-4)
    assert record["optimization"]["control"]["on_times_s"]["SOL"] == pytest.approx(
        result.switch_times_s[N]
    )
    assert record["provenance"]["command"] == "test"
    assert COUNTERMOVEMENT_OPTIMIZE_JSON_KEYS <= set(record)
    assert COUNTERMOVEMENT_OPTIMIZATION_KEYS <= set(record["optimization"])


def test_two_seeds_agree_on_a_small_countermovement_problem(cmj_model):
    """Two seeds of CMA-ES reach the same optimum (within 0.5 mm, the study's criterion)
    on a cheap case: the study's start at dSTIM/dt inf with two switch-on times free
    within 15 ms and the other variables within 0.5 ms."""
    study = builtin_study("countermovement")
    (options,) = [c.control.options for c in study.conditions if c.name == "CMJ_inf"]
    start = CountermovementVariables.create(**options)
    half = {name: 0.015 if name in ("VAS.on", "GLU.on") else 0.0005 for name in start.names}
    bounds = {
        n: (x - half[n], x + half[n]) for n, x in zip(start.names, start.initial, strict=True)
    }
    variables = CountermovementVariables.create(**options, bounds=bounds)
    problem = OptimalControlProblem.create(cmj_model, variables)
    initial = problem.objective(
        CompiledEvaluator(cmj_model)(problem.control(variables.initial), problem.initial_state)
    )
    found = []
    for seed in (0, 1):
        settings = OptimizerSettings(seed=seed, max_evaluations=160, cmaes=CmaesSettings(popsize=8))
        found.append(optimize(problem, settings).apex_height_m)
    assert min(found) >= initial
    assert abs(found[0] - found[1]) < 0.5e-3


# ----------------------------------------------------------------------------- CLI and study


def test_cli_simulates_a_countermovement_jump(tmp_path, capsys):
    import json

    from drake_jump.cli import main

    out = tmp_path / "cmj.json"
    rc = main(
        [
            "countermovement",
            "simulate",
            "--off-times",
            "0,0,0,0,0,0",
            "--on-times",
            "0.25,0.25,0.25,0.25,0.25,0.25",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    record = json.loads(out.read_text())
    assert record["jump"] == "countermovement" and record["heel_contact"] is True
    assert record["lowest_cm_height_m"] < record["initial_cm_height_m"]
    assert "lowest CM" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (
            ["--off-times", "0,0,0.3,0,0,0", "--on-times", "0.25,0.25,0.25,0.25,0.25,0.25"],
            "inconsistent times of VAS: switch-on at 0.25 s is before its switch-off at 0.3 s",
        ),
        (
            [
                "--off-times",
                "0,0,0,0,0,0",
                "--on-times",
                "0.25,0.25,0.25,0.25,0.25,0.25",
                "--posture",
                "2.7035,1.2,1.35,1.2",
            ],
            "no static equilibrium in explicit posture .*: the CM is in front of the toe",
        ),
        (
            [
                "--off-times",
                "0,0,0,0,0,0",
                "--on-times",
                "0.25,0.25,0.25,0.25,0.25,0.25",
                "--posture",
                "2.76,1.4312,1.6057,1.5010",
            ],
            "no static equilibrium .*: its heel is .* mm below the floor",
        ),
    ],
)
def test_cli_bad_countermovement_input_exits_2(arguments, message, capsys):
    import re

    from drake_jump.cli import main

    assert main(["countermovement", "simulate", *arguments]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(message, err), err


@pytest.mark.heavy
def test_countermovement_study_runs_from_the_cli_in_fast_mode(tmp_path, monkeypatch, capsys):
    """The built-in study end to end, in fast mode (DRAKE_JUMP_FAST=1): its folder, its
    numbers and their consistency (not their values: the budgets are tiny)."""
    import json

    from drake_jump.cli import main
    from drake_jump.model.skeleton import GRAVITY
    from drake_jump.studies.format import builtin_study

    monkeypatch.setenv("DRAKE_JUMP_FAST", "1")
    out = tmp_path / "study"  # the built-in study of drake-jump study
    assert main(["study", "countermovement", "--out", str(out), "--workers", "1"]) == 0
    effect = "comparisons/countermovement_effect"
    for name in (
        "index.md",
        "study.json",
        "summary.csv",
        f"{effect}.png",
        f"{effect}_propulsion_mtc_work_J.png",
        f"{effect}_active_state_at_start_of_shortening.png",
        f"{effect}/inf/index.md",
        f"{effect}/5/muscles.png",
        "conditions/CMJ_inf.json",
    ):
        assert (out / name).is_file(), name
    summary = json.loads((out / "study.json").read_text())
    fast = builtin_study("countermovement").optimizer_settings(fast=True)
    assert summary["optimizer"]["max_evaluations"] == fast.max_evaluations
    (comparison,) = summary["comparisons"]
    assert [c["x"] for c in comparison["pairs"]] == ["inf", 10.0, 5.0, 2.5]
    rested = 0
    for c in comparison["pairs"]:
        cmj, sj = (summary["conditions"][c[k]] for k in ("condition", "baseline"))
        assert c["values"]["apex_height_m"]["difference"] == pytest.approx(
            cmj["apex_height_m"] - sj["apex_height_m"]
        )
        # the effective energy gained in propulsion, from the energies, is M g times the
        # rise of the CM from its lowest point to the apex (at both the CM is at rest
        # vertically)
        for jump in (cmj, sj):
            rise = jump["apex_height_m"] - jump["lowest_cm_height_m"]
            assert jump["propulsion_effective_energy_gain_J"] == pytest.approx(
                jump["total_mass_kg"] * GRAVITY * rise, abs=0.05
            )
        # the energy flows add up to the extra effective energy (the energy balance)
        flows = c["energy_flows_J"]
        assert abs(flows["residual_J"]) < 0.005 * cmj["propulsion_work_J"]
        # the SJ starts where the CMJ was lowest, at rest
        assert sj["initial_cm_height_m"] == pytest.approx(cmj["lowest_cm_height_m"], abs=2e-3)
        # an SJ that does not sink has its lowest CM at (or just after) its start at rest
        # (with the tiny fast budgets an SJ at a slow rise may sink first)
        if sj["lowest_cm_height_m"] > sj["initial_cm_height_m"] - 1e-4:
            assert sj["other_kinetic_energy_at_lowest_cm_J"] < 1e-3  # J
            rested += 1
        assert cmj["lowest_cm_height_m"] < cmj["initial_cm_height_m"] - 0.05
        assert abs(cmj["energy_balance_residual_J"]) < 0.005 * cmj["propulsion_work_J"]
    assert rested >= 2
    # every CMJ was optimised with three seeds; the summary gives each one's optimum and
    # their spread (the best is the condition's control)
    for name in ("CMJ_inf", "CMJ_10", "CMJ_5", "CMJ_2.5"):
        seeds = summary["conditions"][name]["seeds"]
        apexes = [r["apex_height_m"] for r in seeds["runs"]]
        assert [r["seed"] for r in seeds["runs"]] == [0, 1, 2]
        assert seeds["spread_mm"] == pytest.approx((max(apexes) - min(apexes)) * 1000)
        record = json.loads((out / "conditions" / f"{name}.json").read_text())
        assert record["optimization"]["engine_apex_height_m"] == max(apexes)
    assert "spread (mm)" in (out / "summary.md").read_text()
    text = capsys.readouterr().out
    assert "come from the extra work" in text and "active state at the start of shortening" in text


def test_seeds_of_an_optimised_condition_are_checked():
    def study(seeds):
        control = {"optimise": {"family": "countermovement", "seeds": seeds}}
        return study_from_dict({"conditions": [{"name": "a", "control": control}]})

    assert study(2).condition("a").control.seeds == 2
    assert study(2).condition("a").control.to_yaml()["optimise"]["seeds"] == 2
    for bad in (0, 1.5, True, "3"):
        with pytest.raises(InputError, match="seeds must be a whole number >= 1"):
            study(bad)


def test_countermovement_study_options_are_checked_before_running(tmp_path, capsys):
    """``countermovement study`` is ``study countermovement``: the same options, each
    checked before anything runs (the study's figure formats are the study's own)."""
    from drake_jump.cli import main

    def status(argv):
        try:
            return main(argv)
        except SystemExit as exit:
            return exit.code

    assert (
        status(["countermovement", "study", "--out", str(tmp_path / "s"), "--formats", "gif"]) == 2
    )
    assert "unrecognized arguments: --formats gif" in capsys.readouterr().err
    assert main(["countermovement", "study", "--out", str(tmp_path / "s"), "--budget", "0"]) == 2
    assert "--max-evaluations: must be >= 1" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert main(["countermovement", "study", "--out", str(tmp_path / "other")]) == 2
    assert "is not a study folder" in capsys.readouterr().err
    argv = ["--scheduler", "tcp://127.0.0.1:9", "--fast", "--out", str(tmp_path / "t")]
    assert main(["study", "countermovement", *argv]) == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert status(["countermovement", "study", "--workers", "2", *argv]) == 2
    assert "argument --scheduler: not allowed with argument --workers" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other"]


def test_a_countermovement_result_file_is_rerun_as_a_countermovement(cmj):
    """drake-jump report re-runs a result file without time series: a countermovement
    record must come back as the same countermovement jump, not as a squat jump."""
    import json

    from drake_jump.analysis.results import result_from_record
    from drake_jump.util.files import to_jsonable

    record = json.loads(json.dumps(to_jsonable(cmj.record(command="test"))))
    assert CountermovementControl.from_dict(record["control"]) == cmj.control
    loaded = result_from_record(record, where="cmj.json")
    assert loaded.rerun
    assert loaded.result.summary["apex_height_m"] == pytest.approx(
        cmj.summary["apex_height_m"], abs=1e-9
    )
    with pytest.raises(InputError, match="cmj.json: control: expected a mapping"):
        result_from_record({**record, "control": {"off_times_s": []}}, where="cmj.json")


def test_depth_limit_penalises_deeper_countermovements(cmj_model, cmj):
    """The soft limit on the CM height: both engines see the same lowest CM, and an apex
    is lowered by DEPTH_PENALTY per metre below the limit (untouched above it)."""
    assert constrained_apex(1.4, 0.8, 0.7) == 1.4
    assert constrained_apex(1.4, 0.6, 0.7) == pytest.approx(1.4 - DEPTH_PENALTY * 0.1)
    assert constrained_apex(1.4, 0.1, None) == 1.4
    # with a limit, a stretched PE element costs PE_PENALTY per newton; without, nothing
    assert constrained_apex(1.4, 0.8, 0.7, 50.0) == pytest.approx(1.4 - PE_PENALTY * 50.0)
    assert constrained_apex(1.4, 0.8, None, 50.0) == 1.4
    variables = CountermovementVariables.create()
    problem = OptimalControlProblem.create(cmj_model, variables)  # default: the squat CM
    squat_cm = cmj_model.cm_height(cmj_model.parameters.posture("squat"))
    assert problem.minimum_cm_height_m == pytest.approx(squat_cm)
    with pytest.raises(InputError, match="unknown posture 'deep'"):
        OptimalControlProblem.create(cmj_model, variables, minimum_cm_height="deep")
    unlimited = OptimalControlProblem.create(cmj_model, variables, minimum_cm_height=None)
    assert unlimited.minimum_cm_height_m is None
    lowest = cmj.summary["lowest_cm_height_m"]
    limit = lowest + 0.02  # this jump goes 2 cm too deep
    limited = OptimalControlProblem.create(cmj_model, variables, minimum_cm_height=limit)
    assert limited.minimum_cm_height_m == limit
    control = CountermovementControl.create(*PLAIN_CMJ)
    fast = CompiledEvaluator(cmj_model)
    r = fast.takeoff(control, cmj.initial_state)
    assert r.lowest_cm_height_m == pytest.approx(lowest, abs=2e-4)
    assert limited.objective(fast(control, cmj.initial_state)) == pytest.approx(
        r.apex_height_m - DEPTH_PENALTY * (limit - r.lowest_cm_height_m)
    )
    slow = DiagramEvaluator(cmj_model, track_lowest_cm=True)
    outcome = slow(control, cmj.initial_state)
    assert outcome.lowest_cm_height_m == pytest.approx(lowest, abs=2e-4)
    assert limited.objective(outcome) == pytest.approx(
        cmj.summary["apex_height_m"] - DEPTH_PENALTY * (limit - outcome.lowest_cm_height_m),
        abs=1e-6,
    )


def test_a_default_limit_the_set_lacks_gives_no_limit(cmj_model):
    """The family's default limit names a posture; a set without it has no limit (an
    explicit unknown name is an error, above)."""

    @dataclass(frozen=True)
    class Deep(CountermovementVariables):
        default_minimum_cm_height: ClassVar[str | None] = "deep"

    problem = OptimalControlProblem.create(cmj_model, Deep.create())
    assert problem.minimum_cm_height_m is None
    assert problem.model is cmj_model and problem.family is CountermovementControl
    heel_off = load_model("revised")
    assert not heel_off.parameters.heel_contact.enabled
    on = OptimalControlProblem.create(heel_off, CountermovementVariables.create())
    assert on.model.parameters.heel_contact.enabled  # countermovement jumps start flat-footed
    assert on.initial_state == cmj_model.equilibrium("standing")
