"""Running a study: optimise (or reuse, or take) each condition's control, simulate, report.

One runner for every study file (:mod:`drake_jump.studies.format`), whatever the
families of its conditions. :func:`run_study` takes a validated
:class:`~drake_jump.studies.format.Study`, runs its conditions into a
:class:`~drake_jump.studies.outcome.StudyOutcome` and writes the study folder from it
(:func:`~drake_jump.studies.folder.write_study_folder`: its tables are those of
:mod:`drake_jump.studies.tables`); :func:`study_command` is ``drake-jump study``.

The conditions run in the stages of :meth:`Study.stages` (a condition after those whose
control or jump it needs). In each stage the optimised conditions run first, in
parallel across ``workers`` processes (or on a Dask cluster; the job pipeline of
:mod:`drake_jump.studies.jobs`): whole optimisations are distributed when there are
several, and a single one uses the workers for its population; then every condition of
the stage is simulated on the Diagram. A condition's optimisation is
``OptimalControlProblem.create(model, variables)`` over the decision variables of its
family (:mod:`drake_jump.studies.families`), started from its own model's equilibrium
(or a posture of another condition's jump, key ``start``). A condition whose
manipulations make the model invalid (no equilibrium, a non-physical value) is reported
as such, and the conditions that need it are skipped; the others go on.

Fast mode (:func:`~drake_jump.studies.options.fast_mode`) runs every optimisation with
the study's ``fast`` settings (small budgets) and writes no animation or 3-D replay.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from tqdm import tqdm

from drake_jump.control.base import Control, DecisionVariables
from drake_jump.control.registry import control_from_dict
from drake_jump.model.manipulations import ConditionSettings
from drake_jump.ocp.engines import make_evaluator
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.sim.simulation import simulate
from drake_jump.sim.summary import lowest_cm
from drake_jump.studies.families import control_times, optimisation, with_times
from drake_jump.studies.folder import check_study_folder, write_study_folder
from drake_jump.studies.format import OPTIMISE, REUSE, Condition, Study, load_study
from drake_jump.studies.jobs import (
    OptimisationTask,
    dask_client,
    executor,
    run_jobs,
    safe_optimise,
    warm_up,
)
from drake_jump.studies.options import StudyOptions, fast_mode
from drake_jump.studies.outcome import ConditionOutcome, StudyOutcome, seed_runs
from drake_jump.studies.tables import findings, summary_table, timing_change
from drake_jump.util.errors import DrakeJumpError, EquilibriumError, InputError
from drake_jump.util.files import (
    check_distinct,
    check_output_file,
    emit_json,
    resolved,
    write_folder_or_recover,
)

SENSITIVITY_SHIFT_S = 0.005
"""s: the shift of one time whose loss of height the sensitivity table reports."""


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
        return control.control  # explicit (the switch_times shorthand made at loading)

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
    with dask_client(options.scheduler, options.connect_timeout_s) as client:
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


def study_inputs(study: Study) -> list[tuple[str, str | Path | None]]:
    """The files a study was read from (its file, its parameter file), to be kept."""
    files = [("the study file", study.source), ("the study's model", study.parameters.source)]
    return [(what, path) for what, path in files if path and os.path.isfile(path)]


# ----------------------------------------------------------------------------- the command


def study_command(
    study: str | Path | Study,
    out: str | Path | None = None,
    *,
    json: str | Path | None = None,
    stream: TextIO | None = None,
    **run: Any,
) -> StudyOutcome:
    """``drake-jump study``: run a study (a built-in name, a file, or a Study) and write
    its folder ``out`` (default ``results/NAME``), then print its summary table, the
    findings and where the folder is (to ``stream``, default stdout), and write the
    conditions' summaries as JSON to ``json`` (a path, or ``-`` for stdout instead of
    the table).

    ``run``: how it runs, the keywords of :meth:`StudyOptions.for_command` (the same
    for a sweep: workers or a scheduler, fast mode, settings over the file's,
    animation, replay, progress, the command line). InputError for bad options, before
    anything runs."""
    options = StudyOptions.for_command(**run)
    if not isinstance(study, Study):
        study = load_study(study)
    options.settings_for(study)  # bad settings fail here, before anything runs
    folder = Path(out) if out is not None else Path("results") / study.name
    if json is not None:
        check_output_file(json, "--json")
    check_distinct([("--out", folder), ("--json", json)], study_inputs(study))
    # resolved now: ``--out .`` in the folder itself leaves the current folder a removed one
    where = resolved(folder)
    check_study_folder(where, study, make_parent=out is None)  # the default results/ is made
    outcome = run_study(study, where, options)
    if json is not None:
        emit_json(outcome.summaries(), json, recover_in=where)
    if str(json) != "-":
        stream = stream if stream is not None else sys.stdout
        stream.write(summary_table(outcome).markdown() + "\n")
        for line in findings(outcome):
            stream.write("- " + line.replace("**", "") + "\n")
        stream.write(f"\nstudy folder: {folder}  (open {folder / 'index.html'})\n")
    return outcome


__all__ = [
    "SENSITIVITY_SHIFT_S",
    "ConditionOutcome",
    "StudyOptions",
    "StudyOutcome",
    "fast_mode",
    "findings",
    "run_study",
    "sensitivity",
    "study_command",
    "timing_change",
    "write_study_folder",
]
