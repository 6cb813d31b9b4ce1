"""Optimal control (drake_jump.ocp): the problem and its objective, engines, decision
variables, back ends, parallel evaluation (process pool, Dask), checkpoints and resume,
result records, bad input.

Budgets are small (a few generations of 8) so the module stays quick; the acceptance
runs (default settings, three seeds) are in benchmarks/bench_optimize.py.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace

import numpy as np
import pytest

import drake_jump.ocp.optimizer as opt
from drake_jump.cli import main
from drake_jump.control import switch_time
from drake_jump.control.switch_time import SwitchTimeControl, SwitchTimeVariables
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp import engines, parallel
from drake_jump.ocp.checkpoint import CheckpointError, read_checkpoint
from drake_jump.ocp.engines import EngineUnavailableError, make_evaluator
from drake_jump.ocp.optimizer import (
    CmaesSettings,
    NloptSettings,
    OptimizationResult,
    OptimizerSettings,
    optimize,
)
from drake_jump.ocp.parallel import EvaluationSpec, PopulationEvaluator, SchedulerError
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.ocp.records import result_record
from drake_jump.sim.evaluator import DiagramEvaluator, JumpOutcome
from drake_jump.util.errors import InputError

SMALL = OptimizerSettings(seed=3, max_evaluations=40, cmaes=CmaesSettings(popsize=8))
"""Five generations of eight."""
PARALLEL = OptimizerSettings(seed=3, max_evaluations=8, cmaes=CmaesSettings(popsize=4, sigma0=0.25))
"""Two generations of four, close to the start (cheap jumps on the Diagram engine)."""
LONG_BUDGET = 400
"""Evaluations of the kill/resume runs: long enough to kill one mid-run."""
UNREACHABLE = "tcp://127.0.0.1:9"
"""The discard port: nothing listens there."""


def long_settings() -> OptimizerSettings:
    """What the CLI builds from LONG_CLI."""
    return OptimizerSettings(
        seed=5,
        max_evaluations=LONG_BUDGET,
        cmaes=CmaesSettings(popsize=8, tolfun_m=0.0, stall_tol_m=0.0),
    )


LONG_CLI = [
    "--popsize",
    "8",
    "--tolfun-m",
    "0",
    "--stall-tol-m",
    "0",
    "--seed",
    "5",
    "--max-evaluations",
    str(LONG_BUDGET),
    "--no-progress",
]


@pytest.fixture(scope="module")
def problem(model) -> OptimalControlProblem:
    return OptimalControlProblem.create(model)


@pytest.fixture(scope="module")
def diagram_problem(model) -> OptimalControlProblem:
    """The parallel machinery does not depend on the engine; the Diagram's has no
    per-process compilation, which keeps the worker start-up of these tests short."""
    return OptimalControlProblem.create(model, engine="diagram")


@pytest.fixture(scope="module")
def parallel_reference(diagram_problem) -> OptimizationResult:
    return optimize(diagram_problem, PARALLEL)


@pytest.fixture(scope="module")
def small_run(problem) -> OptimizationResult:
    return optimize(problem, SMALL)


@pytest.fixture(scope="module")
def long_run(problem) -> OptimizationResult:
    return optimize(problem, long_settings())


@contextlib.contextmanager
def restored_environment():
    """Undo what LocalCluster does to this process's environment (OMP_NUM_THREADS=1 and
    friends, inherited by later subprocesses: BLAS threads change scipy's last digits)."""
    before = dict(os.environ)
    try:
        yield
    finally:
        for key in set(os.environ) - set(before):
            del os.environ[key]
        for key, value in before.items():
            if os.environ.get(key) != value:
                os.environ[key] = value


def same_run(a: OptimizationResult, b: OptimizationResult) -> None:
    """The two runs took the same path to the same result (wall times aside)."""
    assert np.array_equal(a.switch_times_s, b.switch_times_s)
    assert a.apex_height_m == b.apex_height_m
    assert a.evaluations == b.evaluations
    assert a.generations == b.generations
    for key in ("best_apex_m", "generation_best_apex_m", "evaluations"):
        assert [h[key] for h in a.history] == [h[key] for h in b.history]


# ----------------------------------------------------------------------------- variables


