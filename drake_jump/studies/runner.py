"""Running a study: optimise (or reuse) each condition's control, simulate, report.

:func:`run_study` takes a validated :class:`~drake_jump.studies.format.Study` and writes one
folder::

    OUT/
      index.md, index.html   what is where, the summary table and the key findings
      study.json             every condition's summary + switch times + provenance
      summary.md/.csv        apex height, rise, take-off time, total work, efficacy
      switch_times.md        switch times relative to the first, and their changes
      sensitivity.md/.csv    height lost per 5 ms shift of each switch time
      published.md/.csv      published figures beside ours (studies that give them)
      conditions/NAME.json   the result file of each condition (drake-jump report reads it)
      report/                the analysis report of all conditions (drake_jump.analysis.report)

Conditions whose control is optimised run first, in parallel across ``workers``
processes (or on a Dask cluster): whole optimisations are distributed when there are
several, and a single one uses the workers for its population. ``reuse`` conditions
then take their source's optimal switch times. A condition whose manipulations make
the model invalid (no equilibrium, a non-physical value) is reported as such, and the
conditions that reuse it are skipped; the others go on. The folder is written under
a temporary name beside OUT and renamed at the end, so it is never half-written.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.cli.common import to_jsonable
from drake_jump.model.params import MUSCLE_NAMES, parameters_from_dict
from drake_jump.ocp.optimize import (
    CmaesSettings,
    OptimizerSettings,
    SwitchTimeProblem,
    optimize,
)
from drake_jump.sim.simulation import Model, SimulationResult, provenance, simulate
from drake_jump.studies.format import EXPLICIT, OPTIMISE, REUSE, Study
from drake_jump.util.errors import DrakeJumpError, InputError
from drake_jump.util.version import __version__

FAST_ENV = "DRAKE_JUMP_FAST"
"""Environment variable: when set to 1, studies run with small optimiser budgets (for
notebooks executed by the test suite and quick looks)."""
SENSITIVITY_SHIFT_S = 0.005
"""s: the shift of one switch time whose loss of height the sensitivity table reports."""
STUDY_MARKER = "study.json"
"""File that marks a folder as a study folder (so it may be replaced by a new run)."""


def fast_mode() -> bool:
    """True when :data:`FAST_ENV` asks for small budgets."""
    return os.environ.get(FAST_ENV, "") not in ("", "0")


@dataclass(frozen=True)
class StudyOptions:
    """How to run a study (not what it is: that is the study file)."""

    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    """Processes on this machine."""
    scheduler: Any = None
    """A Dask ``distributed.Client`` or scheduler address instead of local processes."""
    optimizer: OptimizerSettings = field(default_factory=OptimizerSettings)
    """Settings of every optimisation (seed, budget, back end)."""
    animation: bool = True
    replay: bool = True
    progress: bool = True
    command: str | None = None
    """The command line that ran the study (provenance); default ``sys.argv``."""

    @classmethod
    def fast(cls, **changes: Any) -> StudyOptions:
        """Small budgets, no animation or 3-D replay: for tests and fast notebooks."""
        opt = OptimizerSettings(max_evaluations=160, cmaes=CmaesSettings(popsize=8))
        return replace(cls(optimizer=opt, animation=False, replay=False), **changes)

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise InputError(f"workers: must be a whole number >= 1, got {self.workers!r}")


@dataclass
class ConditionOutcome:
    """What became of one condition."""

    name: str
    status: str
    """``ok``, ``invalid`` (its model could not be built or simulated) or ``skipped``
    (it reuses the switch times of a condition that failed)."""
    manipulations: tuple[str, ...] = ()
    control: str = OPTIMISE
    error: str | None = None
    switch_times_s: np.ndarray | None = None
    result: SimulationResult | None = None
    model: Model | None = None
    optimization: dict[str, Any] | None = None
    sensitivity: dict[str, dict[str, float]] | None = None
    """Per MTC: ``earlier_mm`` and ``later_mm``, the apex lost when its switch time alone
    moves 5 ms earlier or later (negative: the jump got higher)."""

    def summary(self) -> dict[str, Any]:
        """The simulate summary keys plus switch_times_s (the JSON of ``study --json``)."""
        if self.result is None:
            return {
                "status": self.status,
                "error": self.error,
                "manipulations": list(self.manipulations),
            }
        out = dict(self.result.summary)
        out["status"] = self.status
        out["control"] = self.control
        if self.optimization is not None:
            out["evaluations"] = self.optimization["evaluations"]
            out["wall_time_s"] = self.optimization["wall_time_s"]
        if self.sensitivity is not None:
            out["sensitivity_mm_per_5ms"] = self.sensitivity
        return out

    def record(self, command: str | None) -> dict[str, Any]:
        """The condition's result file (readable by ``drake-jump report``)."""
        assert self.result is not None
        out = self.result.record(command)
        out["condition"] = self.name
        out["control"] = self.control
        if self.optimization is not None:
            out["evaluations"] = self.optimization["evaluations"]
            out["wall_time_s"] = self.optimization["wall_time_s"]
            out["optimization"] = self.optimization["describe"]
        if self.sensitivity is not None:
            out["sensitivity_mm_per_5ms"] = self.sensitivity
        return out


