"""Evaluating a population of candidates in parallel: in-process, on a process pool on
one machine, or on a Dask cluster.

pydrake Diagrams, contexts and simulators do not pickle (docs/speed.md section 5), so
only plain data crosses a process boundary: an :class:`EvaluationSpec` (the parameter set as the
plain mapping of :meth:`ModelParameters.to_dict`, the initial state, the engine and its
options, the decision variables, a frozen dataclass of numbers) and lists of decision
vectors. Each worker process rebuilds the model and its evaluator from the spec once,
in the module-level cache of this (importable) module, and keeps it for every later
chunk; it turns each decision vector into its control itself
(:meth:`~drake_jump.control.base.DecisionVariables.control`), whatever the family.

In this process the compiled engine evaluates a population on threads, one per usable
core by default (:func:`default_threads`): its numba functions release the GIL, so
threads run jumps in parallel with no process to start and nothing to pickle (each
thread keeps its own evaluator). The Diagram's Python systems hold the GIL: it runs on
one thread.

One task carries a *chunk* of the population (about popsize / workers candidates),
not one candidate: a task costs milliseconds of overhead, comparable to a compiled
jump. Threads in this process share the population instead: each takes the next
candidate when it has finished one, so that a stiff jump (up to a hundred times as long
as most) does not keep the other threads waiting. The processes are driven through
:meth:`concurrent.futures.Executor.map`: a
:class:`~concurrent.futures.ProcessPoolExecutor` on one machine, and
``distributed.Client.get_executor()`` (also a ``concurrent.futures.Executor``) on a
Dask cluster, so the optimiser's loop is the same for both.

>>> spec = problem.spec()
>>> with PopulationEvaluator(spec, workers=2) as evaluate:
...     outcomes = evaluate(population)          # (n, number of variables)
"""

from __future__ import annotations

import asyncio
import ctypes
import hashlib
import json
import logging
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Sequence
from concurrent.futures import CancelledError, Executor, ProcessPoolExecutor, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from queue import Empty, SimpleQueue
from typing import Any

import numpy as np

from drake_jump.control.base import DecisionVariables
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import parameters_from_dict
from drake_jump.ocp.engines import make_evaluator
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.sim.model import Model
from drake_jump.util.errors import DrakeJumpError, InputError

DEFAULT_CONNECT_TIMEOUT_S = 5.0
"""s: how long to wait for a Dask scheduler (and for its first worker) before giving up;
also how long a running evaluation waits for a cluster that has lost all its workers."""
DASK_POLL_S = 0.5
"""s: while a population runs on a Dask cluster, how often the scheduler is asked whether
it still has workers (a task whose only worker died waits for another one for ever)."""

STATE_KEYS = ("posture_phi", "stim0", "lce_rel0", "gamma0")
"""The fields of an :class:`InitialState` that define a start."""

FAILED = JumpOutcome(math.nan, math.inf, False, math.inf)
"""The outcome of a candidate whose simulation failed (the objective decides its worth)."""


THREADED_ENGINES = ("compiled",)
"""Engines whose evaluations release the GIL (numba ``nogil``), so threads run them in parallel."""


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def default_threads(engine: str) -> int:
    """Threads of an in-process population evaluation: one per usable core for an engine
    that releases the GIL, else one."""
    return usable_cores() if engine in THREADED_ENGINES else 1


class SchedulerError(InputError):
    """A Dask scheduler cannot be reached, or has no workers."""


class ClusterLost(SchedulerError):
    """A Dask cluster stopped serving a running evaluation: the connection to its
    scheduler was lost, or it had no workers for the connect timeout (one line)."""


