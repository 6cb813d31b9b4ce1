"""Benchmark: free-form stimulation (drake_jump.control.free) on the compiled path.

Run: .venv/bin/python benchmarks/bench_free.py [--nodes 20] [--workers 2] [--repeat 3]
     [--budget 5000] [--no-ipopt]

Prints, for the reference model (revised set, squat posture, equilibrium start):

1. jumps per second of the compiled path in this process, for the one-switch control
   of the switch-time family and for free controls of 5, 10, 20 and 40 nodes per MTC
   (random levels in [0.5, 1]; warm: compiled beforehand), best of ``--repeat``;
2. the accuracy of the finite-difference gradients of the ``ipopt`` back end at the
   one-switch optimum: each derivative at the default step (0.01 scales) against the
   central difference at a tenth of it on a run of 100 times tighter tolerances;
3. the wall time to the free-form optimum with ``--nodes`` per MTC, warm started from the
   bang-bang optimum: CMA-ES and IPOPT on ``--workers`` processes (a new pool each,
   cold: its workers compile), their evaluations, the apex and its gain over the start.

The machine is shared: repeat, and read ratios rather than single figures.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import drake_jump
from drake_jump.control.free import FreeStimulationControl, FreeStimulationVariables
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.fast.evaluator import DEFAULT_ATOL, DEFAULT_RTOL, CompiledEvaluator
from drake_jump.ocp.optimizer import IpoptSettings, OptimizerSettings, optimize
from drake_jump.ocp.problem import OptimalControlProblem

TARGET_S = 300.0
"""s: the aim for the wall time to the 20-node optimum on this 2-core machine."""


def jumps_per_second(evaluator, controls, start, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for c in controls:
            evaluator(c, start)
        best = min(best, time.perf_counter() - t0)
    return len(controls) / best


def throughput(model, start, repeat: int) -> None:
    ev = CompiledEvaluator(model)
    rng = np.random.default_rng(0)
    v = FreeStimulationVariables.create()
    one = SwitchTimeControl.create(v.simulated_switch_times(v.initial))
    ev(one, start)
    print("1. compiled jumps per second (this process, warm)")
    rate = jumps_per_second(ev, [one] * 50, start, repeat)
    print(f"   one switch (switch-time family)      {rate:7.0f}")
    for nodes in (5, 10, 20, 40):
        controls = [
            FreeStimulationControl.create(
                one.switch_times, rng.uniform(0.5, 1.0, (6, nodes)), nodes=nodes
            )
            for _ in range(50)
        ]
        ev(controls[0], start)
        rate = jumps_per_second(ev, controls, start, repeat)
        knots = np.mean([len(c.breakpoints(start.stim0)) for c in controls])
        t0 = time.perf_counter()
        for c in controls:
            c.parameters(start.stim0)
        packing = (time.perf_counter() - t0) / len(controls) * 1e3
        print(
            f"   free, {nodes:2d} nodes per MTC ({knots:5.1f} breakpoints)  {rate:7.0f}"
            f"   (of which packing the knots {packing:.2f} ms per jump)"
        )


def gradient_accuracy(model, start, nodes: int) -> None:
    v = FreeStimulationVariables.create(nodes=nodes)
    x0 = v.initial.copy()
    x0[5:] = 0.9  # inside the bounds: central differences everywhere
    step = IpoptSettings().fd_step * v.scale
    fine = CompiledEvaluator(model, rtol=DEFAULT_RTOL / 100, atol=DEFAULT_ATOL / 100)
    plain = CompiledEvaluator(model)

    def derivative(ev, i, h):
        e = np.zeros_like(x0)
        e[i] = h
        up = ev(v.control(x0 + e), start).apex_height_m
        down = ev(v.control(x0 - e), start).apex_height_m
        return (up - down) / (2 * h)

    rows = []
    for i in list(range(5)) + list(range(5, len(x0), max(1, len(x0) // 12))):
        fd = derivative(plain, i, step[i])
        ref = derivative(fine, i, step[i] / 10)
        rows.append((v.names[i], fd, ref, v.scale[i]))
    print(f"\n2. finite-difference gradients ({nodes} nodes, levels 0.9, default step 0.01 scales)")
    print("   variable   FD (mm/scale)  reference   error (mm/scale)")
    errors = []
    for name, fd, ref, scale in rows:
        err = (fd - ref) * scale * 1000
        errors.append(abs(err))
        print(f"   {name:9s} {fd * scale * 1000:12.4f} {ref * scale * 1000:11.4f} {err:12.4f}")
    print(f"   largest error {max(errors):.4f} mm per scale, median {np.median(errors):.4f}")


def time_to_optimum(model, nodes: int, workers: int, budget: int, ipopt: bool) -> None:
    print(f"\n3. free-form optimum, {nodes} nodes per MTC, {workers} workers, budget {budget}")
    v = FreeStimulationVariables.create(nodes=nodes)
    problem = OptimalControlProblem.create(model, v)
    start = problem.initial_state
    bang = CompiledEvaluator(model)(v.control(v.initial), start).apex_height_m
    print(f"   start (bang-bang optimum)  {bang:.6f} m, {len(v.names)} variables")
    methods = ["cmaes"] + (["ipopt"] if ipopt else [])
    for method in methods:
        t0 = time.perf_counter()
        r = optimize(problem, OptimizerSettings(method=method, max_evaluations=budget),
                     workers=workers)  # fmt: skip
        wall = time.perf_counter() - t0
        reached = next(
            (h for h in r.history if h["best_apex_m"] >= r.apex_height_m - 1e-6), r.history[-1]
        )
        print(
            f"   {method:6s} apex {r.apex_height_m:.6f} m "
            f"({(r.apex_height_m - bang) * 1e3:+.4f} mm)"
            f"  {r.evaluations} jumps in {wall:.1f} s ({r.evaluations / wall:.0f}/s), "
            f"within 1 um of its best after {reached['evaluations']} jumps, "
            f"{reached['wall_time_s']:.1f} s; {r.status} {r.stop_reason}"
        )
        print(f"          {'under' if wall < TARGET_S else 'OVER'} the {TARGET_S:.0f} s aim")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nodes", type=int, default=20)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--budget", type=int, default=5000)
    p.add_argument("--no-ipopt", action="store_true")
    args = p.parse_args()
    model = drake_jump.load_model("revised")
    start = model.initial_state(None, None, FreeStimulationControl)
    throughput(model, start, args.repeat)
    gradient_accuracy(model, start, 10)
    time_to_optimum(model, args.nodes, args.workers, args.budget, not args.no_ipopt)


if __name__ == "__main__":
    main()
