"""Benchmark: what a user waits for, whole commands timed from outside.

Run: .venv/bin/python benchmarks/bench_commands.py [--runs 3] [--tests] [--no-write]

Each row is a whole command in a new process, from its start to its exit (interpreter,
imports, model, compile or cache load, simulation, files): the median wall time of
``--runs`` runs (the countermovement study and the test suite once each), with the
process tree's CPU time beside it. *Warm*: the generated modules, numba's on-disk cache
and the equilibrium cache exist (one unrecorded run first); *empty caches*: every run
gets new, empty ``$DRAKE_JUMP_CACHE`` and ``$NUMBA_CACHE_DIR`` folders (the first use on
a new machine). ``--tests`` adds the test suite as ``make test`` runs it
(``pytest -n auto``).

It writes the table it prints to docs/commands_table.md, with the date and the machine's
load, and refreshes its copy in README.md ("## Speed") between two markers, so the
documents show the last measured table (tests/test_speed_table.py checks they agree).
The *before* column holds the figures measured before the start-up rework (the same
commands on this machine: 11.0 s, 13.9 s, 27 s, 4 min 43 s, 3 min 16 s for 384 tests).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

from doc_tables import publish  # benchmarks/doc_tables.py, beside this script

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "commands_table.md"
COPIES = (ROOT / "README.md",)
BEGIN = "<!-- commands table: written by benchmarks/bench_commands.py -->"
END = "<!-- end of commands table -->"
TOOL = [sys.executable, "-m", "drake_jump.cli"]

BEFORE = {
    "optimize_warm": "11.0 s",
    "optimize_empty": "13.9 s",
    "study_strengthening": "27 s",
    "study_countermovement": "4 min 43 s (budget-bound)",
    "tests": "3 min 16 s (384 tests)",
}
TARGET = {
    "optimize_warm": "<= 3 s",
    "optimize_empty": "<= 10 s",
    "study_strengthening": "<= 12 s",
    "study_countermovement": "<= 2 min, converged",
    "tests": "<= 100 s",
}


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_once(command: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float, str]:
    """(wall s, CPU s of the process tree, its output) of one run; fails loudly."""
    cpu0, t0 = children_cpu(), time.perf_counter()
    done = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, children_cpu() - cpu0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return wall, cpu, done.stdout + done.stderr


def timed(
    name: str,
    command,
    runs: int,
    empty_caches: bool = False,
    warm_up: bool = True,
    cwd: Path | None = None,
):
    """Median wall and CPU time of ``runs`` runs of ``command(folder)`` (a new temporary
    folder per run, also the working folder unless ``cwd``)."""
    walls, cpus, last = [], [], ""
    for k in range(runs + (1 if warm_up and not empty_caches else 0)):
        with tempfile.TemporaryDirectory(prefix="bench_commands_") as tmp:
            env = {**os.environ, "MPLBACKEND": "Agg"}
            if empty_caches:
                env["DRAKE_JUMP_CACHE"] = str(Path(tmp) / "cache")
                env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")
            wall, cpu, last = run_once(command(Path(tmp)), env, cwd or Path(tmp))
        if warm_up and not empty_caches and k == 0:
            continue
        walls.append(wall)
        cpus.append(cpu)
        print(f"  {name}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)
    return statistics.median(walls), statistics.median(cpus), last


def fmt(seconds: float) -> str:
    if seconds < 100:
        return f"{seconds:.1f} s"
    return f"{int(seconds // 60)} min {seconds % 60:.0f} s"


def optimize(tmp: Path) -> list[str]:
    return [*TOOL, "optimize", "--no-progress", "--json", str(tmp / "o.json")]


def strengthening(tmp: Path) -> list[str]:
    return [*TOOL, "study", "strengthening", "--out", str(tmp / "s")]


def countermovement(tmp: Path) -> list[str]:
    return [*TOOL, "study", "countermovement", "--out", str(tmp / "c")]


def suite(tmp: Path) -> list[str]:
    return [sys.executable, "-m", "pytest", "-q", "-n", "auto", "-p", "no:cacheprovider"]


def measure(runs: int, tests: bool) -> list[tuple[str, str, float, float, str]]:
    rows = []
    print("drake-jump optimize (warm) ...", flush=True)
    w, c, _ = timed("optimize", optimize, runs)
    rows.append(("optimize_warm", "`drake-jump optimize`, new process, caches warm", w, c, ""))
    print("drake-jump optimize (empty caches) ...", flush=True)
    w, c, _ = timed("optimize, empty caches", optimize, max(1, runs - 1), empty_caches=True)
    rows.append(("optimize_empty", "the same with empty caches (a new machine)", w, c, ""))
    print("drake-jump study strengthening ...", flush=True)
    w, c, _ = timed("study strengthening", strengthening, max(1, runs - 1))
    rows.append(("study_strengthening", "main job `study strengthening` (warm)", w, c, ""))
    print("drake-jump study countermovement ...", flush=True)
    w, c, _ = timed("study countermovement", countermovement, 1, warm_up=False)
    rows.append(("study_countermovement", "`study countermovement` (warm)", w, c, ""))
    if tests:
        print("the test suite (pytest -n auto) ...", flush=True)
        w, c, out = timed("tests", suite, 1, warm_up=False, cwd=ROOT)
        passed = [line for line in out.splitlines() if " passed" in line]
        rows.append(("tests", "`make test` (pytest -n auto)", w, c, passed[-1] if passed else ""))
    return rows


def table(rows, runs: int) -> str:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    when = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        BEGIN,
        f"Measured {when} by `benchmarks/bench_commands.py` (whole commands in new "
        f"processes; median wall time of {runs} runs, studies and tests once; CPU time of "
        f"the process tree beside it) on {os.cpu_count()} cores, load average {load} at the "
        "end. *Before*: the same commands before the start-up rework.",
        "",
        "| what | wall | CPU | target | before |",
        "|---|---|---|---|---|",
    ]
    for key, label, wall, cpu, extra in rows:
        note = f" ({extra.strip()})" if extra else ""
        lines.append(
            f"| {label}{note} | {fmt(wall)} | {fmt(cpu)} | {TARGET[key]} | {BEFORE[key]} |"
        )
    lines.append(END)
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--tests", action="store_true", help="also time the test suite")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    rows = measure(args.runs, args.tests)
    block = table(rows, args.runs)
    print(block)
    if not args.no_write:
        publish(block, TABLE, COPIES)


if __name__ == "__main__":
    main()
