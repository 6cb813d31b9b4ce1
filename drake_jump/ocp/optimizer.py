"""The optimiser: the decision vector of maximal objective, for a problem of any family.

:func:`optimize` reads a problem only through :class:`~drake_jump.ocp.problem.OptimalControlProblem`
(its variables' initial values, scales and bounds, its evaluation spec, its objective);
it never asks which stimulation family it runs, nor which back end it has. The back ends
(``cmaes``, ``nlopt``, ``cmaes+nlopt``, ``ipopt``) are modules of
:mod:`drake_jump.ocp.backends`, each behind :class:`~drake_jump.ocp.backends.base.Backend`
with its own settings, checkpoint record and stop reasons; this module is the loop they
share: the budget, the history, the best candidate so far, checkpoints and resume,
Ctrl-C, progress and the result.

Every back end evaluates the start first (CMA-ES before its first generation; NLopt and
IPOPT begin there) and returns the best point it has evaluated, so a result is never
below its start.

Long runs write a checkpoint atomically after every generation (every
``evaluations_per_checkpoint`` evaluations for NLopt, :mod:`drake_jump.ocp.checkpoint`);
:func:`optimize` with ``resume=True`` continues from it and reaches the same result as an
uninterrupted run (CMA-ES's state and its own random generator are pickled; NLopt and
IPOPT, being deterministic, are replayed from their recorded evaluations). Ctrl-C stops
cleanly with the best result.

>>> problem = OptimalControlProblem.create(load_model("revised"))
>>> result = optimize(problem, OptimizerSettings(seed=1), workers=2)
>>> result.control, result.apex_height_m
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from drake_jump.ocp.backends import BACKENDS, METHODS, Backend, Phase
from drake_jump.ocp.backends.base import FAILED_APEX_M, cost
from drake_jump.ocp.backends.cmaes import CmaesSettings
from drake_jump.ocp.backends.gradient import GradientSettings
from drake_jump.ocp.backends.ipopt import IpoptSettings
from drake_jump.ocp.backends.nlopt import NloptSettings
from drake_jump.ocp.checkpoint import (
    Checkpoint,
    CheckpointError,
    check_destination,
    check_matches,
    checkpoint_lock,
    fingerprint,
    read_checkpoint,
    stored_initial_state,
    write_checkpoint,
)
from drake_jump.ocp.parallel import DEFAULT_CONNECT_TIMEOUT_S, ClusterLost, PopulationEvaluator
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.ocp.result import OptimizationResult
from drake_jump.ocp.settings import DEFAULT_MAX_EVALUATIONS, OptimizerSettings
from drake_jump.ocp.state import RunState
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.util.errors import InputError
from drake_jump.util.files import to_jsonable

tqdm.monitor_interval = 0
"""No tqdm monitor thread, for every progress bar of the package (the optimiser's, a
study's, a sweep's): it outlives the bars, even disabled ones, and a study's report forks
only from a process without other threads; our bars refresh on every update."""

__all__ = [
    "DEFAULT_MAX_EVALUATIONS",
    "FAILED_APEX_M",
    "METHODS",
    "CheckpointError",
    "CmaesSettings",
    "GradientSettings",
    "IpoptSettings",
    "NloptSettings",
    "OptimizationResult",
    "OptimizerSettings",
    "optimize",
    "run_fingerprint",
]


def run_fingerprint(problem: OptimalControlProblem, settings: OptimizerSettings) -> str:
    """SHA-256 of the problem and the optimiser settings (not the budget or workers)."""
    return fingerprint(problem.describe(), to_jsonable(settings.describe()))


# ----------------------------------------------------------------------------- the run


class _Run:
    """One optimisation: its :class:`RunState` (what a checkpoint stores), the loop over
    its method's back ends and the bookkeeping they share
    (:class:`~drake_jump.ocp.backends.base.RunContext`)."""

    def __init__(
        self,
        problem: OptimalControlProblem,
        settings: OptimizerSettings,
        evaluator_factory: Callable[[], PopulationEvaluator] | None,
        checkpoint: Path | None,
        progress: bool,
        callback: Callable[[dict[str, Any]], None] | None,
    ) -> None:
        self.problem = problem
        self.settings = settings
        self.variables = problem.variables
        self.make_population_evaluator = evaluator_factory
        self.checkpoint = checkpoint
        self.callback = callback
        self.progress = progress
        self.bar = None
        self.started = time.perf_counter()
        self.state = RunState(
            phase=settings.backends[0].phase.value,
            initial_state=problem.initial_state.to_dict(),
        )
        self.elapsed_before = 0.0
        self.population_evaluator: PopulationEvaluator | None = None
        self.serial_evaluator: PopulationEvaluator | None = None
        self.descriptions: tuple[dict[str, Any], dict[str, Any], str] | None = None
        """(problem description, settings description, fingerprint) of the checkpoints."""

    # -- bookkeeping
    def wall_time(self) -> float:
        return self.elapsed_before + time.perf_counter() - self.started

    def pool(self) -> PopulationEvaluator:
        if self.population_evaluator is None:
            self.population_evaluator = self.make_population_evaluator()
        return self.population_evaluator

    def save(self) -> None:
        if self.checkpoint is None:
            return
        self.state.wall_time_s = self.wall_time()
        problem, settings, key = self.descriptions
        write_checkpoint(self.checkpoint, Checkpoint(key, problem, settings, self.state))

    def score(self, outcome: JumpOutcome) -> float:
        """The problem's objective of an outcome (m; NaN for a failed simulation)."""
        return self.problem.objective(outcome)

    cost = staticmethod(cost)

    def note(self, x: np.ndarray, apex: float) -> None:
        s = self.state
        s.evaluations += 1
        if not math.isfinite(apex):
            s.failed_evaluations += 1
        elif apex > s.best_apex_m:
            s.best_apex_m = apex
            s.best_x = np.array(x, float)

    def record_history(self, entry: dict[str, Any]) -> None:
        s = self.state
        s.generations += 1
        entry = {
            "generation": s.generations,
            "phase": s.phase,
            "evaluations": s.evaluations,
            "wall_time_s": self.wall_time(),
            "best_apex_m": s.best_apex_m,
            **entry,
        }
        s.history.append(entry)
        if self.bar is not None:
            self.bar.n = s.evaluations
            self.bar.set_postfix_str(f"best {s.best_apex_m:.5f} m", refresh=True)

    def notify(self) -> None:
        """Hand the latest history entry (already checkpointed) to the callback."""
        if self.callback is not None:
            self.callback(dict(self.state.history[-1]))

    # -- the loop
    def current(self) -> Backend | None:
        """The back end of the run's phase (None once done)."""
        phase = self.state.phase
        return None if phase == Phase.DONE else BACKENDS[Phase(phase)]

    def run(self) -> None:
        """Run the method's back ends from the current phase on, one after the other: each
        runs to its stop, the next one follows it, and the run is checkpointed between them."""
        pipeline = self.settings.backends
        while (backend := self.current()) is not None:
            backend.run(self)
            later = pipeline[pipeline.index(backend) + 1 :]
            if later:
                spread = backend.spread(self)
                self.state.phase = later[0].phase.value
                later[0].follow(self, spread)
            else:
                self.state.phase = Phase.DONE.value
            self.save()

    def save_interrupted(self) -> None:
        """After Ctrl-C: a replayed back end's record holds only finished evaluations,
        so keep them all (CMA-ES's checkpoint is its last finished generation)."""
        backend = self.current()
        if backend is not None and backend.replayed:
            if getattr(self.state, backend.record_field) is not None:
                self.save()

    def status(self, interrupted: bool) -> str:
        """``interrupted``, ``budget``, ``failed`` (a back end gave up) or ``converged``."""
        reasons = self.state.stop_reason
        if interrupted:
            return "interrupted"
        found = [b.status(reasons) for b in self.settings.backends]
        if "budget" in reasons or "budget" in found:
            return "budget"
        if "failed" in found:
            return "failed"  # the best point found so far is still reported
        return "converged"

    def close(self, cancel: bool) -> None:
        for ev in (self.population_evaluator, self.serial_evaluator):
            if ev is not None:
                ev.close(cancel=cancel)
        if self.bar is not None:
            self.bar.close()


