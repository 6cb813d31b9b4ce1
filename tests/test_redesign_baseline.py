"""The numbers the redesign of the layers above the physics must keep.

tests/data/redesign_baseline.json was recorded from the code before the redesign (its
``package_commit``; by ``benchmarks/bench_baseline.py --record``, which also re-runs and
compares the two studies, too slow for the suite). Here the cheap ones are recomputed:
published run A on the Diagram (the top-level API and ``drake-jump simulate``) and on
the compiled evaluator, and the default optimisation (``drake-jump optimize``) with
seeds 0 and 1 (about 15 s each, run side by side).

Everything goes through the command line or the public API (``drake_jump``, and
:mod:`drake_jump.ocp` for an optimisation from a given start) except the compiled
evaluator, which no command runs alone: :func:`compiled_takeoff` is the one place that
knows its module.

The tolerances are those of results, not of a path, so that the suite passes on any
machine that runs Drake's wheels: another CPU or OpenBLAS kernel changes the last bits
of the static start (SLSQP over BLAS) and of libm, and CMA-ES then takes another path to
the same optimum. The record's single jumps (run A) are checked to 1e-8 m, far outside
what last bits do to them; the optimum (apex, switch times, the jump re-simulated on
the Diagram) to its own precision, 0.01 mm and 1 ms; the evaluation counts are a path
and are not checked. Each tolerance says why next to it. Determinism on one machine (the
same seed in the same process environment gives the same bits) is its own test, and
the optimum is also reached from a static start perturbed by a few ulps, as on another
machine (``make test-portable`` runs these tests with other OpenBLAS kernels and numba
compiling for a generic CPU).
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

import drake_jump
from drake_jump.ocp.optimizer import OptimizerSettings, optimize
from drake_jump.ocp.problem import OptimalControlProblem

from .conftest import DATA

BASELINE = json.loads((DATA / "redesign_baseline.json").read_text())
ROOT = DATA.parents[1]

APEX_M = 1e-8
"""m: a single jump's apex. A static start perturbed by up to 4 ulps per entry (what
another CPU's BLAS does to it) moved run A's apex by up to 1.1e-10 m on the compiled
engine (its adaptive steps move) and 1.3e-15 m on the Diagram: 1e-8 m is about 100 times
that, and 1e-3 of the 0.01 mm the two engines agree to."""
TIME_S = 1e-8
"""s: the take-off time of a single jump, located by a root finder on the same steps:
the apex's margin."""
VELOCITY_M_S = 1e-8
"""m/s: the take-off velocity, as the apex."""
WORK_J = 1e-5
"""J: per-MTC work of up to 210 J, integrated with the state: the apex's relative margin
(~1e-8) times the work, rounded up."""
OPTIMUM_APEX_M = 1e-5
"""m: an optimum's apex. CMA-ES stops when the best has gained less than 1e-6 m over its
window (``stall_tol_m``, ``tolfun_m``), so paths that differ end within a few 1e-6 m:
seeds 0 and 1 end 1e-7 m apart here, another CPU 1e-7 m from this one. 0.01 mm is ten
times the stopping tolerance and a tenth of the 0.11 mm to the second optimum."""
OPTIMUM_SWITCH_S = 1e-3
"""s: an optimum's switch times. The optimum is flat (0.1 um of apex per 0.3 ms of RF):
seeds 0 and 1 end 0.33 ms apart in RF, another CPU 0.2 ms from this one. 1 ms is three
times that, and less than the 1 ms gap between the closest switches of its order
(HAM, GLU), which is checked too."""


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