def test_variables_fix_the_reference_and_round_trip():
    v = SwitchTimeVariables.create(
        initial_switch_times=[0.11, 0.109, 0.098, 0.101, 0.096, 0.088],
        reference_muscle="VAS",
        bounds={"GAS": (0.05, 0.3)},
    )
    assert v.names == ("SOL", "GAS", "RF", "GLU", "HAM")
    assert v.reference_time_s == 0.098
    assert (v.lower[1], v.upper[1]) == (0.05, 0.3)
    x = np.array([0.2, 0.21, 0.22, 0.23, 0.24])
    ts = v.switch_times(x)
    assert ts[MUSCLE_NAMES.index("VAS")] == 0.098
    assert np.array_equal(v.decision_vector(ts), x)


def test_result_does_not_depend_on_the_reference_time(model, small_run):
    """Only differences matter: every candidate is simulated with its first switch at
    t = 0, so moving the reference (and the bounds) by a constant changes nothing."""
    shift = 0.1
    v = SwitchTimeVariables.create(
        initial_switch_times=[t + shift for t in switch_time.RUN_A_SWITCH_TIMES],
        lower_s=switch_time.DEFAULT_LOWER_S + shift,
        upper_s=switch_time.DEFAULT_UPPER_S + shift,
    )
    assert v.reference_time_s == pytest.approx(0.088 + shift)
    shifted = optimize(OptimalControlProblem.create(model, variables=v), SMALL)
    assert small_run.switch_times_s.min() == 0.0
    np.testing.assert_allclose(shifted.switch_times_s, small_run.switch_times_s, atol=1e-12)
    # the same candidates to 1e-12 s; their apexes differ by the integrator's noise, whose
    # step sequence reacts to differences of rounding (the objective is smooth to ~1e-6 m)
    assert shifted.apex_height_m == pytest.approx(small_run.apex_height_m, abs=1e-6)


# ----------------------------------------------------------------------------- back ends


def test_cmaes_improves_and_is_reproducible(problem, small_run):
    start = PopulationEvaluator(problem.spec())(problem.variables.initial)[0]
    assert small_run.apex_height_m > start.apex_height_m
    # the start, then generations of 8 while they fit in the budget of 40
    assert small_run.evaluations == 1 + 4 * 8 and small_run.generations == 4
    assert small_run.status == "budget"
    bests = [h["best_apex_m"] for h in small_run.history]
    assert bests == sorted(bests)
    v = problem.variables
    x = small_run.decision_vector_s
    assert np.all(x >= v.lower) and np.all(x <= v.upper)
    assert np.array_equal(v.simulated_switch_times(x), small_run.switch_times_s)
    assert small_run.switch_times_s.min() == 0.0
    same_run(small_run, optimize(problem, SMALL))
    other = optimize(
        problem, OptimizerSettings(seed=4, max_evaluations=40, cmaes=CmaesSettings(popsize=8))
    )
    assert not np.array_equal(other.switch_times_s, small_run.switch_times_s)


def test_nlopt_through_mathematical_program(problem):
    """NLopt calls the cost with AutoDiff arrays even without gradients; a cost that
    mishandled them would end in NLopt's failure with a NaN solution."""
    start = PopulationEvaluator(problem.spec())(problem.variables.initial)[0]
    r = optimize(problem, OptimizerSettings(method="nlopt", max_evaluations=30))
    assert r.stop_reason["nlopt"] == "max_eval reached"
    assert r.evaluations == 30
    assert math.isfinite(r.apex_height_m) and r.apex_height_m > start.apex_height_m
    assert r.history[-1]["evaluations"] == 30


def test_cmaes_then_nlopt_polish(problem, small_run):
    stall = CmaesSettings(popsize=8, stall_tol_m=1e-3, stall_generations=2, stall_median_gap_m=1.0)
    r = optimize(
        problem, OptimizerSettings(method="cmaes+nlopt", seed=3, max_evaluations=80, cmaes=stall)
    )
    phases = [h["phase"] for h in r.history]
    assert "stalled" in r.stop_reason and "nlopt" in r.stop_reason
    assert "cmaes" in phases and phases[-1] == "nlopt"
    cmaes_best = max(h["best_apex_m"] for h in r.history if h["phase"] == "cmaes")
    assert r.apex_height_m >= cmaes_best
    assert r.evaluations <= 80


# ----------------------------------------------------------------------------- parallel


def test_process_pool_gives_the_in_process_result(diagram_problem, parallel_reference):
    pooled = optimize(diagram_problem, PARALLEL, workers=2)
    assert pooled.backend == "process pool (2 workers)"
    same_run(parallel_reference, pooled)