def optimize(
    problem: OptimalControlProblem,
    settings: OptimizerSettings | None = None,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    callback: Callable[[dict[str, Any]], None] | None = None,
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    threads: int | None = None,
) -> OptimizationResult:
    """Find the decision vector of maximal objective (the apex height) of ``problem``.

    ``workers`` processes on this machine (None or 1: this process, on ``threads``
    threads: None for one per core with the compiled engine, see
    :func:`~drake_jump.ocp.parallel.default_threads`), or ``scheduler``
    (a ``distributed.Client`` or a scheduler address such as ``tcp://host:8786``),
    evaluate CMA-ES's populations in chunks; the result does not depend on which. No
    more processes are started than the largest batch the back end evaluates at once
    (CMA-ES's population, IPOPT's 2n + 1 gradient points, NLopt's one), and the result's
    ``backend`` names how many were.
    ``checkpoint`` is written atomically after every generation; with ``resume`` the run
    continues from it (it must exist and belong to the same problem and settings; the
    budget may differ). Without ``resume`` an
    existing checkpoint is an error, so no run is overwritten. ``progress`` shows a tqdm
    bar on stderr; ``callback`` gets each history entry once it is checkpointed. A
    scheduler that does not answer within ``connect_timeout_s`` is an error before any
    work. Ctrl-C (KeyboardInterrupt) ends the run with status ``interrupted`` and the
    best result so far; the checkpoint keeps the last finished generation. So does a
    Dask cluster lost mid-run (its scheduler gone, or no worker left for
    ``connect_timeout_s``: :class:`~drake_jump.ocp.parallel.ClusterLost`), with
    ``stop_reason["cluster_lost"]`` saying what happened (the ClusterLost itself when
    nothing was evaluated). A checkpoint is locked for the run's life: a second run on
    it is a CheckpointError at once.
    """
    if checkpoint is None:
        return _optimize(
            problem, settings, workers, scheduler, None, resume, progress, callback,
            connect_timeout_s, threads,
        )  # fmt: skip
    with checkpoint_lock(checkpoint):  # one run per checkpoint
        return _optimize(
            problem, settings, workers, scheduler, checkpoint, resume, progress, callback,
            connect_timeout_s, threads,
        )  # fmt: skip


