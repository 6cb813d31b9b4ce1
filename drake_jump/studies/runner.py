"""Running a study: optimise (or reuse, or take) each condition's control, simulate, report.

One runner for every study file (:mod:`drake_jump.studies.format`), whatever the
families of its conditions. :func:`run_study` takes a validated
:class:`~drake_jump.studies.format.Study` and writes one folder::

    OUT/
      index.md, index.html   what is where, the summary table and the key findings
      study.json             every condition's summary (+ its control) + provenance
      summary.md/.csv        apex height, rise, take-off time, total work, efficacy
      switch_times.md        switch(-on) times relative to the first, and their changes
      sensitivity.md/.csv    height lost per 5 ms shift of each time of an optimum
      published.md/.csv      published figures beside ours (studies that give them)
      comparisons.csv        every named comparison's values and differences
      comparisons/NAME.md    a named comparison's tables; NAME.png, NAME_KEY.png its
                             figures; NAME/PAIR/ the report of each pair (``report``)
      conditions/NAME.json   the result file of each condition (drake-jump report reads it)
      report/                the analysis report of all conditions (drake_jump.analysis.report)

The conditions run in the stages of :meth:`Study.stages` (a condition after those whose
control or jump it needs). In each stage the optimised conditions run first, in
parallel across ``workers`` processes (or on a Dask cluster): whole optimisations are
distributed when there are several, and a single one uses the workers for its
population; then every condition of the stage is simulated on the Diagram. A
condition's optimisation is ``OptimalControlProblem.create(model, variables)`` over the
decision variables of its family (:mod:`drake_jump.studies.families`), started from its
own model's equilibrium (or a posture of another condition's jump, key ``start``). A
condition whose manipulations make the model invalid (no equilibrium, a non-physical
value) is reported as such, and the conditions that need it are skipped; the others go
on. The folder is built under a temporary name beside OUT and swapped in at the end
(:func:`drake_jump.util.files.build_folder`), so it is never half-written.

Fast mode (:func:`fast_mode`: ``DRAKE_JUMP_FAST`` set to ``1``, ``true`` or ``yes``;
``0``, ``false``, ``no`` or empty is off) runs every optimisation with the study's
``fast`` settings (small budgets) and writes no animation or 3-D replay: for the test
suite, executed notebooks and quick looks.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from tqdm import tqdm

from drake_jump.analysis.figures import FIGURE_FORMATS
from drake_jump.analysis.report import forked, write_report
from drake_jump.control.base import Control, DecisionVariables
from drake_jump.control.registry import control_from_dict
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.model.manipulations import ConditionSettings
from drake_jump.ocp.engines import make_evaluator
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.sim.simulation import simulate
from drake_jump.sim.summary import lowest_cm
from drake_jump.studies.comparisons import (
    compare,
    comparison_figures,
    comparison_markdown,
    comparisons_csv,
)
from drake_jump.studies.families import control_times, optimisation, with_times
from drake_jump.studies.format import OPTIMISE, REUSE, Condition, Study, load_study
from drake_jump.studies.free import write_free_stimulation
from drake_jump.studies.jobs import (
    OptimisationTask,
    dask_client,
    default_workers,
    executor,
    run_jobs,
    safe_optimise,
    warm_up,
)
from drake_jump.studies.numbers import COMPARABLE, propulsion_numbers
from drake_jump.studies.options import FAST_FORMATS, StudyOptions, fast_mode
from drake_jump.util.checks import MUSCLES
from drake_jump.util.errors import DrakeJumpError, EquilibriumError, InputError
from drake_jump.util.files import (
    atomic_write_text,
    build_folder,
    check_distinct,
    check_folder_destination,
    check_output_file,
    emit_json,
    json_text,
    resolved,
    write_folder_or_recover,
)
from drake_jump.util.pages import markdown_page
from drake_jump.util.records import provenance
from drake_jump.util.tables import csv_table, markdown_table
from drake_jump.util.version import __version__

SENSITIVITY_SHIFT_S = 0.005
"""s: the shift of one time whose loss of height the sensitivity table reports."""
INTERRUPTED_NOTE = (
    "**The study was interrupted** (Ctrl-C or SIGTERM): {done} of {total} conditions "
    "finished and are written here; the others are marked `interrupted`. Run the study "
    "again for all of them.\n\n"
)
"""The index's line of an interrupted study."""
STUDY_MARKER = "study.json"
"""File that marks a folder as a study folder (so it may be replaced by a new run)."""