@pytest.mark.heavy
def test_threads_give_the_single_thread_result(problem):
    """The compiled engine runs a population on a thread per core by default (its numba
    functions release the GIL); the run is the single-thread run, jump for jump."""
    settings = OptimizerSettings(seed=3, max_evaluations=240)
    one = optimize(problem, settings, threads=1)
    two = optimize(problem, settings, threads=2)
    assert one.backend == "in-process" and two.backend == "in-process (2 threads)"
    same_run(one, two)
    default = PopulationEvaluator(problem.spec())
    assert default.backend == (
        "in-process"
        if parallel.usable_cores() == 1
        else f"in-process ({parallel.usable_cores()} threads)"
    )
    default.close()


def test_threads_take_the_next_candidate_when_done_with_one(problem, monkeypatch):
    """A slow candidate does not hold back the rest of its population: while one thread
    is on it the other takes every other candidate (with a fixed share per thread the
    first candidate would wait for three of its own share here, and time out). The
    outcomes come back in the population's order, those of one thread."""
    rest_done = threading.Event()
    taken: list[int] = []
    real = parallel._outcome

    def outcome(evaluator, init, variables, x):
        index = rows.index(list(x))
        if index == 0:
            assert rest_done.wait(timeout=30), "the other candidates waited for the slow one"
        result = real(evaluator, init, variables, x)
        taken.append(index)
        if len(taken) == 7 and 0 not in taken:
            rest_done.set()
        return result

    population = np.tile(problem.variables.initial, (8, 1))
    population[:, 0] += np.arange(8) * 1e-4  # s: eight different jumps
    rows = population.tolist()
    one = PopulationEvaluator(problem.spec(), threads=1)
    alone = one(population)
    one.close()
    monkeypatch.setattr(parallel, "_outcome", outcome)
    with PopulationEvaluator(problem.spec(), threads=2) as two:
        shared = two(population)
    assert rest_done.is_set() and taken[-1] == 0
    assert shared == alone


def test_the_diagram_runs_on_one_thread_and_threads_are_checked(problem, diagram_problem):
    with PopulationEvaluator(diagram_problem.spec()) as ev:
        assert ev.backend == "in-process"  # its Python systems hold the GIL
    for threads, message in ((0, "whole number >= 1"), (1.5, "whole number >= 1")):
        with pytest.raises(InputError, match=message):
            PopulationEvaluator(problem.spec(), threads=threads)
    with pytest.raises(InputError, match="only for an evaluation in this process"):
        PopulationEvaluator(problem.spec(), workers=2, threads=2)


@pytest.mark.heavy
def test_dask_local_cluster_gives_the_in_process_result(diagram_problem, parallel_reference):
    distributed = pytest.importorskip("distributed")
    with (
        restored_environment(),
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
    ):
        with distributed.Client(cluster) as client:
            on_client = optimize(diagram_problem, PARALLEL, scheduler=client)
        on_address = optimize(diagram_problem, PARALLEL, scheduler=cluster.scheduler_address)
    assert on_address.backend.startswith("dask")
    same_run(parallel_reference, on_client)
    same_run(parallel_reference, on_address)


def test_chunks_are_about_popsize_over_workers(problem):
    """One task per worker and generation, not one per candidate."""

    class Recorder:
        def __init__(self):
            self.calls = []

        def map(self, fn, *iterables):
            chunks = list(zip(*iterables, strict=True))
            self.calls.append([len(c[1]) for c in chunks])
            return [fn(*c) for c in chunks]

    rec = Recorder()
    ev = PopulationEvaluator(problem.spec(), executor=rec, n_chunks=3)
    population = np.tile(problem.variables.initial, (8, 1))
    ev(population)
    assert rec.calls == [[3, 2, 3]]


# ----------------------------------------------------------------------------- checkpoints


def test_checkpoint_after_every_generation(problem, small_run, tmp_path):
    path = tmp_path / "run.ckpt"
    seen = []

    def check(entry):  # called once the generation is checkpointed
        state = read_checkpoint(path).state
        seen.append((entry["generation"], state.generations, state.evaluations))

    r = optimize(problem, SMALL, checkpoint=path, callback=check)
    # the start, then a checkpoint after each generation of 8 that fits in the budget
    assert seen == [(g, g, 1 + 8 * g) for g in range(1, 5)]
    assert read_checkpoint(path).state.phase == "done"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.ckpt"]  # no temporary left
    same_run(small_run, r)
    # resuming a finished run returns its result without evaluating anything
    again = optimize(problem, SMALL, checkpoint=path, resume=True)
    same_run(small_run, again)
    assert again.resumed


