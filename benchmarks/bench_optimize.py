"""Benchmark: the optimiser back ends, evaluations and wall time to reach the optimum.

Run: .venv/bin/python benchmarks/bench_optimize.py [--seeds 0 1 2] [--parallel] [--diagram]
     .venv/bin/python benchmarks/bench_optimize.py --start-up [--repeat 3]   (start-up only)

Problem: the default one (revised set, squat posture, equilibrium start, bang-bang,
five free switch times, HAM fixed, bounds 0-0.5 s, start at the published run A).
Every back end runs with its default settings and budget. The "optimum" is the best
apex found by any run here; for each run the script prints the evaluations and the
wall time until its best came within 0.1 mm and within 0.01 mm of it, and where it
stopped. Times are warm (the engine compiled and built once beforehand, its cost shown
separately), except the first line: the default command in a new process, which is
what a user waits for. ``--parallel`` adds the default run on a process pool and on a
Dask LocalCluster (2 workers each, started cold: the workers build and compile their
evaluators); ``--diagram`` adds one CMA-ES run on the Diagram engine (minutes).
The acceptance check closes the output: the optimum against the published run A's
apex (1.4330 m) and the spread of the CMA-ES seeds.

It opens with the start-up accounting: the wall time of the default ``drake-jump
optimize --no-progress --json FILE`` in a fresh process, split into interpreter start,
imports, model (SDF, plant, Diagram), equilibrium, the compiled path's code generation
and module loading, the first jump (numba compiling, or loading its cache), simulation,
the optimiser's own work, checkpoint writes, the progress bar, the final Diagram re-run
of the optimum and the file writes; once with the disk caches warm and once with empty
ones (``DRAKE_JUMP_CACHE`` and ``NUMBA_CACHE_DIR`` pointed at new folders: the first use
on a new machine). Then the targets of the start-up work side by side with the figures
before it, and the wall time of ``drake-jump study strengthening``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import drake_jump
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp.optimizer import OptimizerSettings, optimize
from drake_jump.ocp.parallel import PopulationEvaluator
from drake_jump.ocp.problem import OptimalControlProblem

PUBLISHED_RUN_A_APEX_M = 1.4330
"""m: apex of stored_run_A (its own start, the original authors' optimisation)."""
SEED_AGREEMENT_M = 0.5e-3
"""m: the acceptance bar for the CMA-ES seeds."""
THRESHOLDS_M = (1e-4, 1e-5)
"""m: 'reached the optimum' = best within this of the best of all runs."""


PREVIOUS_S = {"warm": 11.0, "cold": 13.9, "study": 27.0}
"""s: the wall times before the start-up work (the same commands, measured the same way
on this machine): optimize with warm caches, with empty caches, and the study."""
TARGET_S = {"warm": 3.0, "cold": 10.0, "study": 12.0}
"""s: what the start-up work aimed at."""

ACCOUNT = r"""
import json, sys, time
T0 = time.perf_counter()
from drake_jump.cli.main import main as cli_main
T_IMPORTS = time.perf_counter() - T0

import drake_jump.cli.optimize as cli_optimize
import drake_jump.fast.evaluator as fast_evaluator
import drake_jump.ocp.optimizer as optimizer
import drake_jump.ocp.parallel as parallel
import drake_jump.ocp.problem as problem
import drake_jump.sim.model as sim_model

import threading
MAIN, LOCAL = threading.main_thread(), threading.local()
SPENT = {}  # phase -> s, on this (the main) thread
THREADS = {}  # evaluation thread -> {phase: s}: the first jump and its loading there

def timed(owner, name, phase, static=None, first=None):
    original = getattr(owner, name)
    function = original.__func__ if static else original
    calls = []

    def wrapper(*args, **kwargs):
        stack = LOCAL.__dict__.setdefault("stack", [])  # each thread's own nesting
        t = time.perf_counter()
        stack.append(0.0)
        try:
            return function(*args, **kwargs)
        finally:
            total = time.perf_counter() - t
            nested = stack.pop()
            key = first if first is not None and not calls else phase
            calls.append(1)
            thread = threading.current_thread()
            spent = SPENT if thread is MAIN else THREADS.setdefault(thread, {})
            spent[key] = spent.get(key, 0.0) + total - nested
            if stack:
                stack[-1] += total

    setattr(owner, name, static(wrapper) if static else wrapper)

timed(cli_optimize, "jump_model", "model")
timed(sim_model.Model, "equilibrium", "equilibrium")
timed(problem.OptimalControlProblem, "create", "model", static=classmethod)
timed(parallel.PopulationEvaluator, "__init__", "codegen + compiled load")
timed(fast_evaluator.CompiledEvaluator, "compiled", "codegen + compiled load")
timed(parallel.PopulationEvaluator, "__call__", "simulation")
FIRST = "first jump (compile or load)"
timed(fast_evaluator.CompiledEvaluator, "takeoff", "simulation", first=FIRST)
timed(cli_optimize, "optimize", "optimiser")
timed(optimizer, "write_checkpoint", "checkpoint writes")
timed(optimizer, "tqdm", "progress bar")
timed(cli_optimize, "result_record", "Diagram re-run of the optimum")
timed(cli_optimize, "emit_json", "file writes")
code = cli_main(["optimize", "--no-progress", "--json", sys.argv[1], *sys.argv[2:]])
total = time.perf_counter() - T0
# the main thread waits in "simulation" while the threads load (or compile) the compiled
# path and run the first jump: those are their own phases
# the main thread waits in "simulation" while the evaluation threads, side by side, load
# (or compile) the compiled path and run their first jump: the slowest thread's times
# of those are their phases (wall time), the rest is simulation
for phase in {p for spent in THREADS.values() for p in spent} - {"simulation"}:
    slowest = max(spent.get(phase, 0.0) for spent in THREADS.values())
    SPENT[phase] = SPENT.get(phase, 0.0) + slowest
    SPENT["simulation"] = SPENT.get("simulation", 0.0) - slowest
SPENT["imports"] = T_IMPORTS
SPENT["rest of the command (parse, print)"] = total - sum(SPENT.values())
record = json.load(open(sys.argv[1]))
print(json.dumps({"code": code, "total": total, "spent": SPENT,
                  "evaluations": record["evaluations"]}), file=sys.stderr)
"""
"""A fresh process: the default optimize command with each phase timed (exclusive of the
phases nested in it); prints its accounting as JSON on stderr."""

PHASES = (
    "interpreter start",
    "imports",
    "model",
    "equilibrium",
    "codegen + compiled load",
    "first jump (compile or load)",
    "simulation",
    "optimiser",
    "checkpoint writes",
    "progress bar",
    "Diagram re-run of the optimum",
    "file writes",
    "rest of the command (parse, print)",
)


def cold_env(root: Path) -> dict[str, str]:
    """The environment of a first use on a new machine: empty disk caches in ``root``."""
    return dict(
        os.environ,
        DRAKE_JUMP_CACHE=str(root / "drake_jump"),
        NUMBA_CACHE_DIR=str(root / "numba"),
    )


def account(env: dict[str, str] | None = None, checkpoint: bool = False) -> dict:
    """The accounting of one fresh-process optimize (:data:`ACCOUNT`), with its wall time
    seen from outside (``interpreter start`` is the difference); with ``checkpoint`` the
    run writes a checkpoint after every generation."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "result.json"
        extra = ["--checkpoint", str(Path(folder) / "run.ckpt")] if checkpoint else []
        t0 = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-c", ACCOUNT, str(out), *extra],
            env=env,
            cwd=folder,
            capture_output=True,
            text=True,
            check=True,
        )
        wall = time.perf_counter() - t0
    data = json.loads(done.stderr.strip().splitlines()[-1])
    data["wall"] = wall
    data["spent"]["interpreter start"] = wall - data["total"]
    return data


def cli_wall(args: list[str], env: dict[str, str] | None = None) -> float:
    """Wall time (s) of ``drake-jump ARGS`` in a fresh process."""
    with tempfile.TemporaryDirectory() as folder:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "drake_jump.cli", *[a.replace("{tmp}", folder) for a in args]],
            env=env,
            cwd=folder,
            check=True,
            capture_output=True,
        )
        return time.perf_counter() - t0


def start_up(repeat: int) -> None:
    """Print the start-up accounting (warm and cold) and the targets' rows."""
    account()  # the caches warm (the first run after a change compiles)
    warm = [account() for _ in range(repeat)]
    with tempfile.TemporaryDirectory() as root:
        cold = [account(cold_env(Path(root) / str(i))) for i in range(repeat)]
    print(
        f"\nwall time of one `drake-jump optimize --no-progress --json FILE` in a fresh "
        f"process, median of {repeat} (s):"
    )
    print(f"  {'phase':40s} {'warm caches':>12s} {'empty caches':>13s}")
    for phase in PHASES:
        w = statistics.median(r["spent"].get(phase, 0.0) for r in warm)
        c = statistics.median(r["spent"].get(phase, 0.0) for r in cold)
        print(f"  {phase:40s} {w:12.2f} {c:13.2f}")
    w_wall = statistics.median(r["wall"] for r in warm)
    c_wall = statistics.median(r["wall"] for r in cold)
    print(f"  {'total (wall)':40s} {w_wall:12.2f} {c_wall:13.2f}")
    for label, runs in (("warm", warm), ("empty caches", cold)):
        overhead = statistics.median(r["wall"] - r["spent"]["simulation"] for r in runs)
        print(f"  everything but simulation, {label}: {overhead:.2f} s")
    jumps = {r["evaluations"] for r in warm + cold}
    sim = statistics.median(r["spent"]["simulation"] for r in warm)
    print(
        f"  jumps per run: {', '.join(map(str, sorted(jumps)))}; simulation "
        f"{sim / max(jumps) * 1e3:.2f} ms per jump (warm)"
    )
    study = []
    for _ in range(max(1, repeat // 2)):
        study.append(cli_wall(["study", "strengthening", "--out", "{tmp}/study"]))
    s_wall = statistics.median(study)
    plain = statistics.median(
        cli_wall(["optimize", "--no-progress", "--json", "{tmp}/o.json"]) for _ in range(repeat)
    )
    print(f"  the plain command (no timers): {plain:.2f} s warm")
    ckpt = account(checkpoint=True)
    print(
        f"  with --checkpoint FILE: {ckpt['spent'].get('checkpoint writes', 0.0):.2f} s of "
        f"checkpoint writes (one per generation) in {ckpt['wall']:.2f} s wall"
    )
    print(
        f"\n{'target':58s} {'previous':>9s} {'now':>7s} {'target':>7s}   (load average "
        f"{', '.join(f'{v:.2f}' for v in os.getloadavg())})"
    )
    rows = (
        ("`drake-jump optimize`, fresh process, disk caches warm", "warm", plain),
        ("the same with empty caches (a new machine)", "cold", c_wall),
        ("`drake-jump study strengthening --out DIR` (warm)", "study", s_wall),
    )
    for label, key, now in rows:
        print(f"{label:58s} {PREVIOUS_S[key]:8.1f}s {now:6.1f}s {TARGET_S[key]:6.1f}s")
    print(
        f"study strengthening wall time: {s_wall:.1f} s "
        f"(median of {len(study)}; {', '.join(f'{v:.1f}' for v in study)})",
        flush=True,
    )


def reached(result, best: float, threshold: float) -> tuple[int, float] | None:
    """(evaluations, wall time s) at the first history entry within ``threshold`` of ``best``."""
    for entry in result.history:
        if entry["best_apex_m"] >= best - threshold:
            return entry["evaluations"], entry["wall_time_s"]
    return None


def cold_cli_run() -> tuple[float, dict]:
    """The default ``drake-jump optimize`` in a new process: wall time and its JSON."""
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "drake_jump.cli", "optimize", "--no-progress", "--json", "-"],
        check=True,
        capture_output=True,
        text=True,
    )
    return time.perf_counter() - t0, json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--parallel", action="store_true")
    parser.add_argument("--diagram", action="store_true")
    parser.add_argument("--start-up", action="store_true", help="only the start-up accounting")
    parser.add_argument("--repeat", type=int, default=3, help="start-up runs per row")
    args = parser.parse_args()
    print(
        f"drake_jump {drake_jump.__version__}; {os.cpu_count()} cores; load average "
        f"{', '.join(f'{v:.2f}' for v in os.getloadavg())}",
        flush=True,
    )
    start_up(args.repeat)
    print(f"load average {', '.join(f'{v:.2f}' for v in os.getloadavg())}", flush=True)
    if args.start_up:
        return

    cold_s, cold = cold_cli_run()
    print(
        f"default `drake-jump optimize` in a new process: {cold_s:.1f} s wall, "
        f"{cold['evaluations']} jumps, apex {cold['apex_height_m']:.5f} m (Diagram re-run), "
        f"{cold['optimization']['status']}",
        flush=True,
    )

    model = drake_jump.load_model("revised")
    problem = OptimalControlProblem.create(model)
    t0 = time.perf_counter()
    evaluator = PopulationEvaluator(problem.spec())
    start = evaluator(problem.variables.initial[None, :])[0]
    warm_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    n_timing = 200
    evaluator(np.tile(problem.variables.initial, (n_timing, 1)))
    per_jump = (time.perf_counter() - t0) / n_timing
    print(
        f"engine {problem.engine}: build + first jump {warm_s:.1f} s, then "
        f"{per_jump * 1e3:.2f} ms per jump; start (run A times) apex "
        f"{start.apex_height_m:.5f} m",
        flush=True,
    )

    runs: list[tuple[str, object]] = []
    for seed in args.seeds:
        runs.append((f"cmaes seed {seed}", optimize(problem, OptimizerSettings(seed=seed))))
        print(f"  done: {runs[-1][0]}", flush=True)
    runs.append(("nlopt (BOBYQA)", optimize(problem, OptimizerSettings(method="nlopt"))))
    runs.append(
        ("cmaes+nlopt seed 0", optimize(problem, OptimizerSettings(method="cmaes+nlopt", seed=0)))
    )
    if args.parallel:
        runs.append(
            (
                "cmaes seed 0, process pool x2 (cold)",
                optimize(problem, OptimizerSettings(seed=0), workers=2),
            )
        )
        from distributed import Client, LocalCluster

        with (
            LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            Client(cluster) as client,
        ):
            runs.append(
                (
                    "cmaes seed 0, Dask LocalCluster x2 (cold)",
                    optimize(problem, OptimizerSettings(seed=0), scheduler=client),
                )
            )
            runs.append(
                (
                    "cmaes seed 0, Dask LocalCluster x2 (warm)",
                    optimize(problem, OptimizerSettings(seed=0), scheduler=client),
                )
            )
    if args.diagram:
        diagram = OptimalControlProblem.create(model, engine="diagram")
        runs.append(
            (
                "cmaes seed 0, Diagram engine, process pool x2",
                optimize(diagram, OptimizerSettings(seed=0), workers=2),
            )
        )

    best = max(r.apex_height_m for _, r in runs)
    print(f"\nbest apex of all runs: {best:.6f} m")
    header = (
        f"{'run':44s} {'apex m':>9s} {'evals':>6s} {'wall s':>7s}"
        + "".join(f" {f'to {t * 1e3:g} mm':>15s}" for t in THRESHOLDS_M)
        + "  stop"
    )
    print(header)
    for name, r in runs:
        cells = []
        for t in THRESHOLDS_M:
            hit = reached(r, best, t)
            cells.append(f"{hit[0]:>6d} / {hit[1]:5.1f}s" if hit else f"{'not reached':>15s}")
        print(
            f"{name:44s} {r.apex_height_m:9.6f} {r.evaluations:6d} {r.wall_time_s:7.2f}"
            + "".join(f" {c:>15s}" for c in cells)
            + f"  {r.status}: {r.stop_reason}"
        )

    cmaes = [r for name, r in runs if name.startswith("cmaes seed") and "," not in name]
    apexes = np.array([r.apex_height_m for r in cmaes])
    spread = apexes.max() - apexes.min()
    print("\nacceptance (default CMA-ES, seeds " + ", ".join(map(str, args.seeds)) + "):")
    print(
        f"  optimum {apexes.max():.6f} m vs published run A {PUBLISHED_RUN_A_APEX_M:.4f} m: "
        f"{'beats it' if apexes.min() > PUBLISHED_RUN_A_APEX_M else 'DOES NOT beat it'} by "
        f"{(apexes.min() - PUBLISHED_RUN_A_APEX_M) * 1e3:.2f} mm (worst seed)"
    )
    print(
        f"  seeds agree within {spread * 1e3:.4f} mm "
        f"({'within' if spread <= SEED_AGREEMENT_M else 'OUTSIDE'} 0.5 mm)"
    )
    print(f"  {'seed':>6s} " + "".join(f"{m:>8s}" for m in MUSCLE_NAMES) + "   order")
    for seed, r in zip(args.seeds, cmaes, strict=True):
        print(
            f"  {seed:6d} "
            + "".join(f"{t * 1e3:8.2f}" for t in r.relative_switch_times_s)
            + "   "
            + " -> ".join(r.switch_order)
        )
    print("  (switch times in ms after the first)")


if __name__ == "__main__":
    main()
