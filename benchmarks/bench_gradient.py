"""The jump's gradient (drake_jump.fast.gradient) and the gradient back end, on this machine.

Prints, per family: the largest relative error of the gradient against central
differences of whole jumps (both at rtol 1e-10; 0.02 ms steps) over random controls, and
the cost of one gradient in jump-times (its wall time over that of one plain jump on the
same engine, median of repeats); then the default squat optimum from the initial guess
and from CMA-ES's early stop, and the stronger model re-optimised from the reference's
optimum: apex, evaluations, wall time.

    .venv/bin/python benchmarks/bench_gradient.py [--controls 20]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from doc_tables import ROOT, publish  # benchmarks/doc_tables.py, beside this script

import drake_jump
from drake_jump.control.free import FreeStimulationVariables
from drake_jump.control.switch_time import SwitchTimeVariables
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.fast.gradient import GradientEvaluator
from drake_jump.model.manipulations import apply_manipulations
from drake_jump.ocp.multistart import multistart
from drake_jump.ocp.optimizer import GradientSettings, OptimizerSettings, optimize
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.sim.model import manipulated_model

ROWS: list[str] = []
BEGIN = "<!-- gradient table: written by benchmarks/bench_gradient.py -->"
END = "<!-- end of gradient table -->"


def _timed(function, repeats=7):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        function()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def accuracy_and_cost(name, problem, controls, rng):
    v = problem.variables
    default = CompiledEvaluator(problem.model)
    tight = CompiledEvaluator(problem.model, rtol=1e-10, atol=1e-12)
    gradient, tight_gradient = GradientEvaluator(default), GradientEvaluator(tight)
    worst, costs, stiff = 0.0, [], 0
    for _ in range(controls):
        x = np.clip(v.initial + rng.normal(size=v.initial.size) * v.scale, v.lower, v.upper)
        found = tight_gradient(v, x, problem.initial_state, problem.objective)
        for i in range(len(x)):
            step = 1e-3 * v.scale[i]
            a, b = x.copy(), x.copy()
            a[i], b[i] = max(v.lower[i], x[i] - step), min(v.upper[i], x[i] + step)
            fa = problem.objective(tight(v.control(a), problem.initial_state))
            fb = problem.objective(tight(v.control(b), problem.initial_state))
            reference = (fb - fa) / (b[i] - a[i])
            if reference != 0.0 and v.names[i] not in found.whole_jumps:
                worst = max(worst, abs(found.gradient[i] - reference) / abs(reference))
        stiff += bool(found.whole_jumps)
        gradient(v, x, problem.initial_state, problem.objective)  # compiled
        jump = _timed(lambda x=x: default(v.control(x), problem.initial_state))
        grad = _timed(lambda x=x: gradient(v, x, problem.initial_state, problem.objective), 3)
        costs.append(grad / jump)
    print(
        f"| {name} | {len(v.names)} | {controls} | {worst:.1e} | {statistics.median(costs):.1f} |",
        flush=True,
    )


def optimisation(label, problem, settings):
    t = time.perf_counter()
    result = optimize(problem, settings)
    took = time.perf_counter() - t
    row = f"| {label} | {result.apex_height_m:.5f} | {result.evaluations} | {took:.1f} |"
    print(row, flush=True)
    ROWS.append(row)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controls", type=int, default=20)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    model = drake_jump.load_model("revised")
    families = {
        "switch times": SwitchTimeVariables.create(),
        "switch times, ramp 10/s": SwitchTimeVariables.create(ramp_rate=10.0),
        "free form, 20 nodes": FreeStimulationVariables.create(nodes=20),
    }
    accuracy = []
    for name, variables in families.items():
        n = args.controls if len(variables.names) < 20 else max(1, args.controls // 10)
        problem = OptimalControlProblem.create(model, variables)
        accuracy.append(accuracy_and_cost(name, problem, n, rng))
    problem = OptimalControlProblem.create(model)
    for solver in ("lbfgs", "snopt", "ipopt"):
        settings = OptimizerSettings(method="gradient", gradient=GradientSettings(solver=solver))
        optimisation(f"gradient ({solver}) from run A's switch times", problem, settings)
    reference = optimisation("CMA-ES (the default)", problem, OptimizerSettings())
    t = time.perf_counter()
    optima = multistart(problem, 12)
    took = time.perf_counter() - t
    ROWS.append(
        f"| gradient from 12 space-filling starts (`--starts 12`): best of "
        f"{len(optima)} optima | {optima[0].apex_height_m:.5f} | "
        f"{sum(o.evaluations for o in optima)} | {took:.1f} |"
    )
    print(ROWS[-1], flush=True)
    applied = apply_manipulations(model.parameters, ["strengthen:VAS,RF:1.2"])
    warm = SwitchTimeVariables.create(reference.control.switch_on_times)
    stronger = OptimalControlProblem.create(manipulated_model(applied), warm)
    optimisation(
        "VAS, RF x 1.2: L-BFGS-B from the reference's optimum",
        stronger,
        OptimizerSettings(method="gradient"),
    )
    optimisation(
        "VAS, RF x 1.2: CMA-ES from the reference's optimum", stronger, OptimizerSettings()
    )
    free = OptimalControlProblem.create(model, FreeStimulationVariables.create(nodes=20))
    optimisation(
        "free form, 20 nodes: L-BFGS-B (rtol 1e-9) from the bang-bang optimum, 150 evaluations",
        free,
        OptimizerSettings(
            method="gradient", max_evaluations=150, gradient=GradientSettings(rtol=1e-9)
        ),
    )
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    block = "\n".join(
        [
            BEGIN,
            f"Measured {stamp} by `benchmarks/bench_gradient.py` on {os.cpu_count()} cores "
            f"(load average {load} at the end). Gradients against central differences of "
            "whole jumps, both at rtol 1e-10, over random controls (the largest error of the "
            "replayed variables; a stiff control, whose PE elements carry kilonewtons, is "
            "differentiated by whole jumps); a jump-time is the wall time of one plain jump "
            "on the same engine (median).",
            "",
            "| family | variables | controls | largest relative error | jump-times per gradient |",
            "|---|---|---|---|---|",
            *accuracy,
            "",
            "| optimisation | apex (m) | evaluations | wall time (s) |",
            "|---|---|---|---|",
            *ROWS,
            END,
            "",
        ]
    )
    publish(block, ROOT / "docs" / "gradient_table.md", [ROOT / "docs" / "gradients.md"])


if __name__ == "__main__":
    main()
