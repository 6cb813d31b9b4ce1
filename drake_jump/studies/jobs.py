"""One job pipeline: a typed optimisation task and where tasks run.

A study and a sweep are two planners over this module: each turns its file into
:class:`OptimisationTask` objects and hands them to :func:`run_jobs`, which runs them in
this process, on a pool of processes, or on a Dask cluster (:func:`executor` inside
:func:`dask_client`), and passes each result on as it arrives, so that nothing finished
is lost when a later task fails or Ctrl-C stops the run.

A task is plain data (a parameter mapping, manipulation strings, decision variables and
optimiser settings): it pickles for a process or a Dask worker and rebuilds its model
there (:meth:`OptimisationTask.model`).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Hashable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from drake_jump.control.base import DecisionVariables
from drake_jump.model.params import parameters_from_dict
from drake_jump.ocp.engines import make_evaluator
from drake_jump.ocp.optimizer import OptimizerSettings, optimize
from drake_jump.ocp.parallel import (
    DEFAULT_CONNECT_TIMEOUT_S,
    connect_dask,
    die_with_parent,
    require_workers,
)
from drake_jump.ocp.problem import DEFAULT as DEFAULT_LIMIT
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.sim.model import Model
from drake_jump.util.errors import DrakeJumpError


def default_workers() -> int:
    """Processes of a study or sweep when none are given: every core."""
    return os.cpu_count() or 1


@dataclass(frozen=True)
class OptimisationTask:
    """One optimisation of a control, from plain data."""

    parameters: Mapping[str, Any]
    """The model's parameter set (the YAML schema's mapping)."""
    parameter_source: str | None
    manipulations: tuple[str, ...]
    variables: DecisionVariables
    settings: OptimizerSettings
    posture: str | tuple[float, ...] | None = None
    """The start posture (None: the family's)."""
    minimum_cm_height: Any = DEFAULT_LIMIT
    """Of :meth:`OptimalControlProblem.create`."""
    workers: int = 1
    """Processes of the population (:func:`~drake_jump.ocp.optimizer.optimize`)."""
    threads: int | None = None
    """Threads of the population (None: the optimiser's default)."""

    def model(self) -> Model:
        return Model(
            parameters_from_dict(self.parameters, source=self.parameter_source),
            manipulations=self.manipulations,
        )


def optimise(task: OptimisationTask, model: Model | None = None) -> dict[str, Any]:
    """Run ``task`` (in a worker process or in this one; ``model``: the task's, when it
    is already built): the optimum's control mapping, apex, jumps, seconds, status and
    the optimiser's description of the run."""
    problem = OptimalControlProblem.create(
        model if model is not None else task.model(),
        task.variables,
        posture=task.posture,
        minimum_cm_height=task.minimum_cm_height,
    )
    result = optimize(problem, task.settings, workers=task.workers, threads=task.threads)
    return {
        "control": result.control.to_dict(),
        "apex_height_m": result.apex_height_m,
        "evaluations": result.evaluations,
        "wall_time_s": result.wall_time_s,
        "status": result.status,
        "describe": result.describe(),
    }


def safe_optimise(task: OptimisationTask) -> dict[str, Any]:
    """:func:`optimise`, with a model or input error as ``{"error": message}``."""
    try:
        return optimise(task)
    except DrakeJumpError as err:
        return {"error": str(err)}


def warm_up(task: OptimisationTask, model: Model | None = None) -> None:
    """Compile the fast path of ``task``'s model here, before workers start: numba's
    on-disk cache then serves them, instead of every worker compiling the same code at
    the same time. Errors are left to the task itself to report."""
    try:
        model = model if model is not None else task.model()
        evaluator = make_evaluator(model, "compiled")
        variables = task.variables
        init = model.initial_state(posture=task.posture, control=variables.family)
        evaluator(variables.control(variables.initial), init)
    except (DrakeJumpError, ImportError):
        pass


@contextmanager
def dask_client(
    scheduler: Any, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S
) -> Iterator[Any]:
    """The Dask client of ``scheduler`` (an address: connected here, given up after
    ``connect_timeout_s``, and closed at the end; a client: used as it is; None: None),
    with at least one worker (an unreachable scheduler or one without workers is one
    line, not a hang)."""
    client = connect_dask(scheduler, connect_timeout_s) if isinstance(scheduler, str) else scheduler
    try:
        if client is not None:
            require_workers(client)
        yield client
    finally:
        if isinstance(scheduler, str) and client is not None:
            client.close()


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """End the processes of ``pool`` now (its shutdown would wait for their running
    optimisations, and so would the interpreter's exit)."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            process.terminate()
        except (OSError, ValueError, AttributeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)


@contextmanager
def executor(workers: int, client: Any, n_tasks: int) -> Iterator[Executor | None]:
    """Where ``n_tasks`` tasks run: on the Dask ``client``, on a pool of up to
    ``workers`` processes (several tasks and workers), or None: in this process. A
    pool's processes end with this process and are stopped on an error or Ctrl-C
    (SIGTERM reaches this process only)."""
    if client is not None:
        yield client.get_executor()
        return
    if workers <= 1 or n_tasks <= 1:
        yield None
        return
    pool = ProcessPoolExecutor(
        max_workers=min(workers, n_tasks),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(),),
    )
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        raise
    finally:
        pool.shutdown(cancel_futures=True)


def _interrupted(result: Any) -> bool:
    """An optimisation stopped by Ctrl-C: not a finished task."""
    return isinstance(result, Mapping) and result.get("status") == "interrupted"


def run_jobs[K: Hashable, T](
    where: Executor | None,
    function: Callable[[T], dict[str, Any]],
    tasks: Mapping[K, T],
    on_result: Callable[[K, dict[str, Any]], None],
) -> dict[K, dict[str, Any]]:
    """Run ``function`` on each of ``tasks`` (key -> task) on ``where`` (None: here, in
    order), passing each result to ``on_result`` as it arrives; the results by key.
    A result whose status is ``interrupted`` raises KeyboardInterrupt, and a task that
    raises (a lost cluster, a worker's crash) raises its error, each after every
    finished result has been passed on."""
    results: dict[K, dict[str, Any]] = {}
    if where is None:
        for key, task in tasks.items():
            result = function(task)
            if _interrupted(result):
                raise KeyboardInterrupt
            results[key] = result
            on_result(key, result)
        return results
    futures = {where.submit(function, task): key for key, task in tasks.items()}
    pending = set(futures)
    try:
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            failure: BaseException | None = None
            for future in finished:  # pass on every finished result before raising
                key = futures[future]
                try:
                    result = future.result()
                except BaseException as err:
                    failure = failure or err
                    continue
                if _interrupted(result):
                    failure = failure or KeyboardInterrupt()
                    continue
                results[key] = result
                on_result(key, result)
            if failure is not None:
                raise failure
    except BaseException:
        for future in pending:
            future.cancel()
        raise
    return results


__all__ = [
    "OptimisationTask",
    "dask_client",
    "default_workers",
    "executor",
    "optimise",
    "run_jobs",
    "safe_optimise",
    "stop_pool",
    "warm_up",
]