@dataclass
class ConditionOutcome:
    """What became of one condition."""

    name: str
    status: str
    """``ok``, ``invalid`` (its model could not be built or simulated) or ``skipped``
    (it needs a condition that failed)."""
    manipulations: tuple[str, ...] = ()
    source: str = OPTIMISE
    """Where its control came from: ``optimise``, ``reuse`` or ``explicit``."""
    error: str | None = None
    control: Control | None = None
    """The control it was simulated with."""
    start: str = ""
    """Where it started (the posture of its equilibrium)."""
    posture: str | tuple[float, ...] | None = None
    """The start posture given to the problem and the simulation (None: the family's)."""
    result: SimulationResult | None = None
    model: Model | None = None
    optimization: dict[str, Any] | None = None
    sensitivity: dict[str, dict[str, float]] | None = None
    """Per time of the control (SOL..HAM for switch times): ``earlier_mm`` and
    ``later_mm``, the apex lost when that time alone moves 5 ms earlier or later
    (negative: the jump got higher)."""

    @property
    def switch_times_s(self) -> np.ndarray | None:
        """s (6,): when each MTC's STIM starts its rise to maximal (None without a control)."""
        return None if self.control is None else np.asarray(self.control.switch_on_times)

    def numbers(self) -> dict[str, Any] | None:
        """The jump's summary plus its propulsion numbers (None without a jump)."""
        if self.result is None:
            return None
        return {**self.result.summary, **propulsion_numbers(self.result)}

    def summary(self) -> dict[str, Any]:
        """The simulate summary keys, the propulsion numbers, and where the control came
        from (the JSON of ``study --json``)."""
        if self.result is None:
            return {
                "status": self.status,
                "error": self.error,
                "manipulations": list(self.manipulations),
            }
        out = self.numbers()
        out["status"] = self.status
        out["control_source"] = self.source
        out["start"] = self.start
        if self.optimization is not None:
            out["evaluations"] = self.optimization["evaluations"]
            out["wall_time_s"] = self.optimization["wall_time_s"]
            if "seeds" in self.optimization:
                out["seeds"] = self.optimization["seeds"]
        if self.sensitivity is not None:
            out["sensitivity_mm_per_5ms"] = self.sensitivity
        return out

    def record(self, command: str | None) -> dict[str, Any]:
        """The condition's result file (readable by ``drake-jump report``)."""
        assert self.result is not None
        out = self.result.record(command)
        out.update(propulsion_numbers(self.result))
        out["condition"] = self.name
        out["control_source"] = self.source
        out["start"] = self.start
        if self.optimization is not None:
            out["evaluations"] = self.optimization["evaluations"]
            out["wall_time_s"] = self.optimization["wall_time_s"]
            out["optimization"] = self.optimization["describe"]
            if "seeds" in self.optimization:
                out["seeds"] = self.optimization["seeds"]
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
    optimizer: OptimizerSettings | None = None
    """The settings of every optimisation."""
    interrupted: bool = False
    """Ctrl-C or SIGTERM stopped the run: only the conditions with a result finished."""

    def summaries(self) -> dict[str, dict[str, Any]]:
        return {name: c.summary() for name, c in self.conditions.items()}

    def comparisons(self) -> list[dict[str, Any]]:
        """Each named comparison (those with keys): its name and the rows of
        :func:`~drake_jump.studies.comparisons.compare`."""
        numbers = {name: c.numbers() for name, c in self.conditions.items()}
        return [
            {"name": c.name, "description": c.description, "pairs": compare(c, numbers)}
            for c in self.study.comparisons
            if c.keys
        ]


# ----------------------------------------------------------------------------- seeds