def test_interrupt_then_resume_gives_the_uninterrupted_result(problem, small_run, tmp_path):
    path = tmp_path / "run.ckpt"

    def interrupt(entry):
        if entry["generation"] == 3:
            raise KeyboardInterrupt

    r = optimize(problem, SMALL, checkpoint=path, callback=interrupt)
    assert r.status == "interrupted"
    assert r.evaluations == 1 + 3 * 8 and math.isfinite(r.apex_height_m)  # start, 3 generations
    assert read_checkpoint(path).state.generations == 3
    same_run(small_run, optimize(problem, SMALL, checkpoint=path, resume=True))


def test_resume_starts_from_the_checkpointed_equilibrium(model, problem, small_run, tmp_path):
    """A solved equilibrium may differ in its last digits between processes (BLAS
    threads); a resumed run must start from the first session's state, to the bit."""
    path = tmp_path / "run.ckpt"

    def interrupt(entry):
        if entry["generation"] == 2:
            raise KeyboardInterrupt

    optimize(problem, SMALL, checkpoint=path, callback=interrupt)
    init = problem.initial_state

    def nudged(factor):
        state = replace(init, gamma0=tuple(g * factor for g in init.gamma0))
        return replace(problem, initial_state=state)

    resumed = optimize(nudged(1 + 1e-9), SMALL, checkpoint=path, resume=True)
    assert resumed.problem.initial_state == init
    same_run(small_run, resumed)
    with pytest.raises(CheckpointError, match="gamma0 differs"):
        optimize(nudged(1 + 1e-3), SMALL, checkpoint=path, resume=True)


def test_nlopt_resume_replays_to_the_same_result(problem, tmp_path):
    settings = OptimizerSettings(
        method="nlopt", max_evaluations=40, nlopt=NloptSettings(evaluations_per_checkpoint=10)
    )
    full = optimize(problem, settings)
    path = tmp_path / "nlopt.ckpt"

    def interrupt(entry):
        if entry["evaluations"] == 20:
            raise KeyboardInterrupt

    cut = optimize(problem, settings, checkpoint=path, callback=interrupt)
    assert cut.status == "interrupted" and cut.evaluations == 20
    same_run(full, optimize(problem, settings, checkpoint=path, resume=True))


def test_cli_ctrl_c_writes_the_best_result(tmp_path, capsys, monkeypatch):
    original = opt._Run.record_history

    def record_then_interrupt(self, entry):
        original(self, entry)
        if self.state.generations == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(opt._Run, "record_history", record_then_interrupt)
    out, ckpt = tmp_path / "best.json", tmp_path / "run.ckpt"
    status = main(
        [
            "optimize",
            "--popsize",
            "8",
            "--max-evaluations",
            "40",
            "--no-progress",
            "--checkpoint",
            str(ckpt),
            "--json",
            str(out),
        ]
    )
    assert status == 130
    record = json.loads(out.read_text())
    assert record["optimization"]["status"] == "interrupted"
    assert record["evaluations"] == 1 + 2 * 8  # the start and the two generations run
    assert "resume" in capsys.readouterr().err
    assert read_checkpoint(ckpt).state.generations == 1


