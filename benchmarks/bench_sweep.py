"""Benchmark: sensitivity sweeps (optimisations per minute per core; the built-in sweep).

Run: .venv/bin/python benchmarks/bench_sweep.py [--workers N] [--skip-builtin]

1. In one process: a sweep of the reference and two points (VAS Fmax x 0.9, 1.1) with
   the built-in sweep's optimiser settings: optimisations per minute (each population
   on the optimiser's default threads, one per core).
2. The built-in ``sensitivity`` sweep (Fmax, lCE,opt and SE strain of the six MTCs at
   0.8/0.9/1.1/1.2: 72 points and the reference, each re-optimised) on N worker
   processes (one thread each) into a fresh folder: its wall time, and optimisations
   per minute per core.
   Aim on this 2-core machine: under 5 minutes.
3. The same sweep again on the same folder: every point comes from the store.
"""

from __future__ import annotations

import argparse
import io
import os
import tempfile
import time
from pathlib import Path

from drake_jump.studies.sweep import load_sweep, plan, sweep_command, sweep_from_dict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--skip-builtin", action="store_true")
    args = parser.parse_args()
    os.environ.pop("DRAKE_JUMP_FAST", None)
    builtin = load_sweep("sensitivity")
    small = sweep_from_dict(
        {
            "name": "bench-one-core",
            "optimizer": builtin.optimizer,
            "sweep": {"tornado": [{"property": "fmax", "muscles": "VAS", "factors": [0.9, 1.1]}]},
        }
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        one = sweep_command(
            small, Path(tmp) / "one", workers=1, fast=False, progress=False, stream=io.StringIO()
        )
        wall = time.perf_counter() - t0
        opt_time = sum(r["wall_time_s"] for r in one.rows)
        print(
            f"one process: {len(one.rows)} optimisations in {wall:.1f} s wall "
            f"({opt_time:.1f} s in the optimiser): {len(one.rows) / wall * 60:.1f} "
            "optimisations per minute (the optimiser's default threads: one per core)"
        )
        if args.skip_builtin:
            return
        n_tasks = len(plan(builtin, builtin.optimizer_settings()).tasks)
        out = Path(tmp) / "sensitivity"
        t0 = time.perf_counter()
        outcome = sweep_command(
            builtin, out, workers=args.workers, fast=False, progress=False, stream=io.StringIO()
        )
        wall = time.perf_counter() - t0
        evaluations = sum(r["evaluations"] for r in outcome.rows if r["evaluations"])
        print(
            f"sensitivity: {len(outcome.rows)} points ({n_tasks} optimisations, "
            f"{evaluations} jumps) on {args.workers} workers in {wall:.1f} s: "
            f"{n_tasks / wall * 60 / args.workers:.1f} optimisations per minute per core"
        )
        t0 = time.perf_counter()
        again = sweep_command(
            builtin, out, workers=args.workers, fast=False, progress=False, stream=io.StringIO()
        )
        print(
            f"sensitivity again: {again.computed} points computed, all from the store, in "
            f"{time.perf_counter() - t0:.1f} s (tables and figures included)"
        )
        print(f"load average at the end: {os.getloadavg()[0]:.1f}")
        print((out / "tornado.md").read_text())


if __name__ == "__main__":
    main()
