"""Benchmark: the main job (the strengthening study) on this machine.

Run: .venv/bin/python benchmarks/bench_study.py [--workers N]

Prints the wall time of the computation (three conditions, two optimisations, the
Diagram simulations and the sensitivities) and of writing the study folder (figures,
GIF animation, Meshcat replays, tables), with the optimisations' evaluations. The aim:
under 12 s in all, warm (benchmarks/bench_commands.py times the whole command).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from drake_jump.studies.format import builtin_study
from drake_jump.studies.runner import StudyOptions, run_study, write_study_folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    options = StudyOptions(workers=args.workers, progress=False)
    t0 = time.perf_counter()
    outcome = run_study(builtin_study("strengthening"), None, options)
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        write_study_folder(outcome, Path(tmp) / "strengthening", options)
    t2 = time.perf_counter()
    for name, c in outcome.conditions.items():
        opt = c.optimization
        extra = (
            f"{opt['evaluations']} jumps in {opt['wall_time_s']:.1f} s"
            if opt
            else "reused switch times"
        )
        print(f"{name:26s} apex {c.result.summary['apex_height_m']:.4f} m   {extra}")
    print(f"computation {t1 - t0:6.1f} s   (workers {args.workers})")
    print(f"study folder {t2 - t1:5.1f} s   (figures, GIF, Meshcat replays, tables)")
    print(f"total       {t2 - t0:6.1f} s")


if __name__ == "__main__":
    main()