@pytest.mark.heavy
def test_killed_run_resumes_to_the_uninterrupted_result(problem, long_run, tmp_path):
    """SIGKILL a CLI run mid-way (no chance to clean up), resume it from its checkpoint."""
    ckpt = tmp_path / "run.ckpt"
    cmd = [sys.executable, "-m", "drake_jump.cli", "optimize", *LONG_CLI, "--checkpoint", str(ckpt)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        generations = 0
        while generations < 3:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            if ckpt.exists():
                generations = read_checkpoint(ckpt).state.generations
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
    state = read_checkpoint(ckpt).state
    assert proc.returncode == -signal.SIGKILL
    assert state.phase == "cmaes" and state.evaluations < LONG_BUDGET  # killed mid-run
    resumed = optimize(problem, long_settings(), checkpoint=ckpt, resume=True)
    assert resumed.resumed
    same_run(long_run, resumed)


# ----------------------------------------------------------------------------- record


def test_result_record_has_the_simulate_keys(small_run, capsys, tmp_path):
    record = result_record(small_run, command="test")
    main(["simulate", "--json", str(tmp_path / "sim.json")])
    simulate_keys = set(json.loads((tmp_path / "sim.json").read_text()))
    assert simulate_keys <= set(record)
    assert {"switch_times_s", "evaluations", "wall_time_s", "optimization"} <= set(record)
    ts = [record["switch_times_s"][m] for m in MUSCLE_NAMES]
    assert ts == small_run.switch_times_s.tolist()
    # the Diagram re-simulation agrees with the optimiser's engine to 0.01 mm
    assert record["apex_height_m"] == pytest.approx(small_run.apex_height_m, abs=1e-5)
    o = record["optimization"]
    assert o["switch_order"][0] == min(MUSCLE_NAMES, key=lambda m: record["switch_times_s"][m])
    assert min(o["switch_times_relative_to_first_s"].values()) == 0.0
    assert len(o["history"]) == small_run.generations
    assert o["settings"]["cmaes"]["popsize"] == 8
    prov = record["provenance"]
    assert prov["parameter_set"] == "revised" and prov["command"] == "test"
    assert "version" in prov and prov["manipulations"] == []


def test_cli_json_to_stdout(capsys):
    status = main(
        ["optimize", "--popsize", "8", "--max-evaluations", "16", "--no-progress", "--json", "-"]
    )
    assert status == 0
    record = json.loads(capsys.readouterr().out)
    assert record["evaluations"] == 1 + 8  # the start, then the one generation that fits
    assert set(record["switch_times_s"]) == set(MUSCLE_NAMES)
    assert record["wall_time_s"] > 0


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"bounds": {"GAS": (0.3, 0.1)}}, "bounds of GAS are inverted"),
        ({"bounds": {"GAS": (0.1, 0.1)}}, "bounds of GAS are empty"),
        ({"lower_s": 0.2, "upper_s": 0.1}, "inverted"),
        ({"lower_s": -0.1}, "must be >= 0"),
        ({"upper_s": 0.1}, "lies outside"),
        ({"bounds": {"HAM": (0.0, 0.3)}}, "HAM is the fixed reference"),
        ({"bounds": {"TOE": (0.0, 0.3)}}, "unknown muscle 'TOE'"),
        ({"reference_muscle": "TOE"}, "reference muscle 'TOE'"),
        ({"scale_s": 0.0}, "scale of SOL: must be > 0"),
        ({"initial_switch_times": [0.1] * 5}, "expected 6 values"),
    ],
)
def test_bad_variables(kwargs, message):
    with pytest.raises(InputError, match=message):
        SwitchTimeVariables.create(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"max_evaluations": 0}, "budget"),
        ({"max_evaluations": 5}, "less than one CMA-ES generation"),
        ({"method": "ga"}, "unknown optimizer 'ga'"),
        ({"seed": -1}, "seed: must be >= 0"),
        ({"nlopt": lambda: NloptSettings(algorithm="LD_SLSQP")}, "derivative-free"),
        ({"cmaes": lambda: CmaesSettings(popsize=1)}, "popsize"),
    ],
)
def test_bad_settings(kwargs, message):
    """Each back end's settings check themselves (so they are made inside the check)."""
    with pytest.raises(InputError, match=message):
        OptimizerSettings(**{k: v() if callable(v) else v for k, v in kwargs.items()})


def test_unreachable_scheduler(problem, tmp_path):
    ckpt = tmp_path / "run.ckpt"
    t0 = time.monotonic()
    with pytest.raises(SchedulerError, match="cannot reach the Dask scheduler"):
        optimize(problem, SMALL, scheduler=UNREACHABLE, checkpoint=ckpt, connect_timeout_s=1)
    assert time.monotonic() - t0 < 10
    assert not ckpt.exists()
    with pytest.raises(InputError, match="either a number of workers or a Dask scheduler"):
        PopulationEvaluator(problem.spec(), workers=2, scheduler=UNREACHABLE)


