"""Benchmark: wall time per simulated push-off, derivative evaluations, apex error.

Run: .venv/bin/python benchmarks/bench_simulate.py [--jumps N]

For each engine it prints the median wall time per jump over N jumps (one process,
after a warm-up), the number of right-hand-side evaluations per jump and the apex
error against a tight-tolerance Diagram run (accuracy 1e-8). The jumps are the
published run A switch times from the equilibrium start, shifted by a few ms each
time so that no two are identical.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import drake_jump
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.sim.evaluator import DiagramEvaluator

RUN_A = np.array([0.111, 0.109, 0.098, 0.101, 0.096, 0.088])


def timed(fn, cases):
    times, outs = [], []
    for ts in cases:
        t0 = time.perf_counter()
        outs.append(fn(ts))
        times.append(time.perf_counter() - t0)
    return statistics.median(times), outs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jumps", type=int, default=20)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    cases = [
        SwitchTimeControl.create(RUN_A + rng.uniform(-0.01, 0.01, 6)) for _ in range(args.jumps)
    ]
    model = drake_jump.load_model("revised")
    init = model.equilibrium()
    print(f"{args.jumps} jumps per engine; revised set, squat equilibrium, bang-bang")
    print("reference: Diagram at accuracy 1e-8 ...", flush=True)
    reference = [
        drake_jump.simulate(model, ts, accuracy=1e-8).summary["apex_height_m"] for ts in cases
    ]

    rows = []
    for accuracy in (1e-3, 1e-4):
        ev = DiagramEvaluator(model, accuracy=accuracy)
        ev(cases[0], init)

        def run(ts, ev=ev):
            out = ev(ts, init)
            run.evals.append(ev.derivative_evaluations)
            return out.apex_height_m

        run.evals = []
        median, apexes = timed(run, cases)
        rows.append(
            (
                f"Diagram, RK3 accuracy {accuracy:g}, no loggers",
                median,
                statistics.median(run.evals),
                apexes,
            )
        )

    def with_logs(ts):
        r = drake_jump.simulate(model, ts)
        simulator = model.jumper_for(SwitchTimeControl)[2]
        with_logs.evals.append(simulator.get_integrator().get_num_derivative_evaluations())
        return r.summary["apex_height_m"]

    with_logs.evals = []
    median, apexes = timed(with_logs, cases)
    rows.append(
        (
            "simulate(): Diagram 1e-4 + loggers + result",
            median,
            statistics.median(with_logs.evals),
            apexes,
        )
    )

    for rtol in (1e-5, 1e-6):
        fast = CompiledEvaluator(model, rtol=rtol, atol=rtol / 100)
        fast.takeoff(cases[0], init)
        evals = []

        def run_fast(ts, fast=fast, evals=evals):
            r = fast.takeoff(ts, init)
            evals.append(r.evaluations)
            return r.apex_height_m

        median, apexes = timed(run_fast, cases)
        rows.append(
            (
                f"compiled (plant.ToSymbolic + numba), DOPRI5 rtol {rtol:g}",
                median,
                statistics.median(evals),
                apexes,
            )
        )

    print(f"{'engine':58s} {'ms/jump':>8s} {'RHS evals':>10s} {'max |apex err| mm':>18s}")
    for name, median, evals, apexes in rows:
        err = np.max(np.abs(np.array(apexes) - np.array(reference))) * 1000
        print(f"{name:58s} {median * 1000:8.2f} {evals:10.0f} {err:18.4f}")


if __name__ == "__main__":
    main()
