"""Benchmark: the same push-off in OpenSim (the exported model) and on our two engines.

Run: .venv/bin/python benchmarks/bench_opensim.py [--jumps N]   (needs drake_jump[opensim])

The push-off is the optimal squat jump (seed 0 of tests/data/redesign_baseline.json) from
the revised set's squat equilibrium, to drake_jump's take-off time. Rows, in one run, each
the median over N jumps after a warm-up (ms per jump), with the apex:

- OpenSim 4.6, the exported ``.osim`` with DeGrooteFregly2016 muscles, Runge-Kutta-Merson at
  accuracy 1e-4 and 1e-6: the whole run (loading the model with its controller, initSystem,
  the start state, integration) and the integration alone (Manager.initialize + integrate);
  the search of the initial activations is not timed (our equilibrium is not timed either);
- our Diagram (DiagramEvaluator, RK3 at 1e-4, no loggers) and the compiled engine
  (CompiledEvaluator, DOPRI5 rtol 1e-6), which stop at take-off themselves.

The apexes differ because the muscle models differ (see drake_jump/export/opensim.py);
OpenSim's apex is that of its state at our take-off time (its toe is a pin).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import drake_jump
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.export.opensim import import_opensim, simulate_in_opensim, to_opensim
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.sim.evaluator import DiagramEvaluator

ROOT = Path(__file__).resolve().parents[1]


def median_ms(fn, n: int) -> tuple[float, object]:
    fn()  # warm-up
    times, out = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1000, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jumps", type=int, default=10)
    args = parser.parse_args()
    osim = import_opensim()
    osim.Logger.setLevelString("warn")
    seed0 = json.loads((ROOT / "tests/data/redesign_baseline.json").read_text())
    times = seed0["optimize"]["seed_0"]["switch_times_s"]
    control = SwitchTimeControl.create([times[m] for m in MUSCLE_NAMES])
    model = drake_jump.load_model("revised")
    init = model.equilibrium("squat")
    ours = drake_jump.simulate(model, control)
    t_to = ours.summary["takeoff_time_s"]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "jumper.osim"
        to_opensim(model, path)
        for accuracy in (1e-4, 1e-6):
            runs = []

            def opensim_jump(accuracy=accuracy, runs=runs):
                run = simulate_in_opensim(path, model, control, init, t_to, accuracy=accuracy)
                runs.append(run)
                return run

            median_ms(opensim_jump, args.jumps)
            runs = runs[1:]
            whole = statistics.median(r.wall_time_s for r in runs) * 1000
            integ = statistics.median(r.integration_time_s for r in runs) * 1000
            apex = runs[-1].apex_height_m
            name = f"OpenSim 4.6, RK-Merson accuracy {accuracy:g}"
            rows.append((f"{name}: load, initSystem, integrate", whole, apex))
            rows.append((f"{name}: integration only", integ, apex))
    diagram = DiagramEvaluator(model)
    ms, out = median_ms(lambda: diagram(control, init), args.jumps)
    rows.append(("drake_jump Diagram, RK3 accuracy 1e-4 (DiagramEvaluator)", ms, out.apex_height_m))
    compiled = CompiledEvaluator(model)
    ms, out = median_ms(lambda: compiled.takeoff(control, init), args.jumps)
    rows.append(
        ("drake_jump compiled, DOPRI5 rtol 1e-6 (CompiledEvaluator)", ms, out.apex_height_m)
    )
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(
        f"optimal squat jump to take-off ({t_to:.4f} s), median of {args.jumps} jumps, "
        f"{os.cpu_count()} cores, load average {load}"
    )
    print("| engine | ms / jump | apex (m) |\n|---|---|---|")
    for name, ms, apex in rows:
        print(f"| {name} | {ms:.1f} | {apex:.5f} |")


if __name__ == "__main__":
    main()