def test_checkpoint_of_another_problem(model, problem, small_run, tmp_path):
    path = tmp_path / "run.ckpt"
    optimize(problem, SMALL, checkpoint=path)
    before = path.read_bytes()
    ramp = OptimalControlProblem.create(model, SwitchTimeVariables.create(ramp_rate=20.0))
    with pytest.raises(CheckpointError, match="another problem .*ramp_rate_per_s"):
        optimize(ramp, SMALL, checkpoint=path, resume=True)
    bounds = OptimalControlProblem.create(model, SwitchTimeVariables.create(upper_s=0.4))
    with pytest.raises(CheckpointError, match="another problem .*variables"):
        optimize(bounds, SMALL, checkpoint=path, resume=True)
    seed = OptimizerSettings(seed=9, max_evaluations=40, cmaes=CmaesSettings(popsize=8))
    with pytest.raises(CheckpointError, match="optimizer seed"):
        optimize(problem, seed, checkpoint=path, resume=True)
    with pytest.raises(CheckpointError, match="checkpoint exists"):
        optimize(problem, SMALL, checkpoint=path)  # without resume: never overwritten
    assert path.read_bytes() == before


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "not a readable"),
        (b"\x80\x05garbage", "not a readable"),
        (pickle.dumps({"format": "something else"}), "not a drake_jump optimisation"),
        (pickle.dumps(os.getcwd), "not a readable"),  # a global outside the allowed modules
    ],
)
def test_corrupt_checkpoint(problem, tmp_path, content, message):
    path = tmp_path / "run.ckpt"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match=message):
        optimize(problem, SMALL, checkpoint=path, resume=True)
    assert path.read_bytes() == content


def test_truncated_checkpoint(problem, tmp_path):
    path = tmp_path / "run.ckpt"
    optimize(problem, SMALL, checkpoint=path)
    cut = path.read_bytes()[:-100]
    path.write_bytes(cut)
    with pytest.raises(CheckpointError, match="not a readable"):
        optimize(problem, SMALL, checkpoint=path, resume=True)
    assert path.read_bytes() == cut


def run_cli(args: list[str], capsys) -> tuple[int, str]:
    status = main(["optimize", "--no-progress", *args])
    return status, capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--bounds", "GAS=0.3:0.1"], "bounds of GAS are inverted"),
        (["--bounds", "GAS=0.2:0.2"], "bounds of GAS are empty"),
        (["--lower", "0.3", "--upper", "0.2"], "inverted"),
        (["--bounds", "GAS:0.1"], "expected MUSCLE=LO:HI"),
        (["--max-evaluations", "0"], "--max-evaluations: must be >= 1"),
        (["--resume"], "--resume needs --checkpoint"),
        (["--scheduler", UNREACHABLE, "--connect-timeout", "1"], "cannot reach the Dask scheduler"),
        (["--workers", "0"], "workers: must be a whole number >= 1"),
        (["--threads", "0"], "threads: must be a whole number >= 1"),
        (["--threads", "2", "--workers", "2"], "threads: only for an evaluation in this"),
        (["--nlopt-algorithm", "LD_MMA", "--optimizer", "nlopt"], "derivative-free"),
    ],
)
def test_cli_bad_input(args, message, capsys, tmp_path):
    out = tmp_path / "result.json"
    status, err = run_cli([*args, "--json", str(out)], capsys)
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drake-jump optimize: error:")
    assert message in lines[0]
    assert not out.exists()


def test_cli_bad_checkpoints(problem, small_run, capsys, tmp_path):
    path = tmp_path / "run.ckpt"
    path.write_bytes(b"not a pickle")
    out = tmp_path / "result.json"
    status, err = run_cli(["--checkpoint", str(path), "--resume", "--json", str(out)], capsys)
    assert status == 2 and "not a readable" in err and len(err.strip().splitlines()) == 1
    path.unlink()
    optimize(problem, SMALL, checkpoint=path)
    before = path.read_bytes()
    status, err = run_cli(
        ["--checkpoint", str(path), "--resume", "--ramp-rate", "20", "--json", str(out)], capsys
    )
    assert status == 2 and "another problem" in err
    status, err = run_cli(["--checkpoint", str(path), "--json", str(out)], capsys)
    assert status == 2 and "checkpoint exists" in err
    status, err = run_cli(["--checkpoint", str(tmp_path / "no" / "x.ckpt")], capsys)
    assert status == 2 and "folder does not exist" in err
    assert path.read_bytes() == before and not out.exists()


def test_spec_carries_only_plain_data(problem):
    spec = problem.spec()
    assert isinstance(spec, EvaluationSpec)
    clone = pickle.loads(pickle.dumps(spec))
    assert clone.key == spec.key
    assert clone.parameters == problem.model.parameters.to_dict()


