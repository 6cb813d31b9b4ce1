"""The redesign's baseline: re-run the two studies and compare them with the record.

tests/data/redesign_baseline.json holds the numbers of the code before the redesign of
the layers above the physics (recorded from its commit, see the file's
``package_commit``). The cheap ones (run A on both engines, the default optimisation
with seeds 0 and 1) are checked by tests/test_redesign_baseline.py; the studies take
minutes, so they are compared here, on demand:

    .venv/bin/python benchmarks/bench_baseline.py                 # both studies
    .venv/bin/python benchmarks/bench_baseline.py --only strengthening       (~40 s)
    .venv/bin/python benchmarks/bench_baseline.py --only countermovement     (~4 min)
    .venv/bin/python benchmarks/bench_baseline.py --record [--out FILE]

The default prints, per condition (strengthening) and per dSTIM/dt (countermovement),
the recorded and the new numbers and their difference, and exits 1 if a result differs
from the record by more than an optimum's precision (the tolerances of
tests/test_redesign_baseline.py: apex 0.01 mm, switch times 1 ms, work 0.5 J). The
evaluation counts are printed beside the record's but not compared: they are the
optimiser's path, which another CPU's last bits change.

``--record`` (re)writes the record from the *installed* package (run it with the venv of
the code to record, from anywhere): run A through ``drake-jump simulate`` and the
compiled evaluator, ``drake-jump optimize --seed 0/1``, and both studies through
``drake-jump study``. Everything goes through the command line, except the compiled
evaluator (no command runs it alone): :func:`compiled_takeoff` is the one place that
knows its module.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

BASELINE = Path(__file__).resolve().parents[1] / "tests" / "data" / "redesign_baseline.json"
RUN_A_SWITCH_TIMES = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]
APEX_TOLERANCE_M = 1e-5
"""m: an optimum's apex, as tests/test_redesign_baseline.py's OPTIMUM_APEX_M (ten times
CMA-ES's stopping tolerance; a tenth of the 0.11 mm to the second optimum)."""
SWITCH_TOLERANCE_S = 1e-3
"""s: an optimum's switch times (a flat optimum: seeds end 0.3 ms apart)."""
WORK_TOLERANCE_J = 0.5
"""J: total or per-phase MTC work of an optimum (seeds' optima differ by 0.02 J)."""


def compiled_takeoff(model, switch_times, initial_state, ramp_rate=math.inf):
    """The compiled evaluator's take-off record (apex_height_m, time_s,
    cm_vertical_velocity_m_s, mtc_work_J, evaluations): the one internal import here."""
    import drake_jump

    try:  # the evaluator called with a control (the redesign)
        from drake_jump.fast.evaluator import CompiledEvaluator

        control = drake_jump.SwitchTimeControl.create(switch_times, ramp_rate)
        return CompiledEvaluator(model).takeoff(control, initial_state)
    except ImportError:
        pass
    try:  # the evaluator called with switch times (the subpackages, before the redesign)
        from drake_jump.fast.compiled import CompiledEvaluator
    except ImportError:  # the flat layout before the subpackages (the recorded commit)
        from drake_jump.compiled import CompiledEvaluator
    return CompiledEvaluator(model).takeoff(switch_times, initial_state, ramp_rate)


def package_root() -> Path:
    import drake_jump

    return Path(drake_jump.__file__).resolve().parents[1]


def cli(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "drake_jump.cli", *arguments]


def shown(command: list[str]) -> str:
    """A command as recorded: ``drake-jump ARGS`` (run from the package's folder)."""
    return " ".join(["drake-jump", *command[3:]])


def run_json(command: list[str], json_path: Path, cwd: Path) -> dict:
    started = time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    print(f"  {shown(command)}: {time.perf_counter() - started:.1f} s", file=sys.stderr)
    return json.loads(json_path.read_text())


# ----------------------------------------------------------------------------- records


def record_run_a(root: Path, tmp: Path) -> dict:
    import yaml

    import drake_jump

    init_file = "sdf/run_a_initial_state.yaml"
    times = ",".join(f"{t:g}" for t in RUN_A_SWITCH_TIMES)
    out = tmp / "run_a.json"
    command = cli("simulate", "--initial-state", init_file, "--switch-times", times)
    command += ["--json", str(out)]
    d = run_json(command, out, root)
    diagram = {
        "command": shown(_placeholders(command)),
        "apex_height_m": d["apex_height_m"],
        "takeoff_time_s": d["takeoff_time_s"],
        "takeoff_vertical_velocity_m_s": d["takeoff_vertical_velocity_m_s"],
        "mtc_work_J": d["mtc_work_J"],
        "total_mtc_work_J": d["total_mtc_work_J"],
        "efficacy_ratio": d["efficacy_ratio"],
    }
    model = drake_jump.load_model("revised")
    init = drake_jump.InitialState.from_mapping(yaml.safe_load((root / init_file).read_text()))
    c = compiled_takeoff(model, RUN_A_SWITCH_TIMES, init, math.inf)
    compiled = {
        "command": (
            "CompiledEvaluator(drake_jump.load_model('revised')).takeoff("
            f"{RUN_A_SWITCH_TIMES}, InitialState.from_mapping(yaml of {init_file}), inf)"
        ),
        "apex_height_m": float(c.apex_height_m),
        "takeoff_time_s": float(c.time_s),
        "takeoff_vertical_velocity_m_s": float(c.cm_vertical_velocity_m_s),
        "mtc_work_J": dict(zip(drake_jump.MUSCLE_NAMES, map(float, c.mtc_work_J), strict=True)),
        "evaluations": int(c.evaluations),
    }
    return {
        "parameter_set": "revised",
        "initial_state_file": init_file,
        "switch_times_s": RUN_A_SWITCH_TIMES,
        "ramp_rate_per_s": "inf",
        "diagram": diagram,
        "compiled": compiled,
    }


def record_optimization(root: Path, tmp: Path, seed: int) -> dict:
    out = tmp / f"optimize_seed{seed}.json"
    command = cli("optimize", "--seed", str(seed), "--no-progress", "--json", str(out))
    d = run_json(command, out, root)
    o = d["optimization"]
    return {
        "command": shown(_placeholders(command)),
        "switch_times_s": d["switch_times_s"],
        "apex_height_m": d["apex_height_m"],
        "engine_apex_height_m": o["engine_apex_height_m"],
        "engine": o["engine"],
        "evaluations": d["evaluations"],
        "generations": o["generations"],
        "status": o["status"],
        "switch_order": o["switch_order"],
        "takeoff_time_s": d["takeoff_time_s"],
        "total_mtc_work_J": d["total_mtc_work_J"],
    }


def run_strengthening(tmp: Path, workers: int, cwd: Path) -> tuple[str, dict]:
    out = tmp / "strengthening.json"
    command = cli("study", "strengthening", "--out", str(tmp / "strengthening"))
    command += ["--workers", str(workers), "--no-progress", "--json", str(out)]
    d = run_json(command, out, cwd)
    conditions = {name: _condition_numbers(c) for name, c in d.items()}
    return shown(_placeholders(command)), conditions


def _condition_numbers(c: dict) -> dict:
    """What is compared of one condition's summary (``drake-jump study --json``)."""
    control = c.get("control") if isinstance(c.get("control"), dict) else {}
    return {
        "status": c.get("status"),
        "apex_height_m": c.get("apex_height_m"),
        "total_mtc_work_J": c.get("total_mtc_work_J"),
        "efficacy_ratio": c.get("efficacy_ratio"),
        "switch_times_s": c.get("switch_times_s") or control.get("switch_times_s"),
        "evaluations": c.get("evaluations"),
        "takeoff_time_s": c.get("takeoff_time_s"),
        "mtc_work_J": c.get("mtc_work_J"),
    }


def run_countermovement(tmp: Path, workers: int, cwd: Path) -> tuple[str, dict]:
    out = tmp / "countermovement.json"
    folder = tmp / "countermovement"
    command = cli("study", "countermovement", "--out", str(folder))
    command += ["--workers", str(workers), "--no-progress", "--json", str(out)]
    d = run_json(command, out, cwd)
    if "table" in d:  # the countermovement study's own runner (the recorded commit)
        rows = {_rate_key(row["rate_per_s"]): row for row in d["table"]}
        _add_controls(rows, folder / "summary.json")
    else:  # a study file on the one runner: conditions CMJ_<rate> and SJ_<rate>
        rows = _rows_of_conditions(d)
    return shown(_placeholders(command)), rows


def _add_controls(rows: dict, summary: Path) -> None:
    """The CMJ's switch-off and switch-on times and the SJ's switch times per rate, from
    the study folder's summary.json (the recorded commit's layout)."""
    if not summary.is_file():
        return
    for c in json.loads(summary.read_text()).get("comparisons", []):
        row = rows.get(_rate_key(c["rate_per_s"]))
        if row is None:
            continue
        control = c.get("countermovement_optimization", {}).get("control", {})
        row["cmj_off_times_s"] = control.get("off_times_s")
        row["cmj_on_times_s"] = control.get("on_times_s")
        row["sj_switch_times_s"] = c.get("squat_optimization", {}).get("switch_times_s")


def _rows_of_conditions(d: dict) -> dict:
    """Rows like the recorded table from condition summaries named CMJ_<rate>, SJ_<rate>
    (keys a summary does not have are left out, and not compared)."""
    rows: dict[str, dict] = {}
    for name, c in d.items():
        jump, _, rate = name.partition("_")
        if jump not in ("CMJ", "SJ") or not rate:
            continue
        row = rows.setdefault(_rate_key(rate), {})
        control = c.get("control") if isinstance(c.get("control"), dict) else {}
        if jump == "CMJ":
            numbers = {
                "cmj_apex_m": c.get("apex_height_m"),
                "cmj_lowest_cm_m": c.get("lowest_cm_height_m"),
                "cmj_propulsion_work_J": c.get("propulsion_work_J"),
                "cmj_evaluations": c.get("evaluations"),
                "cmj_off_times_s": control.get("off_times_s"),
                "cmj_on_times_s": control.get("on_times_s"),
            }
        else:
            numbers = {
                "sj_apex_m": c.get("apex_height_m"),
                "sj_work_J": c.get("propulsion_work_J"),
                "sj_evaluations": c.get("evaluations"),
                "sj_switch_times_s": c.get("switch_times_s") or control.get("switch_times_s"),
            }
        row.update({k: v for k, v in numbers.items() if v is not None})
    return rows


def _placeholders(command: list[str]) -> list[str]:
    """``command`` with the temporary paths after --out and --json as DIR and FILE."""
    out = list(command)
    for flag, name in (("--out", "DIR"), ("--json", "FILE")):
        if flag in out:
            out[out.index(flag) + 1] = name
    return out


def _rate_key(rate) -> str:
    return "inf" if str(rate) == "inf" or math.isinf(float(rate)) else f"{float(rate):g}"


def git(root: Path, *arguments: str) -> str:
    return subprocess.run(
        ["git", "-C", str(root), *arguments], capture_output=True, text=True, check=True
    ).stdout.strip()


def record(path: Path, workers: int) -> None:
    import drake_jump

    root = package_root()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        print(f"recording from {root}", file=sys.stderr)
        data = {
            "description": (
                "Numbers of drake_jump before the redesign of the layers above the physics "
                "(control, simulation, optimisation, studies), which it must keep. Written by "
                "benchmarks/bench_baseline.py --record; commands run from package_root with "
                "the package's venv (drake-jump = python -m drake_jump.cli)."
            ),
            "package_root": str(root),
            "package_commit": git(root, "rev-parse", "HEAD"),
            "work_tree_clean": git(root, "status", "--porcelain", "--untracked-files=no") == "",
            "package_version": drake_jump.__version__,
            "recorded": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "machine": {
                "python": platform.python_version(),
                "platform": platform.platform(),
                "processor": platform.machine(),
                "cpu_count": os.cpu_count(),
                "versions": _versions(),
            },
            "run_a": record_run_a(root, tmp),
            "optimize": {f"seed_{s}": record_optimization(root, tmp, s) for s in (0, 1)},
        }
        command, conditions = run_strengthening(tmp, workers, root)
        data["strengthening_study"] = {"command": command, "conditions": conditions}
        command, rows = run_countermovement(tmp, workers, root)
        data["countermovement_study"] = {"command": command, "rates": rows}
    path.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {path}", file=sys.stderr)


def _versions() -> dict[str, str]:
    from importlib.metadata import version

    return {p: version(p) for p in ("drake", "numpy", "numba", "scipy", "cma", "sympy")}


# ----------------------------------------------------------------------------- compare


class Comparison:
    def __init__(self) -> None:
        self.failures: list[str] = []

    def number(self, label: str, old, new, tolerance: float, unit: str) -> None:
        if old is None or new is None:
            ok = old is None and new is None
            print(f"    {label:28s} {old!s:>20s} {new!s:>20s}   {'same' if ok else 'DIFFERS'}")
        else:
            diff = float(new) - float(old)
            ok = abs(diff) <= tolerance
            print(
                f"    {label:28s} {old:20.12f} {new:20.12f}   {diff:+.3e} {unit}"
                + ("" if ok else f"   DIFFERS (> {tolerance:g})")
            )
        if not ok:
            self.failures.append(label)

    def reported(self, key: str, new: dict) -> bool:
        """Whether the new output has ``key`` (else say so: not compared)."""
        if new.get(key) is None:
            print(f"    {key:28s} {'':>20s} {'not reported':>20s}   not compared")
            return False
        return True

    def exact(self, label: str, old, new) -> None:
        ok = old == new
        print(f"    {label:28s} {old!s:>20s} {new!s:>20s}   {'same' if ok else 'DIFFERS'}")
        if not ok:
            self.failures.append(label)

    def path(self, label: str, old, new) -> None:
        """An optimiser's path (an evaluation count): printed, not compared."""
        print(f"    {label:28s} {old!s:>20s} {new!s:>20s}   (path, not compared)")

    def times(self, label: str, old: dict | None, new: dict | None) -> None:
        """Switch times (s) per MTC: the largest difference, at SWITCH_TOLERANCE_S."""
        if not old or not new:
            self.exact(label, old is None, new is None)
            return
        diff = max(abs(float(new[m]) - float(old[m])) for m in old)
        ok = diff <= SWITCH_TOLERANCE_S and set(old) == set(new)
        print(
            f"    {label:28s} {'':>20s} {'':>20s}   max |diff| {diff:.3e} s"
            + ("" if ok else "   DIFFERS")
        )
        if not ok:
            self.failures.append(label)


def compare_strengthening(recorded: dict, tmp: Path, workers: int, cmp: Comparison) -> None:
    started = time.perf_counter()
    _, conditions = run_strengthening(tmp, workers, Path.cwd())
    print(f"\nstrengthening study ({time.perf_counter() - started:.0f} s)")
    print(f"    {'':28s} {'recorded':>20s} {'now':>20s}")
    for name, old in recorded["conditions"].items():
        new = conditions.get(name)
        print(f"  {name}")
        if new is None:
            cmp.failures.append(f"{name}: missing")
            print("    MISSING")
            continue
        cmp.exact("status", old["status"], new["status"])
        cmp.number("apex (m)", old["apex_height_m"], new["apex_height_m"], APEX_TOLERANCE_M, "m")
        cmp.number(
            "total MTC work (J)",
            old["total_mtc_work_J"],
            new["total_mtc_work_J"],
            WORK_TOLERANCE_J,
            "J",
        )
        # efficacy: the work's relative tolerance (0.5 J of 650 J)
        cmp.number("efficacy", old["efficacy_ratio"], new["efficacy_ratio"], 1e-3, "")
        cmp.path("evaluations", old["evaluations"], new["evaluations"])
        cmp.times("switch times", old["switch_times_s"], new["switch_times_s"])
    for name in set(conditions) - set(recorded["conditions"]):
        cmp.failures.append(f"{name}: not in the record")
        print(f"  {name}: NOT IN THE RECORD")


def compare_countermovement(recorded: dict, tmp: Path, workers: int, cmp: Comparison) -> None:
    started = time.perf_counter()
    _, rows = run_countermovement(tmp, workers, Path.cwd())
    print(f"\ncountermovement study ({time.perf_counter() - started:.0f} s)")
    if recorded.get("note"):
        print(textwrap.fill(recorded["note"], 88, initial_indent="  ", subsequent_indent="  "))
    print(f"    {'':28s} {'recorded':>20s} {'now':>20s}")
    for rate, old in recorded["rates"].items():
        new = rows.get(rate)
        print(f"  dSTIM/dt {rate}/s")
        if new is None:
            cmp.failures.append(f"rate {rate}: missing")
            print("    MISSING")
            continue
        for key in ("cmj_apex_m", "sj_apex_m"):  # the headline: required
            cmp.number(key, old[key], new.get(key), APEX_TOLERANCE_M, "m")
        for key, tolerance, unit in (
            ("cmj_lowest_cm_m", APEX_TOLERANCE_M, "m"),
            ("cmj_propulsion_work_J", WORK_TOLERANCE_J, "J"),
            ("sj_work_J", WORK_TOLERANCE_J, "J"),
        ):
            if cmp.reported(key, new):
                cmp.number(key, old[key], new[key], tolerance, unit)
        for key in ("cmj_evaluations", "sj_evaluations"):
            if cmp.reported(key, new):
                cmp.path(key, old[key], new[key])
        for key in ("cmj_off_times_s", "cmj_on_times_s", "sj_switch_times_s"):
            if key in old and cmp.reported(key, new):
                cmp.times(key, old[key], new[key])
    for rate in set(rows) - set(recorded["rates"]):
        cmp.failures.append(f"rate {rate}: not in the record")
        print(f"  dSTIM/dt {rate}/s: NOT IN THE RECORD")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("strengthening", "countermovement"))
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--baseline", type=Path, default=BASELINE)
    parser.add_argument("--record", action="store_true", help="write the record instead")
    parser.add_argument("--out", type=Path, default=BASELINE, help="file of --record")
    args = parser.parse_args()
    if args.record:
        record(args.out, args.workers)
        return 0
    recorded = json.loads(args.baseline.read_text())
    print(f"record: commit {recorded['package_commit']} of {recorded['recorded']}")
    cmp = Comparison()
    with tempfile.TemporaryDirectory() as name:
        if args.only in (None, "strengthening"):
            compare_strengthening(recorded["strengthening_study"], Path(name), args.workers, cmp)
        if args.only in (None, "countermovement"):
            compare_countermovement(
                recorded["countermovement_study"], Path(name), args.workers, cmp
            )
    if cmp.failures:
        print(f"\nDIFFERENT from the record: {', '.join(cmp.failures)}")
        return 1
    print("\nthe same results as the record (to an optimum's precision)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