@dataclass(frozen=True)
class EvaluationSpec:
    """Everything a worker needs to rebuild the evaluator: plain, picklable data only."""

    parameters: dict[str, Any]
    """The parameter set in the YAML schema (:meth:`ModelParameters.to_dict`)."""
    parameter_source: str
    """File the set came from (relative skeleton paths resolve against it)."""
    manipulations: tuple[str, ...]
    """Names of the manipulations already applied to ``parameters`` (provenance only)."""
    initial_state: dict[str, Any]
    """:meth:`InitialState.to_dict` of the start."""
    engine: str
    """Evaluator engine (:data:`drake_jump.ocp.engines.ENGINES`)."""
    variables: DecisionVariables
    """The decision variables: a worker maps each candidate to its control with them."""
    minimum_cm_height_m: float | None = None
    """m: the problem's limit of the CM height (the outcomes then carry the lowest CM
    height on every engine); None: no limit."""
    engine_options: dict[str, Any] = field(default_factory=dict)
    """Keyword options of the engine's evaluator (tolerances, ``max_time``)."""

    @classmethod
    def create(
        cls,
        model: Model,
        initial_state: InitialState,
        variables: DecisionVariables,
        engine: str,
        minimum_cm_height_m: float | None = None,
        engine_options: dict[str, Any] | None = None,
    ) -> EvaluationSpec:
        return cls(
            parameters=model.parameters.to_dict(),
            parameter_source=model.parameters.source,
            manipulations=tuple(model.manipulations),
            initial_state=initial_state.to_dict(),
            engine=engine,
            variables=variables,
            minimum_cm_height_m=minimum_cm_height_m,
            engine_options=dict(engine_options or {}),
        )

    @property
    def size(self) -> int:
        """Numbers per candidate (the number of decision variables)."""
        return len(self.variables.variables)

    @property
    def key(self) -> str:
        """A digest of the spec: the worker cache's key."""
        fields = [
            self.parameters,
            self.parameter_source,
            list(self.manipulations),
            self.initial_state,
            self.engine,
            self.engine_options,
            f"{type(self.variables).__module__}.{type(self.variables).__qualname__}",
            self.variables.to_dict(),
            repr(self.minimum_cm_height_m),
        ]
        text = json.dumps(fields, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()


# ----------------------------------------------------------------------------- worker side

_CACHE = threading.local()
"""Per process and thread (a Diagram's context serves one simulation at a time, and a
Dask worker may run several tasks at once): ``evaluators``, spec key -> (evaluator,
initial state), built on first use and kept."""


def _evaluator_for(spec: EvaluationSpec) -> tuple[Any, InitialState]:
    if not hasattr(_CACHE, "evaluators"):
        _CACHE.evaluators = {}
    evaluators: dict[str, tuple[Any, InitialState]] = _CACHE.evaluators
    key = spec.key
    if key not in evaluators:
        params = parameters_from_dict(spec.parameters, source=spec.parameter_source)
        model = Model(params, spec.manipulations)
        init = InitialState.from_mapping({k: spec.initial_state[k] for k in STATE_KEYS})
        evaluator = make_evaluator(
            model,
            spec.engine,
            track_lowest_cm=spec.minimum_cm_height_m is not None,
            **spec.engine_options,
        )
        evaluators[key] = (evaluator, init)
    return evaluators[key]


def evaluate_chunk(
    spec: EvaluationSpec, candidates: Sequence[Sequence[float]]
) -> list[tuple[float, float, bool, float, float]]:
    """Jump outcomes (apex height m, take-off time s, took off, lowest CM height m,
    largest PE force N) of a
    chunk of candidates, each a decision vector of ``spec.variables``.

    A candidate whose simulation fails (a DrakeJumpError, or a RuntimeError from Drake)
    comes back as :data:`FAILED`; the caller decides what it is worth. Ctrl-C inside a
    compiled jump is a KeyboardInterrupt, whatever numba made of it (:func:`interrupted_by`).
    """
    evaluator, init = _evaluator_for(spec)
    return [_outcome(evaluator, init, spec.variables, x) for x in candidates]


def _outcome(
    evaluator: Any, init: InitialState, variables: DecisionVariables, x: Sequence[float]
) -> tuple[float, float, bool, float, float]:
    """One candidate's outcome tuple (see :func:`evaluate_chunk`)."""
    try:
        o = evaluator(variables.control(np.asarray(x, float)), init)
        return (
            float(o.apex_height_m),
            float(o.takeoff_time_s),
            bool(o.took_off),
            float(o.lowest_cm_height_m),
            float(o.peak_pe_force_N),
        )
    except (DrakeJumpError, RuntimeError):
        f = FAILED
        return (
            f.apex_height_m,
            f.takeoff_time_s,
            f.took_off,
            f.lowest_cm_height_m,
            f.peak_pe_force_N,
        )
    except SystemError as err:
        if interrupted_by(err):
            raise KeyboardInterrupt from err
        raise


def _evaluate_pulled(spec: EvaluationSpec, candidates: list, todo: SimpleQueue, out: list) -> None:
    """On one of several threads: the outcomes of the candidates whose indices it takes
    from ``todo`` (until it is empty), into ``out`` at those indices."""
    evaluator, init = _evaluator_for(spec)
    while True:
        try:
            i = todo.get_nowait()
        except Empty:
            return
        out[i] = _outcome(evaluator, init, spec.variables, candidates[i])


def interrupted_by(err: BaseException) -> bool:
    """True when ``err`` stands for a KeyboardInterrupt: numba reports Ctrl-C met inside
    a compiled call (while it runs Python code of its own) as ``SystemError:
    CPUDispatcher(...) returned a result with an exception set``, the KeyboardInterrupt
    its cause or context."""
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal a Linux process gets when its parent dies."""
WATCHDOG_INTERVAL_S = 0.5
"""s: how often a worker without a parent-death signal checks that its parent lives."""


def die_with_parent(parent_pid: int) -> None:
    """Process-pool initializer: end this worker when the process ``parent_pid`` that
    started it dies, even by SIGKILL (no idle workers left behind). On Linux the kernel
    sends SIGKILL (prctl PR_SET_PDEATHSIG); elsewhere a daemon thread watches the parent's pid."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (AttributeError, OSError):  # not Linux
        armed = False
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)
    if armed:
        return

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(WATCHDOG_INTERVAL_S)
        os._exit(1)

    threading.Thread(target=watch, name="parent watchdog", daemon=True).start()