def test_stall_needs_a_gathered_population(problem):
    """The stall test stops CMA-ES only when the best has stopped improving *and* the
    population's median has come within stall_median_gap_m of it."""
    c = CmaesSettings(popsize=8, stall_tol_m=1e-6, stall_generations=3, stall_median_gap_m=1e-5)
    n = len(problem.variables.names)

    def history(bests, median_gap):
        return [
            {"phase": "cmaes", "best_apex_m": b, "generation_median_apex_m": b - median_gap}
            for b in bests
        ]

    flat = [1.4, 1.4 + 2e-6, 1.4 + 2e-6, 1.4 + 2e-6, 1.4 + 2.5e-6]
    assert c.stalled(history(flat, 5e-6), n)
    assert not c.stalled(history(flat, 5e-4), n)  # still exploring
    assert not c.stalled(history([1.4, 1.4, 1.4, 1.4 + 1e-5, 1.4 + 2e-5], 5e-6), n)  # improving
    assert not c.stalled(history(flat[:3], 0.0), n)  # too few generations


# ----------------------------------------------------------------------------- problem


def test_problem_of_the_squat_jump(model, problem):
    """The default problem: the switch times of a squat jump from the set's default
    posture, on the compiled engine, without a depth limit."""
    assert isinstance(problem.variables, SwitchTimeVariables)
    assert problem.family is SwitchTimeControl
    assert problem.model is model  # the squat jump needs no heel contact
    assert problem.initial_state == model.equilibrium()
    assert problem.engine == "compiled" and problem.minimum_cm_height_m is None
    x = problem.variables.initial
    assert problem.control(x) == problem.variables.control(x)
    d = problem.describe()
    assert d["family"] == "switch_time" and d["variables"]["family"] == "switch_time"
    assert d["initial_state"] == {"equilibrium_of_posture_phi": list(model.parameters.posture())}
    json.dumps(d)  # JSON-ready


def test_objective_is_the_apex_less_the_penalties(model):
    """A squat jump that stays on the floor scores its CM height (no penalty); a depth
    limit costs DEPTH_PENALTY per metre below it, only for a jump that took off."""
    from drake_jump.ocp.problem import DEPTH_PENALTY

    squat = OptimalControlProblem.create(model)
    assert squat.objective(JumpOutcome(1.4, 0.3, True, 0.5)) == 1.4
    assert squat.objective(JumpOutcome(0.74, math.inf, False)) == 0.74
    assert math.isnan(squat.objective(parallel.FAILED))
    limited = OptimalControlProblem.create(model, minimum_cm_height=0.7)
    assert limited.minimum_cm_height_m == 0.7
    assert limited.objective(JumpOutcome(1.4, 0.3, True, 0.8)) == 1.4
    assert limited.objective(JumpOutcome(1.4, 0.3, True, 0.6)) == pytest.approx(
        1.4 - DEPTH_PENALTY * 0.1
    )
    assert limited.objective(JumpOutcome(0.74, math.inf, False, 0.6)) == 0.74
    squat_cm = model.cm_height(model.parameters.posture("squat"))
    by_name = OptimalControlProblem.create(model, minimum_cm_height="squat")
    assert by_name.minimum_cm_height_m == squat_cm
    for bad, message in [
        ("deep", "unknown posture 'deep'"),
        (0.0, "must be > 0 m"),
        (math.inf, "must be finite"),
    ]:
        with pytest.raises(InputError, match=message):
            OptimalControlProblem.create(model, minimum_cm_height=bad)
    with pytest.raises(InputError, match="expected DecisionVariables"):
        OptimalControlProblem.create(model, variables=[0.1] * 6)


def test_problems_differ_in_their_descriptions(model, problem):
    ramp = OptimalControlProblem.create(model, SwitchTimeVariables.create(ramp_rate=20.0))
    assert ramp.describe()["variables"]["ramp_rate_per_s"] == 20.0
    assert ramp.describe() != problem.describe()
    assert opt.run_fingerprint(ramp, SMALL) != opt.run_fingerprint(problem, SMALL)
    assert opt.run_fingerprint(problem, SMALL) == opt.run_fingerprint(
        problem, replace(SMALL, max_evaluations=80)
    )


# ----------------------------------------------------------------------------- engines


