"""The numbers the redesign of the layers above the physics must keep.

tests/data/redesign_baseline.json was recorded from the code before the redesign (its
``package_commit``; by ``benchmarks/bench_baseline.py --record``, which also re-runs and
compares the two studies, too slow for the suite). Here the cheap ones are recomputed:
published run A on the Diagram (the top-level API and ``drake-jump simulate``) and on
the compiled evaluator, and the default optimisation (``drake-jump optimize``) with
seeds 0 and 1 (about 15 s each, run side by side).

Everything goes through the command line or the top-level ``drake_jump`` API except
the compiled evaluator, which no command runs alone: :func:`compiled_takeoff` is the
one place that knows its module.

The tolerances are those of deterministic arithmetic: the same code on the same inputs
gives the same bits (Drake's error-controlled RK3 and the compiled Dormand-Prince
integrator choose their steps from the numbers alone; CMA-ES draws from its seeded
generator); the record was reproduced bit for bit by a second run. The tolerances
(1e-9 m, s and m/s; 1e-6 J of work of up to 210 J) only allow for last-bit differences
of another machine's libm. A failure here means the numbers changed: if a jump's numbers
moved by ~1e-12 (operations reordered), a re-optimisation follows another path and its
switch times move by ~1e-4 s; that is then a change of arithmetic, not of physics,
and the record is renewed deliberately with ``bench_baseline.py --record``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
import yaml

import drake_jump

from .conftest import DATA

BASELINE = json.loads((DATA / "redesign_baseline.json").read_text())
ROOT = DATA.parents[1]

APEX_M = 1e-9
"""m: deterministic arithmetic (module docstring); 1e-9 m is ~1e7 times round-off of
an apex of 1.4 m accumulated over ~1000 steps, and 1e-4 of the 0.01 mm the engines
agree to."""
TIME_S = 1e-9
"""s: the take-off time is located by a witness / root finder whose iterations are
deterministic; the same margin as the apex."""
VELOCITY_M_S = 1e-9
"""m/s: the take-off velocity, as deterministic as the apex."""
WORK_J = 1e-6
"""J: per-MTC work of up to 210 J, integrated with the state: 1e-6 J is the apex's
relative margin (~1e-9) times the work."""


def compiled_takeoff(model, switch_times, initial_state, ramp_rate=math.inf):
    """The compiled evaluator's take-off record (fields apex_height_m, time_s,
    cm_vertical_velocity_m_s, mtc_work_J): the one internal import of this file."""
    try:  # the evaluator called with a control (the redesign)
        from drake_jump.fast.evaluator import CompiledEvaluator

        control = drake_jump.SwitchTimeControl.create(switch_times, ramp_rate)
        return CompiledEvaluator(model).takeoff(control, initial_state)
    except ImportError:  # the evaluator called with switch times (before it)
        from drake_jump.fast.compiled import CompiledEvaluator

        return CompiledEvaluator(model).takeoff(switch_times, initial_state, ramp_rate)


def drake_jump_cli(*arguments: str, **kwargs) -> subprocess.Popen:
    """``drake-jump ARGUMENTS`` in a subprocess (from the package's folder)."""
    return subprocess.Popen(
        [sys.executable, "-m", "drake_jump.cli", *arguments],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def finished_json(process: subprocess.Popen, timeout: float = 300) -> dict:
    out, err = process.communicate(timeout=timeout)
    assert process.returncode == 0, err
    return json.loads(out)


RUN_A = BASELINE["run_a"]


@pytest.fixture(scope="module")
def run_a_inputs():
    init_file = ROOT / RUN_A["initial_state_file"]
    init = drake_jump.InitialState.from_mapping(yaml.safe_load(init_file.read_text()))
    return drake_jump.load_model(RUN_A["parameter_set"]), init, RUN_A["switch_times_s"]


@pytest.fixture(scope="module")
def optimizations():
    """``drake-jump optimize --seed S`` for both recorded seeds, started together (each
    is one process compiling its fast path, then CMA-ES on one core)."""
    processes = {
        key: drake_jump_cli(
            "optimize", "--seed", key.removeprefix("seed_"), "--no-progress", "--json", "-"
        )
        for key in BASELINE["optimize"]
    }
    return {key: finished_json(p) for key, p in processes.items()}


def test_the_record_is_of_a_clean_commit():
    assert len(BASELINE["package_commit"]) == 40 and BASELINE["work_tree_clean"]
    assert RUN_A["switch_times_s"] == [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]


def check_jump(recorded, apex, takeoff_time, velocity, mtc_work):
    assert apex == pytest.approx(recorded["apex_height_m"], abs=APEX_M)
    assert takeoff_time == pytest.approx(recorded["takeoff_time_s"], abs=TIME_S)
    assert velocity == pytest.approx(recorded["takeoff_vertical_velocity_m_s"], abs=VELOCITY_M_S)
    assert list(mtc_work) == pytest.approx(list(recorded["mtc_work_J"].values()), abs=WORK_J)
    assert list(recorded["mtc_work_J"]) == list(drake_jump.MUSCLE_NAMES)


def test_run_a_on_the_diagram(run_a_inputs):
    model, init, times = run_a_inputs
    s = drake_jump.simulate(model, times, initial_state=init).summary
    check_jump(
        RUN_A["diagram"],
        s["apex_height_m"],
        s["takeoff_time_s"],
        s["takeoff_vertical_velocity_m_s"],
        [s["mtc_work_J"][m] for m in drake_jump.MUSCLE_NAMES],
    )
    # the record's other figures, as deterministic
    assert s["total_mtc_work_J"] == pytest.approx(RUN_A["diagram"]["total_mtc_work_J"], abs=WORK_J)
    assert s["efficacy_ratio"] == pytest.approx(RUN_A["diagram"]["efficacy_ratio"], abs=1e-9)


def test_run_a_from_the_command_line():
    """``drake-jump simulate`` (the recorded command) gives the recorded jump."""
    times = ",".join(f"{t:g}" for t in RUN_A["switch_times_s"])
    s = finished_json(
        drake_jump_cli(
            "simulate",
            "--initial-state",
            RUN_A["initial_state_file"],
            "--switch-times",
            times,
            "--json",
            "-",
        ),
        timeout=120,
    )
    check_jump(
        RUN_A["diagram"],
        s["apex_height_m"],
        s["takeoff_time_s"],
        s["takeoff_vertical_velocity_m_s"],
        [s["mtc_work_J"][m] for m in drake_jump.MUSCLE_NAMES],
    )


def test_run_a_on_the_compiled_evaluator(run_a_inputs):
    model, init, times = run_a_inputs
    r = compiled_takeoff(model, times, init, math.inf)
    assert r.took_off
    check_jump(
        RUN_A["compiled"], r.apex_height_m, r.time_s, r.cm_vertical_velocity_m_s, r.mtc_work_J
    )
    # the two engines of the record agree as the engines must (tests/test_regression.py)
    assert RUN_A["compiled"]["apex_height_m"] == pytest.approx(
        RUN_A["diagram"]["apex_height_m"], abs=1e-5
    )


@pytest.mark.heavy
@pytest.mark.parametrize("seed", sorted(BASELINE["optimize"]))
def test_default_optimization(optimizations, seed):
    """The default optimisation (CMA-ES, popsize 24, compiled engine, budget 5000) with a
    seed: the same evaluations, the same optimum, the same jump re-simulated on the
    Diagram. Switch times at 1e-9 s: deterministic arithmetic (module docstring)."""
    recorded, now = BASELINE["optimize"][seed], optimizations[seed]
    o = now["optimization"]
    assert now["evaluations"] == recorded["evaluations"]
    assert o["generations"] == recorded["generations"]
    assert o["status"] == recorded["status"] and o["engine"] == recorded["engine"]
    assert o["switch_order"] == recorded["switch_order"]
    for m in drake_jump.MUSCLE_NAMES:
        assert now["switch_times_s"][m] == pytest.approx(recorded["switch_times_s"][m], abs=1e-9), m
    assert o["engine_apex_height_m"] == pytest.approx(recorded["engine_apex_height_m"], abs=APEX_M)
    assert now["apex_height_m"] == pytest.approx(recorded["apex_height_m"], abs=APEX_M)
    assert now["takeoff_time_s"] == pytest.approx(recorded["takeoff_time_s"], abs=TIME_S)
    assert now["total_mtc_work_J"] == pytest.approx(recorded["total_mtc_work_J"], abs=WORK_J)
