"""Benchmark: wall time per simulated push-off, derivative evaluations, apex error.

Run: .venv/bin/python benchmarks/bench_simulate.py [--jumps N] [--note TEXT] [--no-write]
(``make bench``)

For each engine it prints the median wall time per jump over N jumps (one process,
after a warm-up), the number of right-hand-side evaluations per jump and the apex
error against a tight-tolerance Diagram run (accuracy 1e-8), beside the figures of
the Diagram before its evaluation was reworked (:data:`BEFORE`). The jumps are the
published run A switch times from the equilibrium start, shifted by a few ms each
time so that no two are identical.

It writes the table it prints to docs/speed_table.md (with the date and a note on the
machine) and refreshes the copies of that table in README.md ("## Speed") and
docs/speed.md (section 1), between the markers :data:`BEGIN` and :data:`END`, so the
documents show the last measured table (tests/test_speed_table.py checks they agree).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from doc_tables import publish  # benchmarks/doc_tables.py, beside this script

import drake_jump
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.sim.evaluator import DiagramEvaluator

RUN_A = np.array([0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "speed_table.md"
COPIES = (ROOT / "README.md", ROOT / "docs" / "speed.md")
BEGIN = "<!-- speed table: written by benchmarks/bench_simulate.py (make bench) -->"
END = "<!-- end of speed table -->"

DIAGRAM_1E3 = "Diagram, RK3 accuracy 1e-3, no loggers"
DIAGRAM_1E4 = "Diagram, RK3 accuracy 1e-4, no loggers"
SIMULATE = "`simulate()`: Diagram at 1e-4 with loggers and the result object"
BEFORE: dict[str, tuple[float, int | None, float | None]] = {
    DIAGRAM_1E3: (49.3, 504, 0.012),
    DIAGRAM_1E4: (96.6, 992, 0.006),
    SIMULATE: (125.0, None, None),
}
"""(ms / jump, RHS evaluations, max apex error in mm) of the Diagram rows measured on
this machine before the rework of the Diagram's evaluation (commit 6609864). Their
evaluations are those of the last segment only: each restart of the Simulator at a
switch reset the integrator's count. The integration itself is unchanged (the same
steps, bit-identical results)."""


def timed(fn, cases):
    """(median wall s, median CPU s of this process) per call, and the outputs."""
    walls, cpus, outs = [], [], []
    for ts in cases:
        t0, c0 = time.perf_counter(), time.process_time()
        outs.append(fn(ts))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), outs


def jump_cases(jumps: int) -> list:
    rng = np.random.default_rng(0)
    return [SwitchTimeControl.create(RUN_A + rng.uniform(-0.01, 0.01, 6)) for _ in range(jumps)]


def measure(jumps: int, reference: list[float] | None = None, diagram_only: bool = False):
    """Rows (engine, median wall s / jump, median CPU s / jump, median RHS evaluations,
    apex errors per jump in m) and the reference apexes (Diagram at 1e-8)."""
    cases = jump_cases(jumps)
    model = drake_jump.load_model("revised")
    init = model.equilibrium()
    if reference is None:
        print("reference: Diagram at accuracy 1e-8 ...", flush=True)
        reference = [
            drake_jump.simulate(model, ts, accuracy=1e-8).summary["apex_height_m"] for ts in cases
        ]

    rows = []
    for accuracy, name in ((1e-3, DIAGRAM_1E3), (1e-4, DIAGRAM_1E4)):
        ev = DiagramEvaluator(model, accuracy=accuracy)
        ev(cases[0], init)
        evals: list[int] = []

        def run(ts, ev=ev, evals=evals):
            out = ev(ts, init)
            evals.append(ev.derivative_evaluations)
            return out.apex_height_m

        wall, cpu, apexes = timed(run, cases)
        rows.append((name, wall, cpu, statistics.median(evals), apexes))

    drake_jump.simulate(model, cases[0])
    simulator = model.jumper_for(SwitchTimeControl)[2]
    evals = []

    def with_logs(ts):
        r = drake_jump.simulate(model, ts)
        n = getattr(r, "derivative_evaluations", None)  # None: a tree before the count
        evals.append(
            simulator.get_integrator().get_num_derivative_evaluations() if n is None else n
        )
        return r.summary["apex_height_m"]

    wall, cpu, apexes = timed(with_logs, cases)
    rows.append((SIMULATE, wall, cpu, statistics.median(evals), apexes))

    for rtol, name in () if diagram_only else COMPILED:
        fast = CompiledEvaluator(model, rtol=rtol, atol=rtol / 100)
        fast.takeoff(cases[0], init)
        fast_evals: list[int] = []

        def run_fast(ts, fast=fast, evals=fast_evals):
            r = fast.takeoff(ts, init)
            evals.append(r.evaluations)
            return r.apex_height_m

        wall, cpu, apexes = timed(run_fast, cases)
        rows.append((name, wall, cpu, statistics.median(fast_evals), apexes))
    errors = [(n, w, c, e, list(np.array(a) - np.array(reference))) for n, w, c, e, a in rows]
    return errors, reference


COMPILED = (
    (1e-5, "compiled (from `plant.ToSymbolic()`, numba), DOPRI5 rtol 1e-5"),
    (1e-6, "compiled, DOPRI5 rtol 1e-6 (the default)"),
)


def measure_before(tree: Path, jumps: int, reference: list[float]) -> dict[str, tuple]:
    """The Diagram rows measured with the package in ``tree`` (an older checkout), in a
    subprocess started right after this tree's measurement."""
    with tempfile.TemporaryDirectory() as tmp:
        ref, out = Path(tmp) / "reference.json", Path(tmp) / "rows.json"
        ref.write_text(json.dumps(reference))
        env = dict(os.environ, PYTHONPATH=str(tree))
        command = [sys.executable, __file__, "--jumps", str(jumps), "--rows-json", str(out)]
        subprocess.run([*command, "--reference", str(ref)], env=env, check=True, cwd=tmp)
        return {row[0]: tuple(row[1:]) for row in json.loads(out.read_text())}