def test_unknown_engine(model):
    with pytest.raises(InputError, match="unknown engine 'fast': use one of compiled, diagram"):
        OptimalControlProblem.create(model, engine="fast")
    with pytest.raises(InputError, match="unknown engine"):
        make_evaluator(model, "fast")


def test_an_unavailable_compiled_engine_is_an_error_not_the_diagram(model, monkeypatch):
    """No silent fallback: a compiled path that failed to import is an error naming the
    cause, for the default engine too."""
    monkeypatch.setitem(engines.ENGINES, "compiled", None)
    monkeypatch.setattr(engines, "_COMPILED_IMPORT_ERROR", "ModuleNotFoundError: no numba")
    for engine in (None, "compiled"):
        with pytest.raises(EngineUnavailableError, match="compiled is not available.*no numba"):
            OptimalControlProblem.create(model, engine=engine)
    with pytest.raises(EngineUnavailableError, match="no numba"):
        make_evaluator(model, "compiled")
    assert isinstance(make_evaluator(model, "diagram"), DiagramEvaluator)


def test_a_generated_module_that_fails_to_import_is_an_engine_error(model, monkeypatch):
    class Broken:
        def __init__(self, model, **options):
            raise ImportError("generated skeleton module")

    monkeypatch.setitem(engines.ENGINES, "compiled", Broken)
    with pytest.raises(EngineUnavailableError, match="compiled is not available.*skeleton"):
        make_evaluator(model, "compiled")


def test_the_diagram_tracks_the_lowest_cm_only_for_a_limit(model):
    def worker_evaluator(p):
        parallel._CACHE.evaluators = {}
        return parallel._evaluator_for(p.spec())[0]

    free = OptimalControlProblem.create(model, engine="diagram")
    limited = OptimalControlProblem.create(model, engine="diagram", minimum_cm_height=0.5)
    assert worker_evaluator(free).track_lowest_cm is False
    assert worker_evaluator(limited).track_lowest_cm is True
    x = free.variables.initial
    (a,) = PopulationEvaluator(free.spec())(x)
    (b,) = PopulationEvaluator(limited.spec())(x)
    assert a.lowest_cm_height_m == math.inf and b.lowest_cm_height_m < 1.0
    assert a.apex_height_m == b.apex_height_m


def test_spec_pickles_with_its_variables(problem):
    spec = problem.spec()
    clone = pickle.loads(pickle.dumps(spec))
    assert clone.variables == problem.variables
    assert clone.size == len(problem.variables.names) == 5
    with pytest.raises(InputError, match=r"expected \(n, 5\) decision vectors"):
        PopulationEvaluator(spec)(np.zeros((1, 6)))


# ----------------------------------------------------------------------------- record keys

OPTIMIZE_JSON_KEYS = {
    "apex_height_m", "ce_work_J", "effective_energy_gain_J", "efficacy_ratio",
    "energy_balance_residual_J", "evaluations", "initial_cm_height_m", "initial_state",
    "manipulations", "model", "mtc_work_J", "optimization", "parameters",
    "peak_vertical_grf_N", "peak_vertical_grf_body_weights", "provenance", "ramp_rate_per_s",
    "rise_m", "se_work_J", "stim0", "switch_times_s", "takeoff_cm_height_m",
    "takeoff_horizontal_velocity_m_s", "takeoff_joint_angles_deg", "takeoff_time_s",
    "takeoff_vertical_velocity_m_s", "total_mtc_work_J", "version", "wall_time_s",
}  # fmt: skip
"""The keys of ``drake-jump optimize --json`` (drake_jump 0.1.0)."""
OPTIMIZATION_KEYS = {
    "backend", "decision_vector_s", "engine", "engine_apex_height_m", "failed_evaluations",
    "fingerprint", "generations", "history", "method", "resumed", "settings", "status",
    "stop_reason", "switch_order", "switch_times_relative_to_first_s", "variables",
}  # fmt: skip
"""The keys of its ``optimization``."""


def test_result_record_keeps_the_keys_of_optimize_json(small_run):
    record = result_record(small_run, command="test")
    assert OPTIMIZE_JSON_KEYS <= set(record)
    assert OPTIMIZATION_KEYS <= set(record["optimization"])
    assert record["optimization"]["control"] == small_run.control.to_dict()
    assert record["control"] == small_run.control.to_dict()
    assert np.array_equal(small_run.control.switch_on_times, small_run.switch_times_s)