def check_optimum(recorded, now):
    """A ``drake-jump optimize`` result against the record: its optimum, not its path."""
    o = now["optimization"]
    assert o["status"] == "converged" and o["engine"] == recorded["engine"]
    assert now["evaluations"] <= 5000  # within the default budget, by convergence
    assert o["switch_order"] == recorded["switch_order"]
    for m in drake_jump.MUSCLE_NAMES:
        assert now["switch_times_s"][m] == pytest.approx(
            recorded["switch_times_s"][m], abs=OPTIMUM_SWITCH_S
        ), m
    apex = recorded["engine_apex_height_m"]
    assert o["engine_apex_height_m"] == pytest.approx(apex, abs=OPTIMUM_APEX_M)
    assert now["apex_height_m"] == pytest.approx(recorded["apex_height_m"], abs=OPTIMUM_APEX_M)
    # the jump re-simulated on the Diagram is the optimiser's own (engines: 0.01 mm)
    assert now["apex_height_m"] == pytest.approx(o["engine_apex_height_m"], abs=1e-5)
    # a take-off 1 ms from the record's: the switch times' margin
    assert now["takeoff_time_s"] == pytest.approx(recorded["takeoff_time_s"], abs=1e-3)
    # total MTC work: 0.5 J of 652 J; the seeds' optima differ by 0.02 J, a CMJ's change of
    # 1 ms in RF by about 0.1 J
    assert now["total_mtc_work_J"] == pytest.approx(recorded["total_mtc_work_J"], abs=0.5)


@pytest.mark.heavy
@pytest.mark.parametrize("seed", sorted(BASELINE["optimize"]))
def test_default_optimization(optimizations, seed):
    """The default optimisation (CMA-ES, popsize 24, compiled engine, budget 5000) with a
    seed reaches the recorded optimum (to the optimum's precision: the tolerances above),
    and re-simulates its jump on the Diagram."""
    check_optimum(BASELINE["optimize"][seed], optimizations[seed])


def _perturbed(init, ulps: int, seed: int):
    """``init`` with every entry of its state moved by up to ``ulps`` units in the last
    place, as another machine's BLAS moves the static start's solution."""
    rng = np.random.default_rng(seed)

    def move(value):
        array = np.atleast_1d(np.asarray(value, dtype=float)).copy()
        for i, k in enumerate(rng.integers(-ulps, ulps + 1, size=array.shape)):
            for _ in range(abs(int(k))):
                array[i] = np.nextafter(array[i], math.copysign(math.inf, k))
        return float(array[0]) if np.ndim(value) == 0 else tuple(array.tolist())

    fields = ("stim0", "lce_rel0", "gamma0", "tendon_force")
    moved = dataclasses.replace(init, **{f: move(getattr(init, f)) for f in fields})
    assert moved != init
    return moved


@pytest.mark.heavy
def test_the_optimum_from_a_start_a_few_ulps_away():
    """The default optimisation from the static start with every entry moved by up to 4
    ulps, through the top-level API: CMA-ES takes another path (as on another CPU) and
    reaches the recorded optimum to its precision."""
    model = drake_jump.load_model("revised")
    init = _perturbed(model.equilibrium(), 4, seed=7)
    recorded = BASELINE["optimize"]["seed_0"]
    r = optimize(OptimalControlProblem.create(model, initial_state=init), OptimizerSettings(seed=0))
    assert r.status == "converged"
    assert r.apex_height_m == pytest.approx(recorded["engine_apex_height_m"], abs=OPTIMUM_APEX_M)
    times = dict(zip(drake_jump.MUSCLE_NAMES, r.switch_times_s, strict=True))
    for m in drake_jump.MUSCLE_NAMES:
        assert times[m] == pytest.approx(recorded["switch_times_s"][m], abs=OPTIMUM_SWITCH_S), m


def test_the_same_seed_in_the_same_process_gives_the_same_bits():
    """Determinism on one machine: the same seed and start give the same optimisation
    (every candidate, hence every evaluation count, switch time and apex) to the bit."""
    model = drake_jump.load_model("revised")
    problem = OptimalControlProblem.create(model)
    settings = OptimizerSettings(seed=3, max_evaluations=240)
    runs = [optimize(problem, settings) for _ in range(2)]
    a, b = runs
    assert a.evaluations == b.evaluations and a.generations == b.generations
    assert np.array_equal(a.decision_vector_s, b.decision_vector_s)
    assert a.apex_height_m.hex() == b.apex_height_m.hex()
    assert [h["best_apex_m"] for h in a.history] == [h["best_apex_m"] for h in b.history]