@dataclass
class StudyOutcome:
    """All conditions of a run, in the study's file order, and where they were written."""

    study: Study
    conditions: dict[str, ConditionOutcome]
    out_dir: Path | None
    wall_time_s: float

    def summaries(self) -> dict[str, dict[str, Any]]:
        return {name: c.summary() for name, c in self.conditions.items()}


# ----------------------------------------------------------------------------- tasks


def optimise_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """Optimise one condition from plain data (runs in a worker process or in-process).

    ``task``: ``parameters`` (the YAML-schema mapping), ``manipulations``, ``posture``,
    ``ramp_rate``, ``settings`` (an OptimizerSettings) and ``workers``.
    """
    model = Model(
        parameters_from_dict(task["parameters"], source="study condition"),
        manipulations=task["manipulations"],
    )
    problem = SwitchTimeProblem.create(model, posture=task["posture"], ramp_rate=task["ramp_rate"])
    result = optimize(problem, task["settings"], workers=task["workers"])
    return {
        "switch_times_s": [float(t) for t in result.switch_times_s],
        "apex_height_m": result.apex_height_m,
        "evaluations": result.evaluations,
        "wall_time_s": result.wall_time_s,
        "describe": result.describe(),
    }


def _safe_optimise_task(task: Mapping[str, Any]) -> dict[str, Any]:
    try:
        return optimise_task(task)
    except DrakeJumpError as err:
        return {"error": str(err)}


def _executor(options: StudyOptions, n_tasks: int) -> tuple[Executor | None, Any]:
    if options.scheduler is not None:
        from drake_jump.ocp.parallel import connect_dask

        client = (
            connect_dask(options.scheduler)
            if isinstance(options.scheduler, str)
            else (options.scheduler)
        )
        return client.get_executor(), client
    if options.workers > 1 and n_tasks > 1:
        pool = ProcessPoolExecutor(
            max_workers=min(options.workers, n_tasks),
            mp_context=multiprocessing.get_context("spawn"),
        )
        return pool, pool
    return None, None


# ----------------------------------------------------------------------------- the run


def run_study(
    study: Study, out_dir: str | Path | None, options: StudyOptions | None = None
) -> StudyOutcome:
    """Run every condition of ``study`` and write the study folder ``out_dir`` (None:
    compute only). See the module docstring for the folder's contents."""
    options = options if options is not None else StudyOptions()
    start = time.perf_counter()
    out = Path(out_dir).resolve() if out_dir is not None else None
    if out is not None:
        _check_destination(out)
    outcomes: dict[str, ConditionOutcome] = {}
    models: dict[str, tuple[Model, Any]] = {}
    for condition in study.conditions:
        outcome = ConditionOutcome(
            condition.name, "ok", condition.manipulations, condition.control.kind
        )
        outcomes[condition.name] = outcome
        try:
            models[condition.name] = study.model(condition.name)
        except DrakeJumpError as err:
            outcome.status, outcome.error = "invalid", str(err)
    for name, outcome in outcomes.items():
        if outcome.status == "invalid":
            for dependent in study.dependents(name):
                if outcomes[dependent].status == "ok":
                    outcomes[dependent].status = "skipped"
                    outcomes[dependent].error = f"reuses condition {name!r}, which failed"

    bar = _progress(options, len(study.conditions), study.name)
    _optimise_all(study, options, outcomes, models, bar)
    for condition in study.order():
        outcome = outcomes[condition.name]
        if outcome.status != "ok":
            continue
        control = condition.control
        if control.kind == REUSE:
            source = outcomes[control.source]
            if source.switch_times_s is None:
                outcome.status = "skipped"
                outcome.error = f"reuses condition {control.source!r}, which failed"
                continue
            outcome.switch_times_s = np.array(source.switch_times_s)
        elif control.kind == EXPLICIT:
            outcome.switch_times_s = np.asarray(control.switch_times, float)
        model, settings = models[condition.name]
        try:
            outcome.result = simulate(model, outcome.switch_times_s, **settings.simulate_options())
            outcome.model = model
            if control.kind == OPTIMISE:
                outcome.sensitivity = sensitivity(model, outcome.result)
        except DrakeJumpError as err:
            outcome.status, outcome.error = "invalid", str(err)
        if control.kind != OPTIMISE and bar is not None:
            bar.update(1)
            _note(bar, outcome)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - start
    result = StudyOutcome(study, outcomes, out, wall)
    if out is not None:
        write_study_folder(result, out, options)
    return result


