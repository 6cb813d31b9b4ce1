"""Benchmark: the optimiser back ends, evaluations and wall time to reach the optimum.

Run: .venv/bin/python benchmarks/bench_optimize.py [--seeds 0 1 2] [--parallel] [--diagram]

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
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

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
    args = parser.parse_args()
    print(
        f"drake_jump {drake_jump.__version__}; {os.cpu_count()} cores; load average "
        f"{', '.join(f'{v:.2f}' for v in os.getloadavg())}",
        flush=True,
    )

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