def _init_worker(spec: EvaluationSpec, parent_pid: int) -> None:
    """Process-pool initializer: die with the parent, leave Ctrl-C and SIGTERM to it,
    build the evaluator now."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(
        signal.SIGTERM, signal.SIG_IGN
    )  # a batch job's SIGTERM to all: the parent decides
    _evaluator_for(spec)


# ----------------------------------------------------------------------------- driver side


def _probe_scheduler(address: str, timeout_s: float) -> None:
    """That a Dask scheduler answers at ``address`` within ``timeout_s``, else a
    SchedulerError: distributed's own connect waits for the peer's handshake without a
    limit (a listener that never answers hangs it) and reads any bytes as frame lengths.
    The probe runs on an event loop of its own, in a thread, bounded as a whole."""
    from distributed.comm import connect

    async def identity() -> Any:
        comm = await connect(address, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    answer: list[Any] = []

    def run() -> None:
        try:
            answer.append(asyncio.run(asyncio.wait_for(identity(), timeout_s)))
        except BaseException as err:  # any failure means "not a scheduler we can use"
            answer.append(err)

    thread = threading.Thread(target=run, name="dask probe", daemon=True)
    thread.start()
    thread.join(timeout_s + 1.0)
    got = answer[0] if answer else TimeoutError()
    where = f"the Dask scheduler at {address!r}"
    if isinstance(got, (TimeoutError, asyncio.TimeoutError)):
        raise SchedulerError(f"cannot reach {where} within {timeout_s:g} s (no answer)")
    if isinstance(got, BaseException) and not isinstance(got, (OSError, ValueError)):
        raise SchedulerError(
            f"{address!r} does not answer as a Dask scheduler ({type(got).__name__})"
        )
    if isinstance(got, BaseException):
        first = str(got).splitlines()[0] if str(got) else type(got).__name__
        raise SchedulerError(f"cannot reach {where} within {timeout_s:g} s ({first})")
    if not isinstance(got, dict) or got.get("type") != "Scheduler":
        kind = got.get("type") if isinstance(got, dict) else None
        raise SchedulerError(
            f"{address!r} is not a Dask scheduler"
            + (f" (it is a Dask {kind})" if isinstance(kind, str) else "")
        )


def connect_dask(address: str, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S):
    """A ``distributed.Client`` of the scheduler at ``address``, else SchedulerError."""
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - dask[distributed] is a dependency
        raise SchedulerError("a scheduler address needs dask[distributed] installed") from None
    if (
        isinstance(timeout_s, bool)
        or not isinstance(timeout_s, (int, float))
        or not (0 < timeout_s < math.inf)
    ):
        raise InputError(f"connect timeout: must be a number of seconds > 0, got {timeout_s!r}")
    _probe_scheduler(address, timeout_s)
    try:
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SchedulerError(
            f"cannot reach the Dask scheduler at {address!r} within {timeout_s:g} s ({first})"
        ) from None
    return client


def require_workers(client, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> int:
    """Total worker threads of a Dask client, waiting up to ``timeout_s`` for a first
    worker, else a one-line SchedulerError (a study or sweep on a scheduler without
    workers would wait for one for ever)."""
    return _dask_threads(client, timeout_s)


def _dask_threads(client, timeout_s: float) -> int:
    """Total worker threads of a Dask client, waiting up to ``timeout_s`` for a first worker."""
    if not client.nthreads():
        try:
            client.wait_for_workers(1, timeout=timeout_s)
        except (OSError, TimeoutError) as err:
            raise SchedulerError(
                f"the Dask scheduler {client.scheduler.address} has no workers ({err})"
            ) from None
    return max(1, sum(client.nthreads().values()))


def dask_results(client, futures: Sequence[Any], timeout_s: float) -> list[Any]:
    """The results of Dask ``futures``, in order, waiting as long as they run, but a
    :class:`ClusterLost` once the connection to the scheduler is lost (a killed scheduler
    cancels the futures), or once the scheduler has had no workers for ``timeout_s`` (a
    task whose only worker was killed waits for another one for ever), or when its
    workers kept dying while running a task. Every wait is bounded: the scheduler is
    asked every :data:`DASK_POLL_S` seconds, each question at most ``timeout_s``, and a
    finished task's result is fetched within ``timeout_s``. A task's own error is raised
    as it is.

    Waiting for a task to finish and fetching its result are two steps: a result's
    fetch that began near the end of a short wait and were cut by it would read as a
    timeout of a finished task."""
    from distributed import KilledWorker

    address = getattr(client.scheduler, "address", None) or "?"
    where = f"the Dask scheduler {address}"
    no_workers_since: float | None = None
    results = []
    for future in futures:
        finished = threading.Event()  # set by the client's thread as the task ends
        future.add_done_callback(lambda _, finished=finished: finished.set())
        try:
            while not finished.wait(DASK_POLL_S):
                if client.status not in ("running", "connecting"):
                    raise ClusterLost(f"lost the connection to {where}")
                try:
                    threads = sum(client.nthreads(callback_timeout=timeout_s).values())
                except (OSError, TimeoutError):
                    raise ClusterLost(f"{where} does not answer within {timeout_s:g} s") from None
                now = time.monotonic()
                if threads:
                    no_workers_since = None
                elif no_workers_since is None:
                    no_workers_since = now
                elif now - no_workers_since >= timeout_s:
                    raise ClusterLost(f"{where} has had no workers for {timeout_s:g} s")
            failed = future.status == "error"
            if not failed:
                results.append(future.result(timeout=timeout_s))
        except CancelledError:  # distributed's FutureCancelledError: the scheduler is gone
            raise ClusterLost(f"lost the connection to {where}") from None
        except (OSError, TimeoutError) as err:  # the comm closed under a result's transfer
            raise ClusterLost(f"lost the connection to {where} ({type(err).__name__})") from None
        if failed:  # the task's own error, raised here without a fetch
            try:
                future.result()
            except KilledWorker as err:
                raise ClusterLost(f"workers of {where} died while running a task ({err})") from None
    return results


@contextmanager
def _quiet_distributed():
    """No log records of distributed's loggers inside (its client logs a traceback when
    closing cancels its attempts to reconnect to a lost scheduler: the error has been
    said in one line already)."""
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
    loggers = [logging.getLogger(n) for n in ["distributed", *names]]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


class PopulationEvaluator:
    """Evaluates populations of decision vectors, in chunks, on one of three back ends.

    - ``workers=1`` and no scheduler/executor: in this process, on ``threads`` threads
      (None: :func:`default_threads` of the engine; 1: this thread only);
    - ``workers=N``: a ProcessPoolExecutor of N spawned processes, each building its
      evaluator once in its initializer;
    - ``scheduler``: a ``distributed.Client`` or the address of a Dask scheduler
      (``tcp://host:8786``); its ``get_executor()`` runs the chunks;
    - ``executor``: any other ``concurrent.futures.Executor`` (with ``n_chunks``).

    Results do not depend on the back end: every path runs :func:`evaluate_chunk`.
    """

    def __init__(
        self,
        spec: EvaluationSpec,
        workers: int = 1,
        scheduler: Any = None,
        executor: Executor | None = None,
        n_chunks: int | None = None,
        connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
        threads: int | None = None,
    ) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"workers: must be a whole number >= 1, got {workers!r}")
        if scheduler is not None and workers != 1:
            raise InputError("give either a number of workers or a Dask scheduler, not both")
        if threads is not None and (
            isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
        ):
            raise InputError(f"threads: must be a whole number >= 1, got {threads!r}")
        in_process = executor is None and scheduler is None and workers == 1
        if threads is not None and threads > 1 and not in_process:
            raise InputError("threads: only for an evaluation in this process (workers 1)")
        if threads is None:
            threads = default_threads(spec.engine) if in_process else 1
        self.spec = spec
        self._own_client = None
        self._client = None
        self._timeout_s = connect_timeout_s
        self._own_executor: Executor | None = None
        self._threads = False
        self.backend = "in-process"
        if executor is not None:
            self.executor: Executor | None = executor
            self.n_chunks = n_chunks or 1
            self.backend = type(executor).__name__
        elif scheduler is not None:
            client = scheduler
            if isinstance(scheduler, str):
                client = self._own_client = connect_dask(scheduler, connect_timeout_s)
            try:
                self.n_chunks = n_chunks or _dask_threads(client, connect_timeout_s)
            except BaseException:
                self.close()
                raise
            self.executor = client.get_executor()
            self._client = client
            self.backend = f"dask {client.scheduler.address}"
        elif workers > 1:
            self.executor = self._own_executor = ProcessPoolExecutor(
                max_workers=workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
                initargs=(spec, os.getpid()),
            )
            self.n_chunks = n_chunks or workers
            self.backend = f"process pool ({workers} workers)"
        elif threads > 1:
            self.executor = self._own_executor = ThreadPoolExecutor(
                max_workers=threads, thread_name_prefix="drake_jump evaluation"
            )
            self.n_chunks = n_chunks or threads
            self.backend = f"in-process ({threads} threads)"
            self._threads = True
        else:
            self.executor = None
            self.n_chunks = 1
        self.workers = self.n_chunks

    def __call__(self, candidates: np.ndarray) -> list[JumpOutcome]:
        """Outcomes of a population, (n, number of variables) decision vectors (a single
        vector is a population of one), in the population's order."""
        population = np.atleast_2d(np.asarray(candidates, float))
        size = self.spec.size
        if population.ndim != 2 or population.shape[1] != size:
            raise InputError(
                f"population: expected (n, {size}) decision vectors, got {population.shape}"
            )
        rows = population.tolist()
        if self.executor is None or len(rows) == 0:
            raw = evaluate_chunk(self.spec, rows)
        elif self._threads:
            # each thread takes the next candidate when it is done with one: a stiff jump
            # takes up to a hundred times as long as most, and a fixed share per thread
            # would keep the others waiting for the thread that drew it
            todo: SimpleQueue = SimpleQueue()
            for i in range(len(rows)):
                todo.put(i)
            raw = [None] * len(rows)
            tasks = [
                self.executor.submit(_evaluate_pulled, self.spec, rows, todo, raw)
                for _ in range(min(self.n_chunks, len(rows)))
            ]
            try:
                for task in tasks:
                    task.result()
            except BaseException:  # Ctrl-C, a failure: the threads take nothing more
                while True:
                    try:
                        todo.get_nowait()
                    except Empty:
                        break
                raise
        else:
            n = min(self.n_chunks, len(rows))
            bounds = np.linspace(0, len(rows), n + 1).round().astype(int)
            chunks = [rows[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
            if self._client is not None:  # bounded waits on a cluster that may fail
                futures = [
                    self._client.submit(evaluate_chunk, self.spec, chunk, pure=False)
                    for chunk in chunks
                ]
                parts = dask_results(self._client, futures, self._timeout_s)
            else:
                parts = self.executor.map(evaluate_chunk, [self.spec] * n, chunks)
            raw = [o for part in parts for o in part]
        return [JumpOutcome(*o) for o in raw]

    def close(self, cancel: bool = False) -> None:
        """Shut down what this object started (a process pool, a Dask client)."""
        if self._own_executor is not None:
            self._own_executor.shutdown(wait=not cancel, cancel_futures=cancel)
            self._own_executor = None
        if self._own_client is not None:
            with _quiet_distributed():  # a lost scheduler's reconnection, logged as it is cancelled
                self._own_client.close(timeout=self._timeout_s)  # bounded: it may be gone
            self._own_client = None

    def __enter__(self) -> PopulationEvaluator:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)