def _optimize(
    problem, settings, workers, scheduler, checkpoint, resume, progress, callback,
    connect_timeout_s, threads,
) -> OptimizationResult:  # fmt: skip
    settings = settings if settings is not None else OptimizerSettings()
    if not isinstance(problem, OptimalControlProblem):
        raise InputError(f"problem: expected an OptimalControlProblem, got {problem!r}")
    problem_description = problem.describe()
    settings_description = to_jsonable(settings.describe())
    key = fingerprint(problem_description, settings_description)
    path = Path(checkpoint) if checkpoint is not None else None
    loaded = None
    if path is not None:
        check_destination(path, resume)
        if resume:
            loaded = read_checkpoint(path)
            check_matches(path, loaded, problem_description, settings_description)
            init = stored_initial_state(path, loaded, problem.initial_state)
            problem = replace(problem, initial_state=init)
    elif resume:
        raise InputError("resume: needs a checkpoint file")

    spec = problem.spec()
    workers = 1 if workers is None else workers
    if workers > 1:  # no more processes than the largest batch a back end evaluates at once
        n = len(problem.variables.names)
        batch = max(b.batch(b.settings_of(settings), n) for b in settings.backends)
        workers = max(1, min(workers, batch))
    backend = ["in-process"]

    def factory() -> PopulationEvaluator:
        ev = PopulationEvaluator(
            spec,
            workers=workers,
            scheduler=scheduler,
            connect_timeout_s=connect_timeout_s,
            threads=threads,
        )
        backend[0] = ev.backend
        return ev

    run = _Run(problem, settings, factory, path, progress, callback)
    run.descriptions = (problem_description, settings_description, key)
    if loaded is not None:
        phases = [b.phase for b in settings.backends] + [Phase.DONE]
        if loaded.state.phase not in phases:
            raise CheckpointError(
                f"{path}: not a drake_jump optimisation checkpoint (its state's phase "
                f"{loaded.state.phase!r} is not one of {settings.method})"
            )
        run.state = loaded.state
        run.elapsed_before = float(run.state.wall_time_s)
    s = run.state
    first = run.current()
    if first is not None and first.uses_pool and scheduler is not None:
        run.pool()  # an unreachable scheduler fails before any work

    interrupted = False
    lost: ClusterLost | None = None
    try:
        if progress:
            run.bar = tqdm(
                total=settings.max_evaluations,
                initial=s.evaluations,
                unit="jump",
                desc=f"optimize {settings.method}",
                file=sys.stderr,
                dynamic_ncols=True,
                disable=None,
            )
        run.run()
    except (KeyboardInterrupt, ClusterLost) as err:
        # a lost Dask cluster ends the run as Ctrl-C does: the best so far, resumable
        interrupted = True
        lost = err if isinstance(err, ClusterLost) else None
        run.save_interrupted()
    finally:
        run.close(cancel=interrupted)
    if s.best_x is None:
        if lost is not None:
            raise lost
        if interrupted:
            raise KeyboardInterrupt
        raise InputError("no candidate was evaluated before the run stopped")
    best = np.array(s.best_x, float)
    return OptimizationResult(
        problem=problem,
        settings=settings,
        decision_vector_s=best,
        control=problem.control(best),
        apex_height_m=float(s.best_apex_m),
        evaluations=int(s.evaluations),
        generations=int(s.generations),
        wall_time_s=run.wall_time(),
        status=run.status(interrupted),
        stop_reason=to_jsonable(
            s.stop_reason if lost is None else {**s.stop_reason, "cluster_lost": str(lost)}
        ),
        history=to_jsonable(s.history),
        fingerprint=key,
        backend=backend[0],
        failed_evaluations=int(s.failed_evaluations),
        resumed=loaded is not None,
    )