def table(rows, jumps: int, note: str, before: dict[str, tuple] | None) -> str:
    """The Markdown of the measured rows (errors are apex minus reference, m)."""
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    if before is None:
        said = (
            "*Before*: the Diagram before the rework of its evaluation (commit 6609864), "
            "measured earlier on the same machine (wall time only)."
        )
    else:
        said = (
            "*Before*: the Diagram before the rework of its evaluation (commit 6609864), "
            "measured right after, in the same run."
        )
    lines = [
        BEGIN,
        f"Measured {when} by `make bench` (`benchmarks/bench_simulate.py`, {jumps} jumps "
        "around run A's switch times from the squat equilibrium; median wall time and CPU "
        "time of the process per jump; RHS evaluations per jump over all its segments; "
        "largest apex error against the Diagram at accuracy 1e-8) on "
        f"{note} ({platform.machine()}, {os.cpu_count()} cores, load average {load} at the "
        f"end: wall times grow with the load, CPU times much less). {said}",
        "",
        "| engine | ms / jump | CPU ms / jump | RHS evaluations | max apex error | "
        "before: ms / jump, CPU ms, RHS evaluations, apex error |",
        "|---|---|---|---|---|---|",
    ]
    for name, wall, cpu, evals, errors in rows:
        err = float(np.max(np.abs(errors))) * 1000
        if before is not None and name in before:
            b_wall, b_cpu, b_evals, b_errors = before[name]
            b_err = float(np.max(np.abs(b_errors))) * 1000
            was = f"{b_wall * 1000:.1f}, {b_cpu * 1000:.1f}, {b_evals:.0f}\\*, {b_err:.3f} mm"
        elif before is None and name in BEFORE:
            ms, n, e = BEFORE[name]
            was = f"{ms:.1f}, -" + (f", {n}\\*" if n is not None else ", -")
            was += f", {e:.3f} mm" if e is not None else ""
        else:
            was = "(not changed)"
        figures = f"{wall * 1000:.1f} | {cpu * 1000:.1f} | {evals:.0f} | {err:.3f} mm"
        lines.append(f"| {name} | {figures} | {was} |")
    lines += [
        "",
        "\\* of the last segment only: the Simulator's restart at each switch reset the "
        "integrator's count. The integration is the same (the same steps, bit-identical "
        "results): *RHS evaluations* counts it over the whole jump.",
        END,
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jumps", type=int, default=20)
    parser.add_argument(
        "--note",
        default="this 2-core machine shared with other jobs",
        help="what the table says of the machine",
    )
    parser.add_argument(
        "--before",
        type=Path,
        metavar="TREE",
        help="also measure the Diagram rows of the package in TREE (e.g. `git worktree "
        "add /tmp/before 6609864`), right after this tree's",
    )
    parser.add_argument(
        "--no-write", action="store_true", help="print only; leave docs/speed_table.md alone"
    )
    parser.add_argument("--rows-json", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--reference", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.rows_json is not None:  # the subprocess of --before: the Diagram rows only
        reference = json.loads(args.reference.read_text())
        rows, _ = measure(args.jumps, reference, diagram_only=True)
        args.rows_json.write_text(json.dumps(rows))
        return
    print(f"{args.jumps} jumps per engine; revised set, squat equilibrium, bang-bang")
    rows, reference = measure(args.jumps)
    before = None
    if args.before is not None:
        print(f"before: the Diagram rows of {args.before} ...", flush=True)
        before = measure_before(args.before.resolve(), args.jumps, reference)
    block = table(rows, args.jumps, args.note, before)
    print(block)
    if not args.no_write:
        publish(block, TABLE, COPIES)


if __name__ == "__main__":
    main()