def seed_runs(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """What the optimisations of one condition with several seeds found: per seed its
    optimum, status and jumps, and the spread of the optima (mm; max - min)."""
    apexes = [r["apex_height_m"] for r in runs]
    return {
        "runs": [
            {
                "seed": r["seed"],
                "apex_height_m": r["apex_height_m"],
                "status": r["status"],
                "evaluations": r["evaluations"],
                "wall_time_s": r["wall_time_s"],
            }
            for r in runs
        ],
        "spread_mm": (max(apexes) - min(apexes)) * 1000.0,
    }


# ----------------------------------------------------------------------------- the run


class _Run:
    """One run of a study: the outcomes so far and the steps of :func:`run_study`."""

    def __init__(self, study: Study, options: StudyOptions, client: Any = None) -> None:
        self.study = study
        self.options = options
        self.settings = options.settings_for(study)
        self.outcomes: dict[str, ConditionOutcome] = {}
        self.models: dict[str, Model] = {}
        self.condition_settings: dict[str, ConditionSettings] = {}
        self.found: dict[str, dict[str, Any]] = {}
        self.bar = None
        self.client = client
        """The Dask client of the run's optimisations (None: this machine)."""

    def fail(self, name: str, status: str, error: str) -> None:
        """Mark ``name`` failed and skip every condition that needs it."""
        outcome = self.outcomes[name]
        outcome.status, outcome.error = status, error
        for dependent in self.study.dependents(name):
            if self.outcomes[dependent].status == "ok":
                self.outcomes[dependent].status = "skipped"
                self.outcomes[dependent].error = f"needs condition {name!r}, which failed"

    def build_models(self) -> None:
        for condition in self.study.conditions:
            self.outcomes[condition.name] = ConditionOutcome(
                condition.name, "ok", condition.manipulations, condition.control.kind
            )
        for condition in self.study.conditions:
            try:
                model, settings = self.study.model(condition.name)
                self.models[condition.name] = model
                self.condition_settings[condition.name] = settings
            except DrakeJumpError as err:
                self.fail(condition.name, "invalid", str(err))

    def run(self) -> None:
        if self.options.progress:
            self.bar = tqdm(
                total=len(self.study.conditions),
                desc=f"study {self.study.name}",
                unit="condition",
                file=sys.stderr,
                dynamic_ncols=True,
                disable=None,
            )
        try:
            for stage in self.study.stages():
                ready = [c for c in stage if self.outcomes[c.name].status == "ok"]
                for condition in ready:
                    self.choose_start(condition)
                self.optimise(
                    [
                        c
                        for c in ready
                        if c.control.kind == OPTIMISE and self.outcomes[c.name].status == "ok"
                    ]
                )
                for condition in ready:
                    if self.outcomes[condition.name].status == "ok":
                        self.simulate(condition)
        finally:
            if self.bar is not None:
                self.bar.close()

    def note(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(text)

    def choose_start(self, condition: Condition) -> None:
        """The start posture of ``condition``: the lowest-CM posture of the jump it
        starts from (when that posture has a static equilibrium), else its own."""
        outcome = self.outcomes[condition.name]
        model = self.models[condition.name]
        own = self.study.start_posture(condition.name, self.condition_settings[condition.name])
        default = model.start_posture(self.study.family(condition.name))
        name = own or default or model.parameters.default_posture
        outcome.posture, outcome.start = own, f"equilibrium in the posture {name!r}"
        source = condition.start_from
        if source is None:
            return
        jump = self.outcomes[source].result
        if jump is None:
            self.fail(condition.name, "skipped", f"needs condition {source!r}, which failed")
            return
        k, _, _ = lowest_cm(jump)
        posture = tuple(float(v) for v in jump.segment_angles[k])
        try:
            model.equilibrium(posture)
        except EquilibriumError as err:
            outcome.start += (
                f" (no static equilibrium in the lowest-CM posture of {source!r}: {err})"
            )
            return
        outcome.posture = posture
        outcome.start = f"equilibrium in the lowest-CM posture of {source!r}"

    def variables(self, condition: Condition) -> DecisionVariables:
        """The decision variables of an optimised condition (warm-started from the
        optimum of its ``initial`` condition)."""
        control = condition.control
        entry = optimisation(control.family)
        options = dict(control.options)
        if entry.rate_option is not None and math.isfinite(condition.ramp_rate):
            options.setdefault(entry.rate_option, condition.ramp_rate)
        where = f"condition {condition.name!r}: control: optimise"
        if control.initial is not None:
            start = self.outcomes[control.initial].control
            options = entry.warm_start(options, start)
        return entry.create(options, where)

    def optimise(self, conditions: Sequence[Condition]) -> None:
        if not conditions:
            return
        tasks: dict[tuple[str, int], OptimisationTask] = {}
        n_tasks = sum(c.control.seeds for c in conditions)
        with executor(self.options.workers, self.client, n_tasks) as where:
            for condition in conditions:
                try:
                    variables = self.variables(condition)
                except DrakeJumpError as err:
                    self.fail(condition.name, "invalid", str(err))
                    continue
                model = self.models[condition.name]
                for k in range(condition.control.seeds):
                    settings = self.settings
                    if k:
                        settings = replace(settings, seed=settings.seed + k)
                    tasks[condition.name, k] = OptimisationTask(
                        parameters=model.parameters.to_dict(),
                        parameter_source=model.parameters.source,
                        manipulations=tuple(model.manipulations),
                        variables=variables,
                        settings=settings,
                        posture=self.outcomes[condition.name].posture,
                        minimum_cm_height=condition.control.minimum_cm_height,
                        workers=1 if where is not None else self.options.workers,
                        # conditions on processes of their own: one thread each
                        threads=1 if where is not None else None,
                    )
            if where is not None and tasks:
                (name, _), first = next(iter(tasks.items()))
                warm_up(first, self.models[name])
            runs: dict[str, list[dict[str, Any]]] = {}

            def found(key: tuple[str, int], result: dict[str, Any]) -> None:
                name = key[0]
                if "error" in result:
                    self.fail(name, "invalid", result["error"])
                    self.note(f"{name}: invalid")
                    return
                runs.setdefault(name, []).append({**result, "seed": tasks[key].settings.seed})

            run_jobs(where, safe_optimise, tasks, found)
        for name, found_runs in runs.items():
            if self.outcomes[name].status != "ok":
                continue
            found_runs.sort(key=lambda f: f["seed"])
            best = max(found_runs, key=lambda f: f["apex_height_m"])
            if len(found_runs) > 1:
                best = {**best, "seeds": seed_runs(found_runs)}
            self.found[name] = best
            self.outcomes[name].optimization = best
            self.note(f"{name}: optimised, apex {best['apex_height_m']:.4f} m")

    def interrupt(self) -> None:
        """Ctrl-C or SIGTERM: every condition not simulated yet is ``interrupted``."""
        for outcome in self.outcomes.values():
            if outcome.status == "ok" and outcome.result is None:
                outcome.status = "interrupted"
                outcome.error = "not finished: the study was interrupted"

    def control_of(self, condition: Condition) -> Control:
        control = condition.control
        if control.kind == OPTIMISE:
            return control_from_dict(self.found[condition.name]["control"], "optimum")
        if control.kind == REUSE:
            return self.outcomes[control.source].control
        if control.control is not None:
            return control.control
        return SwitchTimeControl.create(control.switch_times, condition.ramp_rate)

    def simulate(self, condition: Condition) -> None:
        outcome = self.outcomes[condition.name]
        model = self.models[condition.name]
        try:
            outcome.control = self.control_of(condition)
            result = simulate(model, outcome.control, posture=outcome.posture)
            found = sensitivity(model, result) if condition.control.kind == OPTIMISE else None
            # together: a condition interrupted half-way has no result (it is not finished)
            outcome.result, outcome.model, outcome.sensitivity = result, model, found
        except DrakeJumpError as err:
            self.fail(condition.name, "invalid", str(err))
        if self.bar is not None:
            self.bar.update(1)
            if outcome.result is not None:
                self.note(f"{outcome.name}: apex {outcome.result.summary['apex_height_m']:.4f} m")
            else:
                self.note(f"{outcome.name}: {outcome.status}")


def run_study(
    study: Study, out_dir: str | Path | None, options: StudyOptions | None = None
) -> StudyOutcome:
    """Run every condition of ``study`` and write the study folder ``out_dir`` (None:
    compute only). See the module docstring for the folder's contents.

    Ctrl-C (or SIGTERM, :mod:`drake_jump.util.interrupts`) keeps what finished, as a
    sweep does: the conditions simulated so far are written (the others marked
    ``interrupted``, the index saying that the study was interrupted; no animation or
    replay), and the outcome has ``interrupted`` set. Ctrl-C while the folder is
    written writes it again that way."""
    options = options if options is not None else StudyOptions()
    start = time.perf_counter()
    out = resolved(out_dir) if out_dir is not None else None
    if out is not None:
        check_study_folder(out, study)
    interrupted = False
    # an unreachable scheduler fails here, before anything runs
    with dask_client(options.scheduler) as client:
        run = _Run(study, options, client)
        try:
            run.build_models()
            run.run()
        except KeyboardInterrupt:
            interrupted = True  # keep what finished
            run.interrupt()
    wall = time.perf_counter() - start
    result = StudyOutcome(study, run.outcomes, out, wall, run.settings, interrupted)
    if out is not None:
        if interrupted:
            options = replace(options, animation=False, replay=False)
        try:
            write_folder_or_recover(
                out, lambda where: write_study_folder(result, where, options), "study folder"
            )
        except KeyboardInterrupt:
            if interrupted:
                raise
            # Ctrl-C while writing: again, without what is slow, the index saying so
            # (further signals wait: drake_jump.util.interrupts)
            result.interrupted = True
            quick = replace(options, animation=False, replay=False)
            write_folder_or_recover(
                out, lambda where: write_study_folder(result, where, quick), "study folder"
            )
    return result


def sensitivity(
    model: Model, result: SimulationResult, shift_s: float = SENSITIVITY_SHIFT_S
) -> dict[str, dict[str, float]]:
    """Apex height lost (mm) when one time of the control alone moves ``shift_s`` earlier
    or later, per time (compiled engine, from the result's initial state; the times of
    :func:`~drake_jump.studies.families.control_times`: SOL..HAM for switch times).
    Optima of this kind are flat in some directions: this says which. A moved control
    that is not valid (a switch-on before its switch-off) scores NaN."""
    evaluator = make_evaluator(model, "compiled")
    names, times = control_times(result.control)
    base = evaluator(result.control, result.initial_state)
    out: dict[str, dict[str, float]] = {}
    for i, name in enumerate(names):
        losses = {}
        for label, sign in (("earlier_mm", -1.0), ("later_mm", 1.0)):
            ts = np.array(times, float)
            ts[i] += sign * shift_s
            if ts.min() < 0:  # every time earlier by the same amount: the same jump
                ts -= ts.min()
            try:
                moved = evaluator(with_times(result.control, ts), result.initial_state)
            except InputError:
                losses[label] = math.nan
                continue
            losses[label] = (base.apex_height_m - moved.apex_height_m) * 1000.0
        out[name] = losses
    return out


# ----------------------------------------------------------------------------- tables


def _fmt(value: float | None, spec: str) -> str:
    return "—" if value is None or not math.isfinite(value) else format(value, spec)


SUMMARY_HEADER: tuple[str, ...] = (
    "condition",
    "status",
    "apex (m)",
    "rise (m)",
    "take-off (s)",
    "total MTC work (J)",
    "efficacy",
    "evaluations",
)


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


def summary_tables(outcome: StudyOutcome) -> tuple[str, str]:
    """The summary table as Markdown (with the errors of failed conditions) and CSV."""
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
    md = markdown_table(SUMMARY_HEADER, md_rows) + (
        "\n" + "\n".join(errors) + "\n" if errors else ""
    )
    return md + seed_table(outcome), csv_table(SUMMARY_HEADER, rows)


def seed_table(outcome: StudyOutcome) -> str:
    """Markdown: the optimum of each seed of the conditions optimised with several, and
    their spread (empty when there are none)."""
    rows = []
    for name, c in outcome.conditions.items():
        seeds = (c.optimization or {}).get("seeds")
        if seeds is None:
            continue
        runs = seeds["runs"]
        rows.append(
            [
                name,
                ", ".join(str(r["seed"]) for r in runs),
                ", ".join(f"{r['apex_height_m']:.5f}" for r in runs),
                f"{seeds['spread_mm']:.3f}",
                ", ".join(f"{r['status']} ({r['evaluations']})" for r in runs),
            ]
        )
    if not rows:
        return ""
    header = ("condition", "seeds", "optimum per seed (m)", "spread (mm)", "status (jumps)")
    return (
        "\nOptimisations with several seeds (the best is the condition's control; the "
        "spread of their optima shows how well they converged):\n\n" + markdown_table(header, rows)
    )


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
    """Switch(-on) times relative to the first (ms), the order of switching, and for
    each comparison the change from its baseline (ms)."""
    header = ["condition", *MUSCLES, "order"]
    rows = []
    for name, c in outcome.conditions.items():
        if c.switch_times_s is None:
            continue
        rel = (c.switch_times_s - c.switch_times_s.min()) * 1000
        order = " → ".join(MUSCLES[i] for i in np.argsort(c.switch_times_s, kind="stable"))
        rows.append([name, *[f"{v:.1f}" for v in rel], order])
    text = "Switch times relative to the first switch (ms):\n\n" + markdown_table(header, rows)
    for comparison in outcome.study.comparisons:
        by_baseline: dict[str, list[list[str]]] = {}
        for pair in comparison.pairs:
            base = outcome.conditions[pair.baseline]
            c = outcome.conditions[pair.condition]
            if base.switch_times_s is None or c.switch_times_s is None:
                continue
            d = timing_change(base.switch_times_s, c.switch_times_s) * 1000
            by_baseline.setdefault(pair.baseline, []).append(
                [pair.condition, *[f"{v:+.1f}" for v in d], ""]
            )
        for baseline, diff_rows in by_baseline.items():
            text += (
                f"\nChange from {baseline} of each switch time relative to "
                "the mean switch time of the other five MTCs (ms; + = later):\n\n"
                + markdown_table(header, diff_rows)
            )
    return text


def sensitivity_tables(outcome: StudyOutcome) -> tuple[str, str]:
    """The sensitivity of each optimum: Markdown (one table per set of times, e.g. the
    six switch times of squat jumps) and CSV (a column per time of any condition)."""
    groups: dict[tuple[str, ...], list[str]] = {}
    for name, c in outcome.conditions.items():
        if c.sensitivity is not None:
            groups.setdefault(tuple(c.sensitivity), []).append(name)
    columns = list(dict.fromkeys(t for key in groups for t in key))
    labels = (("5 ms earlier", "earlier_mm"), ("5 ms later", "later_mm"))
    tables = []
    for times, names in groups.items():
        rows = [
            [name, label, *[f"{outcome.conditions[name].sensitivity[t][key]:.2f}" for t in times]]
            for name in names
            for label, key in labels
        ]
        tables.append(markdown_table(["condition", "shift", *times], rows))
    csv_rows = [
        [name, key, *[c.sensitivity.get(t, {}).get(key) for t in columns]]
        for name, c in outcome.conditions.items()
        if c.sensitivity is not None
        for _, key in labels
    ]
    md = (
        "Apex height lost (mm) when one switch time alone moves by 5 ms (the others "
        "fixed); small numbers mark directions in which the optimum is flat.\n\n"
        + "\n".join(tables or [markdown_table(["condition", "shift", *MUSCLES], [])])
    )
    return md, csv_table(["condition", "shift", *(columns or MUSCLES)], csv_rows)


def published_tables(outcome: StudyOutcome) -> tuple[str, str] | None:
    """The study's published figures beside ours, with the differences (ours - published)."""
    published = outcome.study.published
    if not published:
        return None
    header = ["condition", "figures", *MUSCLES, "total", "efficacy"]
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
        csv_rows.append([name, "published", *pub["mtc_work_J"], pub["total_J"], pub_eff])
        if c.result is None:
            continue
        s = c.result.summary
        ours = [s["mtc_work_J"][m] for m in MUSCLES]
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
        csv_rows.append([name, "difference", *diff, total - pub["total_J"], d_eff])
    md = f"MTC work (J) beside {published['source']}:\n\n" + markdown_table(header, rows)
    return md, csv_table(header, csv_rows)


def findings(outcome: StudyOutcome) -> list[str]:
    """Plain sentences on each comparison: for each pair the height, work and efficacy
    against its baseline and the largest change of relative switch timing; for a
    comparison with ``explain`` also where the apex difference comes from."""
    lines = []
    explained = {c["name"]: c["pairs"] for c in outcome.comparisons()}
    for comparison in outcome.study.comparisons:
        for pair in comparison.pairs:
            base = outcome.conditions[pair.baseline]
            c = outcome.conditions[pair.condition]
            if base.result is None or c.result is None:
                continue
            b, s = base.result.summary, c.result.summary
            dh = (s["apex_height_m"] - b["apex_height_m"]) * 1000
            dw = s["total_mtc_work_J"] - b["total_mtc_work_J"]
            text = (
                f"**{pair.condition}** jumps {abs(dh):.1f} mm {'higher' if dh > 0 else 'lower'} "
                f"than **{pair.baseline}** (apex {s['apex_height_m']:.4f} vs "
                f"{b['apex_height_m']:.4f} m): total MTC work {dw:+.1f} J, efficacy "
                f"{b['efficacy_ratio']:.3f} → {s['efficacy_ratio']:.3f}"
            )
            d = timing_change(base.switch_times_s, c.switch_times_s) * 1000
            if np.max(np.abs(d)) > 0.05:
                parts = [f"{m} {v:+.1f} ms" for m, v in zip(MUSCLES, d, strict=True)]
                text += (
                    "; each MTC's switch moved, relative to the mean switch time of "
                    "the other five, by " + ", ".join(parts)
                )
            else:
                text += "; same switch times"
            lines.append(text + ".")
        if comparison.explain:
            for row in explained.get(comparison.name, []):
                if "explanation" in row:
                    lines.append(row["explanation"])
    return lines


# ----------------------------------------------------------------------------- writing


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", text).strip("._") or "pair"


def _drawing_workers(options: StudyOptions) -> int:
    """Processes that draw a report's figures: the study's workers, or one in fast mode,
    where many studies run side by side (the test suite) and a second process would only
    add its own overhead."""
    return 1 if options.fast_budget else options.workers


def _pair_reports(outcome: StudyOutcome) -> bool:
    """Whether the study folder has reports of compared pairs (:func:`write_comparisons`)."""
    return any(c.report and c.keys for c in outcome.study.comparisons)


def write_comparisons(
    outcome: StudyOutcome, folder: Path, options: StudyOptions, drawing_workers: int | None = None
) -> list[str]:
    """Write ``comparisons.csv`` and, per named comparison, ``comparisons/NAME.md``, its
    figures and (``report``) a report per pair; the files written, relative to
    ``folder``. ``drawing_workers``: processes that draw each pair's report (default
    :func:`_drawing_workers`)."""
    if drawing_workers is None:
        drawing_workers = _drawing_workers(options)
    results = [
        (c, row["pairs"])
        for c, row in zip(
            [c for c in outcome.study.comparisons if c.keys], outcome.comparisons(), strict=True
        )
    ]
    if not results:
        return []
    files = ["comparisons.csv"]
    atomic_write_text(folder / "comparisons.csv", comparisons_csv(results))
    sub = folder / "comparisons"
    sub.mkdir()
    for comparison, rows in results:
        figures = comparison_figures(comparison, rows, sub, options.formats)
        text = [f"# Comparison {comparison.name}\n"]
        if comparison.description:
            text.append(comparison.description + "\n")
        text.append(comparison_markdown(comparison, rows))
        text += [f"\n![{f}]({f})\n" for f in figures if f.endswith(".png")]
        if comparison.explain:
            text.append("\n## Where the differences come from\n")
            text += [f"- {r['explanation']}\n" for r in rows if "explanation" in r]
        if comparison.report:
            text.append("\n## Reports of each pair\n")
            for r, pair in zip(rows, comparison.pairs, strict=True):
                b, c = outcome.conditions[pair.baseline], outcome.conditions[pair.condition]
                if b.result is None or c.result is None:
                    continue
                target = sub / comparison.name / _slug(pair.label)
                target.parent.mkdir(exist_ok=True)
                report = write_report(
                    {pair.baseline: b.result, pair.condition: c.result},
                    target,
                    models={pair.baseline: b.model, pair.condition: c.model},
                    title=f"{comparison.name}: {pair.condition} vs {pair.baseline}",
                    formats=options.formats,
                    animation=False,
                    replay=False,
                    up=(f"study {outcome.study.name}", "../../.."),
                    workers=drawing_workers,
                )
                rel = f"{comparison.name}/{_slug(pair.label)}"
                files += [f"comparisons/{rel}/{f}" for f in report.files]
                text.append(f"- [{r['label']}]({rel}/index.md) ([HTML]({rel}/index.html))\n")
        atomic_write_text(sub / f"{comparison.name}.md", "".join(text))
        files += [f"comparisons/{comparison.name}.md", *(f"comparisons/{f}" for f in figures)]
    return files


def check_study_folder(out: Path, study: Study, make_parent: bool = False) -> None:
    """That ``out`` can become the folder of ``study``: absent, empty, or the folder of
    the same study (its ``study.json`` names it), never another study's; InputError."""
    check_folder_destination(out, STUDY_MARKER, "study folder", make_parent=make_parent)
    marker = out / STUDY_MARKER
    if not marker.is_file():
        return
    try:
        name = json.loads(marker.read_text(encoding="utf-8")).get("study")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        name = None
    if not isinstance(name, str):
        raise InputError(f"{out}: its {STUDY_MARKER} names no study; choose another folder")
    if name != study.name:
        raise InputError(
            f"{out}: folder of the study {name!r}, not {study.name!r}; choose another "
            "folder or remove it"
        )


def _study_inputs(study: Study) -> list[tuple[str, str | Path | None]]:
    """The files a study was read from (its file, its parameter file), to be kept."""
    files = [("the study file", study.source), ("the study's model", study.parameters.source)]
    return [(what, path) for what, path in files if path and os.path.isfile(path)]


def write_study_folder(outcome: StudyOutcome, out: Path, options: StudyOptions) -> None:
    """Write the study folder atomically (built beside ``out``, then swapped in)."""
    check_study_folder(out, outcome.study)
    command = options.command if options.command is not None else " ".join(sys.argv)
    with build_folder(out) as tmp:
        (tmp / "conditions").mkdir()
        for name, c in outcome.conditions.items():
            if c.result is not None:
                atomic_write_text(tmp / "conditions" / f"{name}.json", json_text(c.record(command)))
        md, csv = summary_tables(outcome)
        atomic_write_text(tmp / "summary.md", md)
        atomic_write_text(tmp / "summary.csv", csv)
        atomic_write_text(tmp / "switch_times.md", switch_time_table(outcome))
        md, csv = sensitivity_tables(outcome)
        atomic_write_text(tmp / "sensitivity.md", md)
        atomic_write_text(tmp / "sensitivity.csv", csv)
        published = published_tables(outcome)
        if published is not None:
            atomic_write_text(tmp / "published.md", published[0])
            atomic_write_text(tmp / "published.csv", published[1])
        valid = {n: c.result for n, c in outcome.conditions.items() if c.result is not None}
        workers = _drawing_workers(options)
        # the report of all conditions and the pairs' reports cost about the same: with
        # two drawing processes, the first is written in a forked one while the others are
        # written here (each on one process), else each report shares its own figures
        split = workers > 1 and bool(valid) and _pair_reports(outcome)

        def main_report() -> None:
            if valid:
                write_report(
                    valid,
                    tmp / "report",
                    models={
                        n: c.model for n, c in outcome.conditions.items() if c.model is not None
                    },
                    title=f"study {outcome.study.name}",
                    formats=options.formats,
                    animation=options.animation,
                    replay=options.replay,
                    up=(f"study {outcome.study.name}", ".."),
                    workers=1 if split else workers,
                )

        with forked(main_report, enabled=split):
            compared = write_comparisons(outcome, tmp, options, 1 if split else workers)
        free = write_free_stimulation(outcome.study, outcome.conditions, tmp)
        settings = outcome.optimizer
        study_json = {
            "study": outcome.study.name,
            "source": outcome.study.source,
            "description": outcome.study.description,
            "conditions": outcome.summaries(),
            "comparisons": outcome.comparisons(),
            "wall_time_s": outcome.wall_time_s,
            "optimizer": None
            if settings is None
            else settings.describe() | {"max_evaluations": settings.max_evaluations},
            "provenance": provenance(
                outcome.study.base_model, outcome.study.manipulations, command
            ),
        }
        if outcome.interrupted:
            study_json["interrupted"] = True
        atomic_write_text(tmp / STUDY_MARKER, json_text(study_json))
        _write_index(outcome, tmp, published is not None, bool(valid), compared, free)


def _write_index(
    outcome: StudyOutcome,
    folder: Path,
    published: bool,
    report: bool,
    compared: list[str],
    free: str = "",
) -> None:
    study = outcome.study
    parts = [
        f"# Study {study.name}\n",
        study.description + "\n\n" if study.description else "",
        f"drake_jump {__version__}; {len(outcome.conditions)} conditions in "
        f"{outcome.wall_time_s:.1f} s.\n\n",
        INTERRUPTED_NOTE.format(
            done=sum(c.result is not None for c in outcome.conditions.values()),
            total=len(outcome.conditions),
        )
        if outcome.interrupted
        else "",
        "## Summary\n",
        (folder / "summary.md").read_text(),
        "## Findings\n",
    ]
    parts += [f"- {line}\n" for line in findings(outcome)] or ["(no comparisons)\n"]
    named = [c for c in study.comparisons if c.keys]
    if compared:
        parts.append("\n## Comparisons\n")
        rows = {c["name"]: c["pairs"] for c in outcome.comparisons()}
        for comparison in named:
            parts.append(f"\n### {comparison.name}\n\n")
            if comparison.description:
                parts.append(comparison.description + "\n\n")
            parts.append(comparison_markdown(comparison, rows[comparison.name]))
            stems = (
                [comparison.name]
                if any(not COMPARABLE[k].per_muscle for k in comparison.keys)
                else []
            )
            stems += [f"{comparison.name}_{k}" for k in comparison.keys if COMPARABLE[k].per_muscle]
            parts += [f"\n![{stem}](comparisons/{stem}.png)\n" for stem in stems]
            parts.append(
                f"\nMore in [comparisons/{comparison.name}.md](comparisons/{comparison.name}.md)"
                + (": the report of each pair's two jumps." if comparison.report else ".")
                + "\n"
            )
    if free:
        parts += ["\n## Free stimulation\n\n", free]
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
        + (", `comparisons.csv`" if compared else "")
        + "\n",
        "- `conditions/NAME.json`: each condition's result (`drake-jump report` reads it)\n",
    ]
    if compared:
        parts.append("- `comparisons/`: each named comparison's tables, figures and reports\n")
    text = "".join(parts)
    atomic_write_text(folder / "index.md", text)
    atomic_write_text(folder / "index.html", markdown_page(f"Study {study.name}", text))


# ----------------------------------------------------------------------------- the command


def study_command(
    study: str | Path | Study,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    seed: int | None = None,
    max_evaluations: int | None = None,
    fast: bool | None = None,
    animation: bool = True,
    replay: bool = True,
    progress: bool = True,
    json: str | Path | None = None,
    command: str | None = None,
    stream: TextIO | None = None,
) -> StudyOutcome:
    """``drake-jump study``: run a study (a built-in name, a file, or a Study) and write
    its folder ``out`` (default ``results/NAME``), then print its summary table, the
    findings and where the folder is (to ``stream``, default stdout), and write the
    conditions' summaries as JSON to ``json`` (a path, or ``-`` for stdout instead of
    the table).

    ``workers`` processes (default: all cores; in fast mode one, this process, since its
    budgets are too small to repay starting a pool's processes) or a Dask
    ``scheduler``; ``seed`` and ``max_evaluations`` override the study's optimiser
    settings; ``fast`` (default :func:`fast_mode`) uses the study's fast settings and
    writes no animation or replay. InputError for bad options, before anything runs."""
    if workers is not None and scheduler is not None:
        raise InputError("give either --workers or --scheduler, not both")
    if not isinstance(study, Study):
        study = load_study(study)
    fast = fast_mode() if fast is None else bool(fast)
    options = StudyOptions(
        workers=workers if workers is not None else 1 if fast else default_workers(),
        scheduler=scheduler,
        seed=seed,
        max_evaluations=max_evaluations,
        fast_budget=fast,
        animation=animation and not fast,
        replay=replay and not fast,
        progress=progress,
        formats=FAST_FORMATS if fast else FIGURE_FORMATS,
        command=command,
    )
    options.settings_for(study)  # bad settings fail here, before anything runs
    folder = Path(out) if out is not None else Path("results") / study.name
    if json is not None:
        check_output_file(json, "--json")
    check_distinct([("--out", folder), ("--json", json)], _study_inputs(study))
    # resolved now: ``--out .`` in the folder itself leaves the current folder a removed one
    where = resolved(folder)
    check_study_folder(where, study, make_parent=out is None)  # the default results/ is made
    outcome = run_study(study, where, options)
    if json is not None:
        emit_json(outcome.summaries(), json, recover_in=where)
    if str(json) != "-":
        stream = stream if stream is not None else sys.stdout
        stream.write((where / "summary.md").read_text() + "\n")
        for line in findings(outcome):
            stream.write("- " + line.replace("**", "") + "\n")
        stream.write(f"\nstudy folder: {folder}  (open {folder / 'index.html'})\n")
    return outcome