def _progress(options: StudyOptions, total: int, name: str):
    if not options.progress:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=f"study {name}",
        unit="condition",
        file=sys.stderr,
        dynamic_ncols=True,
        disable=None,
    )


def _note(bar, outcome: ConditionOutcome) -> None:
    if outcome.result is not None:
        bar.set_postfix_str(f"{outcome.name}: apex {outcome.result.summary['apex_height_m']:.4f} m")
    else:
        bar.set_postfix_str(f"{outcome.name}: {outcome.status}")


def _optimise_all(study, options, outcomes, models, bar) -> None:
    names = [
        c.name
        for c in study.conditions
        if c.control.kind == OPTIMISE and outcomes[c.name].status == "ok"
    ]
    if not names:
        return
    executor, owner = _executor(options, len(names))
    inner_workers = 1 if executor is not None else options.workers
    if executor is not None:
        # compile the fast path here first: numba's on-disk cache then serves the
        # workers, instead of every worker compiling the same code at the same time
        _warm_up(*models[names[0]])
    tasks = []
    for name in names:
        model, settings = models[name]
        opts = settings.simulate_options()
        tasks.append(
            {
                "parameters": model.parameters.to_dict(),
                "manipulations": list(model.manipulations),
                "posture": opts["posture"],
                "ramp_rate": opts["ramp_rate"],
                "settings": options.optimizer,
                "workers": inner_workers,
            }
        )
    try:
        if executor is None:
            results = map(_safe_optimise_task, tasks)
        else:
            results = executor.map(_safe_optimise_task, tasks)
        for name, found in zip(names, results, strict=True):
            outcome = outcomes[name]
            if "error" in found:
                outcome.status, outcome.error = "invalid", found["error"]
                for dependent in study.dependents(name):
                    outcomes[dependent].status = "skipped"
                    outcomes[dependent].error = f"reuses condition {name!r}, which failed"
            else:
                outcome.switch_times_s = np.array(found["switch_times_s"])
                outcome.optimization = found
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(
                    f"{name}: optimised, apex {found.get('apex_height_m', float('nan')):.4f} m"
                )
    finally:
        if owner is not None and isinstance(owner, ProcessPoolExecutor):
            owner.shutdown(cancel_futures=True)


def _warm_up(model: Model, settings) -> None:
    from drake_jump.sim.evaluator import make_evaluator

    try:
        evaluator = make_evaluator(model, "compiled")
        evaluator(np.zeros(len(MUSCLE_NAMES)), model.equilibrium(settings.posture_name))
    except (DrakeJumpError, ImportError):
        pass  # the optimisation itself will report what is wrong


def sensitivity(
    model: Model, result: SimulationResult, shift_s: float = SENSITIVITY_SHIFT_S
) -> dict[str, dict[str, float]]:
    """Apex height lost (mm) when one switch time alone moves ``shift_s`` earlier or
    later, per MTC (compiled engine, from the result's initial state and ramp rate).
    Optima of this kind are flat in some directions: this says which."""
    from drake_jump.sim.evaluator import make_evaluator

    evaluator = make_evaluator(model, "compiled")
    base = evaluator(result.switch_times, result.initial_state, result.ramp_rate)
    out: dict[str, dict[str, float]] = {}
    for i, name in enumerate(MUSCLE_NAMES):
        losses = {}
        for label, sign in (("earlier_mm", -1.0), ("later_mm", 1.0)):
            ts = np.array(result.switch_times, float)
            ts[i] += sign * shift_s
            if ts[i] < 0:  # every switch earlier by the same amount: the same jump
                ts -= ts[i]
            moved = evaluator(ts, result.initial_state, result.ramp_rate)
            losses[label] = (base.apex_height_m - moved.apex_height_m) * 1000.0
        out[name] = losses
    return out


# ----------------------------------------------------------------------------- writing


def _check_destination(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / STUDY_MARKER).is_file():
        raise InputError(f"{out}: folder exists and is not a study folder; choose another")
    if not out.parent.is_dir():
        raise InputError(f"{out.parent}: folder does not exist")


def _fmt(value: float | None, spec: str) -> str:
    return "—" if value is None or not math.isfinite(value) else format(value, spec)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _csv(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    return "\n".join(",".join(str(v) for v in row) for row in [header, *rows]) + "\n"


def summary_rows(outcome: StudyOutcome) -> list[list[Any]]:
    """Per condition: name, status, apex (m), rise (m), take-off time (s), total MTC work
    (J), efficacy, evaluations."""
    rows = []
    for name, c in outcome.conditions.items():
        if c.result is None:
            rows.append([name, c.status, None, None, None, None, None, None])
            continue
        s = c.result.summary
        rows.append(
            [
                name,
                c.status,
                s["apex_height_m"],
                s["rise_m"],
                s["takeoff_time_s"],
                s["total_mtc_work_J"],
                s["efficacy_ratio"],
                None if c.optimization is None else c.optimization["evaluations"],
            ]
        )
    return rows


def _summary_tables(outcome: StudyOutcome) -> tuple[str, str]:
    header = [
        "condition",
        "status",
        "apex (m)",
        "rise (m)",
        "take-off (s)",
        "total MTC work (J)",
        "efficacy",
        "evaluations",
    ]
    rows = summary_rows(outcome)
    md_rows = [
        [
            r[0],
            r[1],
            _fmt(r[2], ".4f"),
            _fmt(r[3], ".4f"),
            _fmt(r[4], ".4f"),
            _fmt(r[5], ".1f"),
            _fmt(r[6], ".4f"),
            "—" if r[7] is None else str(r[7]),
        ]
        for r in rows
    ]
    errors = [
        f"- **{n}** ({c.status}): {c.error}" for n, c in outcome.conditions.items() if c.error
    ]
    md = _table(header, md_rows) + ("\n" + "\n".join(errors) + "\n" if errors else "")
    csv = _csv(header, [["" if v is None else v for v in r] for r in rows])
    return md, csv


def _relative(ts: np.ndarray) -> np.ndarray:
    return ts - ts.min()


def timing_change(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Change (s) of each MTC's switch time relative to the mean switch time of the other
    five: positive when it now switches later relative to the rest. From an equilibrium
    start only differences of switch times matter, and this measure does not depend on
    which MTC happens to switch first."""

    def relative_to_others(ts: np.ndarray) -> np.ndarray:
        ts = np.asarray(ts, float)
        n = len(ts)
        return ts - (ts.sum() - ts) / (n - 1)

    return relative_to_others(after) - relative_to_others(before)


def switch_time_table(outcome: StudyOutcome) -> str:
    """Switch times relative to the first switch (ms), the order of switching, and for
    each comparison the change from its baseline (ms)."""
    header = ["condition", *MUSCLE_NAMES, "order"]
    rows = []
    for name, c in outcome.conditions.items():
        if c.switch_times_s is None:
            continue
        rel = _relative(c.switch_times_s) * 1000
        order = " → ".join(MUSCLE_NAMES[i] for i in np.argsort(c.switch_times_s, kind="stable"))
        rows.append([name, *[f"{v:.1f}" for v in rel], order])
    text = "Switch times relative to the first switch (ms):\n\n" + _table(header, rows)
    for comparison in outcome.study.comparisons:
        base = outcome.conditions[comparison.baseline]
        if base.switch_times_s is None:
            continue
        diff_rows = []
        for name in comparison.conditions:
            c = outcome.conditions[name]
            if name == comparison.baseline or c.switch_times_s is None:
                continue
            d = timing_change(base.switch_times_s, c.switch_times_s) * 1000
            diff_rows.append([name, *[f"{v:+.1f}" for v in d], ""])
        if diff_rows:
            text += (
                f"\nChange from {comparison.baseline} of each switch time relative to "
                "the mean switch time of the other five MTCs (ms; + = later):\n\n"
                + _table(header, diff_rows)
            )
    return text


def _sensitivity_tables(outcome: StudyOutcome) -> tuple[str, str]:
    header = ["condition", "shift", *MUSCLE_NAMES]
    rows, csv_rows = [], []
    for name, c in outcome.conditions.items():
        if c.sensitivity is None:
            continue
        for label, key in (("5 ms earlier", "earlier_mm"), ("5 ms later", "later_mm")):
            values = [c.sensitivity[m][key] for m in MUSCLE_NAMES]
            rows.append([name, label, *[f"{v:.2f}" for v in values]])
            csv_rows.append([name, key, *values])
    md = (
        "Apex height lost (mm) when one switch time alone moves by 5 ms (the others "
        "fixed); small numbers mark directions in which the optimum is flat.\n\n"
        + _table(header, rows)
    )
    return md, _csv(["condition", "shift", *MUSCLE_NAMES], csv_rows)


def published_tables(outcome: StudyOutcome) -> tuple[str, str] | None:
    """The study's published figures beside ours, with the differences (ours - published)."""
    published = outcome.study.published
    if not published:
        return None
    header = ["condition", "figures", *MUSCLE_NAMES, "total", "efficacy"]
    rows, csv_rows = [], []
    for name, pub in published["conditions"].items():
        c = outcome.conditions[name]
        pub_eff = pub.get("efficacy_ratio")
        rows.append(
            [
                name,
                "published",
                *[f"{w:.0f}" for w in pub["mtc_work_J"]],
                f"{pub['total_J']:.0f}",
                _fmt(pub_eff, ".2f"),
            ]
        )
        csv_rows.append(
            [
                name,
                "published",
                *pub["mtc_work_J"],
                pub["total_J"],
                "" if pub_eff is None else pub_eff,
            ]
        )
        if c.result is None:
            continue
        s = c.result.summary
        ours = [s["mtc_work_J"][m] for m in MUSCLE_NAMES]
        total, eff = s["total_mtc_work_J"], s["efficacy_ratio"]
        rows.append([name, "drake_jump", *[f"{w:.0f}" for w in ours], f"{total:.0f}", f"{eff:.3f}"])
        diff = [o - p for o, p in zip(ours, pub["mtc_work_J"], strict=True)]
        d_eff = None if pub_eff is None else eff - pub_eff
        rows.append(
            [
                name,
                "difference",
                *[f"{d:+.0f}" for d in diff],
                f"{total - pub['total_J']:+.0f}",
                _fmt(d_eff, "+.3f"),
            ]
        )
        csv_rows.append([name, "drake_jump", *ours, total, eff])
        csv_rows.append(
            [name, "difference", *diff, total - pub["total_J"], "" if d_eff is None else d_eff]
        )
    md = f"MTC work (J) beside {published['source']}:\n\n" + _table(header, rows)
    return md, _csv(header, csv_rows)


def findings(outcome: StudyOutcome) -> list[str]:
    """Plain sentences on each comparison: height, work and efficacy against its
    baseline, and the largest change of relative switch timing."""
    lines = []
    for comparison in outcome.study.comparisons:
        base = outcome.conditions[comparison.baseline]
        if base.result is None:
            continue
        b = base.result.summary
        for name in comparison.conditions:
            c = outcome.conditions[name]
            if name == comparison.baseline or c.result is None:
                continue
            s = c.result.summary
            dh = (s["apex_height_m"] - b["apex_height_m"]) * 1000
            dw = s["total_mtc_work_J"] - b["total_mtc_work_J"]
            text = (
                f"**{name}** jumps {abs(dh):.1f} mm {'higher' if dh > 0 else 'lower'} than "
                f"**{comparison.baseline}** (apex {s['apex_height_m']:.4f} vs "
                f"{b['apex_height_m']:.4f} m): total MTC work {dw:+.1f} J, efficacy "
                f"{b['efficacy_ratio']:.3f} → {s['efficacy_ratio']:.3f}"
            )
            if c.switch_times_s is not None and base.switch_times_s is not None:
                d = timing_change(base.switch_times_s, c.switch_times_s) * 1000
                if np.max(np.abs(d)) > 0.05:
                    parts = [f"{m} {v:+.1f} ms" for m, v in zip(MUSCLE_NAMES, d, strict=True)]
                    text += (
                        "; each MTC's switch moved, relative to the mean switch time of "
                        "the other five, by " + ", ".join(parts)
                    )
                else:
                    text += "; same switch times"
            lines.append(text + ".")
    return lines


def write_study_folder(outcome: StudyOutcome, out: Path, options: StudyOptions) -> None:
    """Write the study folder atomically (temporary sibling, then rename)."""
    from drake_jump.analysis.report import write_report

    _check_destination(out)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        command = options.command if options.command is not None else " ".join(sys.argv)
        (tmp / "conditions").mkdir()
        for name, c in outcome.conditions.items():
            if c.result is not None:
                (tmp / "conditions" / f"{name}.json").write_text(
                    json.dumps(to_jsonable(c.record(command)), indent=2) + "\n"
                )
        md, csv = _summary_tables(outcome)
        (tmp / "summary.md").write_text(md)
        (tmp / "summary.csv").write_text(csv)
        (tmp / "switch_times.md").write_text(switch_time_table(outcome))
        md, csv = _sensitivity_tables(outcome)
        (tmp / "sensitivity.md").write_text(md)
        (tmp / "sensitivity.csv").write_text(csv)
        published = published_tables(outcome)
        if published is not None:
            (tmp / "published.md").write_text(published[0])
            (tmp / "published.csv").write_text(published[1])
        valid = {n: c.result for n, c in outcome.conditions.items() if c.result is not None}
        if valid:
            write_report(
                valid,
                tmp / "report",
                models={n: c.model for n, c in outcome.conditions.items() if c.model is not None},
                title=f"study {outcome.study.name}",
                animation=options.animation,
                replay=options.replay,
            )
        study_json = {
            "study": outcome.study.name,
            "source": outcome.study.source,
            "description": outcome.study.description,
            "conditions": outcome.summaries(),
            "wall_time_s": outcome.wall_time_s,
            "optimizer": options.optimizer.describe()
            | {"max_evaluations": options.optimizer.max_evaluations},
            "provenance": provenance(
                outcome.study.base_model, outcome.study.manipulations, command
            ),
        }
        (tmp / STUDY_MARKER).write_text(json.dumps(to_jsonable(study_json), indent=2) + "\n")
        _write_index(outcome, tmp, published is not None, bool(valid))
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
            os.rmdir(old)
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _write_index(outcome: StudyOutcome, folder: Path, published: bool, report: bool) -> None:
    study = outcome.study
    parts = [
        f"# Study {study.name}\n",
        study.description + "\n" if study.description else "",
        f"drake_jump {__version__}; {len(outcome.conditions)} conditions in "
        f"{outcome.wall_time_s:.1f} s.\n",
        "## Summary\n",
        (folder / "summary.md").read_text(),
        "## Findings\n",
    ]
    parts += [f"- {line}\n" for line in findings(outcome)] or ["(no comparisons)\n"]
    if published:
        parts += ["\n## Published figures\n", (folder / "published.md").read_text()]
    parts += [
        "\n## Switch times\n",
        (folder / "switch_times.md").read_text(),
        "\n## Sensitivity of the height to each switch time\n",
        (folder / "sensitivity.md").read_text(),
    ]
    if report:
        parts += [
            "\n## Figures and the full analysis\n",
            "See [report/index.md](report/index.md) ([HTML](report/index.html)): "
            "stick diagrams, CE curves, time series, work and energy.\n\n",
            "![stick diagrams](report/stick.png)\n\n",
            "![CE curves](report/muscles.png)\n",
        ]
    parts += [
        "\n## Files\n",
        "- `study.json`, `summary.csv`, `sensitivity.csv`"
        + (", `published.csv`" if published else "")
        + "\n",
        "- `conditions/NAME.json`: each condition's result (`drake-jump report` reads it)\n",
    ]
    text = "".join(parts)
    (folder / "index.md").write_text(text)
    (folder / "index.html").write_text(_markdown_page(f"Study {study.name}", text))


def _markdown_page(title: str, markdown: str) -> str:
    """A self-contained HTML page that shows the Markdown as preformatted text with
    the figures inline (no converter dependency)."""
    import html
    import re

    body = []
    for line in markdown.splitlines():
        image = re.match(r"!\[(.*)\]\((.*)\)", line)
        if image:
            body.append(
                f'<p><img src="{html.escape(image.group(2))}" '
                f'alt="{html.escape(image.group(1))}" style="max-width:100%"></p>'
            )
        elif line.startswith("#"):
            level = min(len(line) - len(line.lstrip("#")), 4)
            body.append(f"<h{level}>{html.escape(line.lstrip('#').strip())}</h{level}>")
        elif line.strip():
            body.append(f"<pre>{html.escape(line)}</pre>")
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
        "</title><style>pre{margin:0;font-size:13px}</style></head><body>"
        + "\n".join(body)
        + "</body></html>\n"
    )
