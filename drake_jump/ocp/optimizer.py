"""The optimiser: the decision vector of maximal objective, for a problem of any family.

:func:`optimize` reads a problem only through :class:`~drake_jump.ocp.problem.OptimalControlProblem`
(its variables' initial values, scales and bounds, its evaluation spec, its objective);
it never asks which stimulation family it runs. Back ends:

- ``cmaes`` (default): CMA-ES through pycma, an ask/tell loop whose population is
  evaluated in parallel (:mod:`drake_jump.ocp.parallel`), seeded, stopping when the
  objectives of recent generations agree within ``tolfun_m``, when the best has stalled,
  or when the budget is spent;
- ``nlopt``: Drake's MathematicalProgram solved by NloptSolver with a derivative-free
  algorithm (BOBYQA by default), serial;
- ``cmaes+nlopt``: CMA-ES, then NLopt polishing its result within a box of a few of
  CMA-ES's final standard deviations;
- ``ipopt``: Drake's MathematicalProgram solved by IpoptSolver (interior point,
  limited-memory quasi-Newton) with the gradient of the apex by finite differences on
  the problem's engine: central differences of a step of ``fd_step`` scales per
  variable (one-sided at a bound), each gradient's points evaluated in parallel.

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

import functools
import math
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import IpoptSolver, MathematicalProgram, NloptSolver, SolverOptions
from tqdm import tqdm

from drake_jump.control.base import Control
from drake_jump.ocp.checkpoint import (
    Checkpoint,
    CheckpointError,
    NloptPhase,
    Randn,
    RunState,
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
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.util.checks import MUSCLES, number
from drake_jump.util.errors import InputError
from drake_jump.util.files import to_jsonable

tqdm.monitor_interval = 0
"""No tqdm monitor thread, for every progress bar of the package (the optimiser's, a
study's, a sweep's): it outlives the bars, even disabled ones, and a study's report forks
only from a process without other threads; our bars refresh on every update."""

if TYPE_CHECKING:
    import cma

_CMA_NEEDS_NOT = ("scipy.stats", "matplotlib")
"""What pycma imports at once without needing it here: scipy.stats (for its surrogate
models) and matplotlib (for its plots), 0.6-0.7 s of a process's start (of 0.7 s for
pycma). pycma falls back on its own code when they are missing."""


def _cma():
    """pycma, imported on first use with :data:`_CMA_NEEDS_NOT` hidden unless already
    imported (they import normally afterwards, for pycma too)."""
    if "cma" in sys.modules:
        return sys.modules["cma"]
    hidden = [name for name in _CMA_NEEDS_NOT if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None  # an ImportError for pycma's optional imports
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pycma warns that it cannot plot
            import cma
    finally:
        for name in hidden:
            if name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]
    return cma


METHODS = ("cmaes", "nlopt", "cmaes+nlopt", "ipopt")
"""Optimiser back ends (module docstring)."""
DEFAULT_MAX_EVALUATIONS = 5000
"""Default budget of jumps per optimisation (the default CMA-ES run converges in 2100-3000)."""
DERIVATIVE_FREE_PREFIXES = ("LN_", "GN_")
"""NLopt algorithm families that use no gradient (local and global)."""
NLOPT_EXAMPLES = "LN_BOBYQA, LN_COBYLA, LN_SBPLX, LN_NELDERMEAD"
"""Derivative-free NLopt algorithms an error message suggests."""
FAILED_APEX_M = 0.0
"""m: the objective given to a candidate whose simulation failed (worse than any jump)."""

NLOPT_STATUS = {
    1: "success",
    2: "stopval reached",
    3: "ftol reached",
    4: "xtol reached",
    5: "max_eval reached",
    6: "max_time reached",
    -1: "failure",
    -2: "invalid arguments",
    -3: "out of memory",
    -4: "roundoff limited",
    -5: "forced stop",
}
"""NLopt's result codes (nlopt.h)."""
NLOPT_CONVERGED = ("success", "stopval reached", "ftol reached", "xtol reached")
NLOPT_BUDGET = ("max_eval reached", "max_time reached")

__all__ = [
    "CheckpointError",
    "CmaesSettings",
    "IpoptSettings",
    "NloptSettings",
    "OptimizationResult",
    "OptimizerSettings",
    "optimize",
]


# ----------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class CmaesSettings:
    """CMA-ES (pycma) settings."""

    popsize: int = 24
    """Candidates per generation (several times the number of workers). The default
    squat problem has two optima 0.11 mm apart; with 24 every one of 24 seeds found the
    higher one, with 12 or 16 about three seeds in four (benchmarks/bench_optimize.py)."""
    sigma0: float = 1.0
    """Initial step size in units of each variable's ``scale``."""
    tolfun_m: float = 1e-6
    """m: stop when the objectives of recent generations and of all of the current one
    agree within this (pycma's ``tolfun``)."""
    stall_tol_m: float = 1e-6
    """m: stop when the best objective so far has improved by less than this over the
    last ``stall_generations`` generations: the compiled jump's apex is smooth only to
    about 1e-6 m, so ``tolfun`` alone may wait for a population tighter than that noise."""
    stall_generations: int | None = None
    """Generations of the stall test; None: pycma's history length, 10 + ceil(30 n / popsize)."""
    stall_median_gap_m: float = 1e-5
    """m: the stall test also needs the current generation's median objective within
    this of the best, i.e. a population gathered at the optimum (not one still exploring
    after a lucky early candidate)."""

    def stall_window(self, n_variables: int) -> int:
        """Generations over which :attr:`stall_tol_m` is tested."""
        if self.stall_generations is not None:
            return self.stall_generations
        return 10 + math.ceil(30 * n_variables / self.popsize)

    def stalled(self, history: list[dict[str, Any]], n_variables: int) -> bool:
        """True when, over the CMA-ES entries of ``history``, the best objective has
        gained less than :attr:`stall_tol_m` over the window and the latest generation's
        median is within :attr:`stall_median_gap_m` of it."""
        window = self.stall_window(n_variables)
        entries = [h for h in history if h["phase"] == "cmaes"]
        if len(entries) <= window:
            return False
        best = entries[-1]["best_apex_m"]
        gathered = best - entries[-1]["generation_median_apex_m"] <= self.stall_median_gap_m
        return gathered and best - entries[-1 - window]["best_apex_m"] < self.stall_tol_m


@dataclass(frozen=True)
class NloptSettings:
    """Drake NloptSolver settings (derivative-free algorithms only)."""

    algorithm: str = "LN_BOBYQA"
    """An NLopt algorithm name without derivatives (LN_* or GN_*)."""
    xtol_abs_s: float = 1e-6
    """s: stop when a step changes every variable by less than this."""
    ftol_abs_m: float = 1e-9
    """m: stop when a step changes the objective by less than this."""
    polish_radius: float = 3.0
    """Half-width of the polishing box around the CMA-ES result, in CMA-ES's final
    standard deviations per variable (at least ``10 * xtol_abs_s``)."""
    evaluations_per_checkpoint: int = 12
    """NLopt evaluates serially: write a checkpoint and a history entry this often."""


@dataclass(frozen=True)
class IpoptSettings:
    """Drake IpoptSolver settings and the finite differences of its gradients."""

    fd_step: float = 0.01
    """Step of the finite differences, in units of each variable's ``scale`` (the
    default scales: 0.05 ms of a switch time, 0.001 of a level)."""
    tol: float = 1e-3
    """IPOPT's convergence tolerance (its ``tol``) on the scaled problem (the cost in mm,
    the variables in units of their scales): the finite differences are accurate to
    about 0.01 mm per scale (benchmarks/bench_free.py), so a tighter one only spends
    jumps on noise."""
    max_iterations: int = 200
    """IPOPT's ``max_iter``."""
    mu_init: float = 1e-6
    """IPOPT's initial barrier parameter: small, since a warm start lies on its bounds
    and the apex changes by only millimetres per unit of a level."""


@dataclass(frozen=True)
class OptimizerSettings:
    """Which back end, its settings, the seed and the budget."""

    method: str = "cmaes"
    """One of :data:`METHODS`."""
    seed: int = 0
    """Seed of CMA-ES's random generator (NLopt's local algorithms are deterministic)."""
    max_evaluations: int = DEFAULT_MAX_EVALUATIONS
    """Budget of jumps (>= 1; a CMA-ES run needs at least one generation)."""
    cmaes: CmaesSettings = field(default_factory=CmaesSettings)
    nlopt: NloptSettings = field(default_factory=NloptSettings)
    ipopt: IpoptSettings = field(default_factory=IpoptSettings)
    """Used by ``ipopt`` only (and only then part of :meth:`describe`, so the
    fingerprints of the other back ends' runs are those they always had)."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown optimizer {self.method!r}: use one of {', '.join(METHODS)}")
        _whole(self.seed, "seed", 0)
        if self.seed >= 2**32:
            raise InputError(f"seed: must be < 2**32, got {self.seed}")
        _whole(self.max_evaluations, "budget (max evaluations)", 1)
        c, n = self.cmaes, self.nlopt
        _whole(c.popsize, "popsize", 2)
        if not (number(c.sigma0, "sigma0") > 0):
            raise InputError(f"sigma0: must be > 0, got {c.sigma0}")
        for name in ("tolfun_m", "stall_tol_m", "stall_median_gap_m"):
            if not (number(getattr(c, name), name) >= 0):
                raise InputError(f"{name}: must be >= 0 m, got {getattr(c, name)}")
        if c.stall_generations is not None:
            _whole(c.stall_generations, "stall_generations", 1)
        if "cmaes" in self.method and self.max_evaluations < c.popsize:
            raise InputError(
                f"budget of {self.max_evaluations} evaluations is less than one CMA-ES "
                f"generation (popsize {c.popsize})"
            )
        if not isinstance(n.algorithm, str) or not n.algorithm.startswith(DERIVATIVE_FREE_PREFIXES):
            raise InputError(
                f"NLopt algorithm {n.algorithm!r}: use a derivative-free one (LN_* or GN_*, "
                f"e.g. {NLOPT_EXAMPLES})"
            )
        if not _nlopt_knows(n.algorithm):
            raise InputError(
                f"unknown NLopt algorithm {n.algorithm!r}: use a derivative-free one of "
                f"Drake's NLopt (LN_* or GN_*, e.g. {NLOPT_EXAMPLES})"
            )
        for name in ("xtol_abs_s", "ftol_abs_m", "polish_radius"):
            if not (number(getattr(n, name), name) >= 0):
                raise InputError(f"{name}: must be >= 0, got {getattr(n, name)}")
        _whole(n.evaluations_per_checkpoint, "evaluations_per_checkpoint", 1)
        ip = self.ipopt
        for name in ("fd_step", "tol", "mu_init"):
            if not (number(getattr(ip, name), name) > 0):
                raise InputError(f"{name}: must be > 0, got {getattr(ip, name)}")
        _whole(ip.max_iterations, "max_iterations", 1)

    def as_dict(self) -> dict[str, Any]:
        """The settings as a mapping (``ipopt`` only for the ``ipopt`` back end)."""
        out = asdict(self)
        if self.method != "ipopt":
            out.pop("ipopt")
        return out

    def describe(self) -> dict[str, Any]:
        """What makes two runs the same optimisation (everything but the budget)."""
        out = self.as_dict()
        out.pop("max_evaluations")
        return out


@functools.cache
def _nlopt_knows(algorithm: str) -> bool:
    """Whether Drake's NloptSolver has an algorithm of this name: a one-evaluation solve
    of a trivial problem (Drake names the unknown ones, and lists the rest, only there)."""
    prog = MathematicalProgram()
    u = prog.NewContinuousVariables(1, "u")
    prog.AddBoundingBoxConstraint(-1.0, 1.0, u)
    prog.AddCost(lambda v: v[0] * v[0], u)
    options = SolverOptions()
    options.SetOption(NloptSolver.id(), NloptSolver.AlgorithmName(), algorithm)
    options.SetOption(NloptSolver.id(), NloptSolver.MaxEvalName(), 1)
    try:
        NloptSolver().Solve(prog, np.array([0.5]), options)
    except RuntimeError as err:
        if str(err).startswith("Unknown NLopt algorithm"):
            return False
    return True


class _BudgetSpent(Exception):
    """Raised inside IPOPT's cost when the next evaluations would exceed the budget."""


def _whole(value: Any, where: str, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{where}: must be a whole number, got {value!r}")
    if value < minimum:
        raise InputError(f"{where}: must be >= {minimum}, got {value}")


def run_fingerprint(problem: OptimalControlProblem, settings: OptimizerSettings) -> str:
    """SHA-256 of the problem and the optimiser settings (not the budget or workers)."""
    return fingerprint(problem.describe(), to_jsonable(settings.describe()))


# ----------------------------------------------------------------------------- result


@dataclass
class OptimizationResult:
    """The outcome of :func:`optimize`."""

    problem: OptimalControlProblem
    settings: OptimizerSettings
    decision_vector_s: np.ndarray
    """The best candidate (s, in ``problem.variables.names`` order)."""
    control: Control
    """The best candidate's control (``problem.control(decision_vector_s)``): the jump
    the optimiser found, as it was simulated."""
    apex_height_m: float
    """m: the best objective on the optimiser's engine: the apex of the best jump, less
    the problem's penalties (none for a jump that took off within the depth limit)."""
    evaluations: int
    """Jumps evaluated (including those of earlier sessions of a resumed run)."""
    generations: int
    """CMA-ES generations (NLopt: checkpoint blocks)."""
    wall_time_s: float
    """s, over all sessions of the run."""
    status: str
    """``converged``, ``budget``, ``interrupted`` or ``failed`` (NLopt gave up)."""
    stop_reason: dict[str, Any]
    history: list[dict[str, Any]]
    """One entry per generation / NLopt block: evaluations, wall_time_s, best_apex_m, ..."""
    fingerprint: str
    backend: str
    failed_evaluations: int = 0
    resumed: bool = False

    @property
    def switch_times_s(self) -> np.ndarray:
        """s: the switch times the best candidate is simulated with, in its family's
        layout (:meth:`DecisionVariables.simulated_switch_times`: six switch times
        SOL..HAM of a squat jump, twelve off then on times of a countermovement)."""
        return self.problem.variables.simulated_switch_times(self.decision_vector_s)

    @property
    def relative_switch_times_s(self) -> np.ndarray:
        """When each MTC's STIM starts its rise to maximal (s, (6,)), relative to the
        first one to do so."""
        on = np.asarray(self.control.switch_on_times, float)
        return on - on.min()

    @property
    def switch_order(self) -> tuple[str, ...]:
        """MTC names in the order their STIM starts its rise (ties keep SOL..HAM order)."""
        order = np.argsort(self.control.switch_on_times, kind="stable")
        return tuple(MUSCLES[i] for i in order)

    def describe(self) -> dict[str, Any]:
        """The optimiser's side of the result file (JSON-ready)."""
        p = self.problem
        return to_jsonable(
            {
                "method": self.settings.method,
                "status": self.status,
                "stop_reason": self.stop_reason,
                "engine": p.engine,
                "engine_apex_height_m": self.apex_height_m,
                "minimum_cm_height_m": p.minimum_cm_height_m,
                "control": self.control.to_dict(),
                "switch_times_relative_to_first_s": dict(
                    zip(MUSCLES, self.relative_switch_times_s, strict=True)
                ),
                "switch_order": list(self.switch_order),
                "decision_vector_s": dict(
                    zip(p.variables.names, self.decision_vector_s, strict=True)
                ),
                "evaluations": self.evaluations,
                "generations": self.generations,
                "failed_evaluations": self.failed_evaluations,
                "wall_time_s": self.wall_time_s,
                "settings": self.settings.as_dict(),
                "variables": p.variables.to_dict(),
                "backend": self.backend,
                "resumed": self.resumed,
                "fingerprint": self.fingerprint,
                "history": self.history,
            }
        )


# ----------------------------------------------------------------------------- the run


class _Run:
    """One optimisation: its :class:`RunState` (what a checkpoint stores) and the loops."""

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
            phase=settings.method if settings.method in ("nlopt", "ipopt") else "cmaes",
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

    def save(self) -> None:
        if self.checkpoint is None:
            return
        self.state.wall_time_s = self.wall_time()
        problem, settings, key = self.descriptions
        write_checkpoint(self.checkpoint, Checkpoint(key, problem, settings, self.state))

    def score(self, outcome: JumpOutcome) -> float:
        """The problem's objective of an outcome (m; NaN for a failed simulation)."""
        return self.problem.objective(outcome)

    @staticmethod
    def cost(apex: float) -> float:
        """What the optimisers minimise: -objective (m); a failed simulation counts as
        FAILED_APEX_M."""
        return -apex if math.isfinite(apex) else -FAILED_APEX_M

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

    def stalled(self) -> bool:
        return self.settings.cmaes.stalled(self.state.history, len(self.variables.names))

    # -- CMA-ES
    def new_es(self) -> cma.CMAEvolutionStrategy:
        c = self.settings.cmaes
        v = self.variables
        options = {
            "popsize": c.popsize,
            "bounds": [v.lower.tolist(), v.upper.tolist()],
            "CMA_stds": v.scale.tolist(),
            "tolfun": c.tolfun_m,
            "seed": math.nan,  # pycma must not seed numpy's global generator
            "randn": Randn(self.settings.seed),
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        return _cma().CMAEvolutionStrategy(v.initial.tolist(), c.sigma0, options)

    def run_cmaes(self) -> None:
        s = self.state
        if self.population_evaluator is None:
            self.population_evaluator = self.make_population_evaluator()
        if s.es is None:
            s.es = self.new_es()
            # the start is evaluated first: a warm start (a neighbouring optimum, the
            # optimum of a smaller family) is then a lower bound of the result
            x0 = self.variables.initial
            self.note(x0, self.score(self.population_evaluator(x0[np.newaxis])[0]))
        es = s.es
        c = self.settings.cmaes
        while True:
            stop = dict(es.stop())
            if stop:
                s.stop_reason = {"cmaes": to_jsonable(stop)}
                break
            if self.stalled():
                s.stop_reason = {
                    "stalled": {
                        "improvement_below_m": c.stall_tol_m,
                        "generations": c.stall_window(len(self.variables.names)),
                        "median_within_m": c.stall_median_gap_m,
                    }
                }
                break
            if s.evaluations + c.popsize > self.settings.max_evaluations:
                s.stop_reason = {"budget": self.settings.max_evaluations}
                break
            candidates = es.ask()
            outcomes = self.population_evaluator(np.array(candidates))
            apexes = [self.score(o) for o in outcomes]
            for x, apex in zip(candidates, apexes, strict=True):
                self.note(x, apex)
            es.tell(candidates, [self.cost(a) for a in apexes])
            finite = [a for a in apexes if math.isfinite(a)]
            self.record_history(
                {
                    "generation_best_apex_m": max(finite) if finite else math.nan,
                    "generation_median_apex_m": float(np.median(finite)) if finite else math.nan,
                    "sigma": float(es.sigma),
                }
            )
            self.save()
            self.notify()
        if self.settings.method == "cmaes+nlopt":
            self.start_polish(es)
        else:
            s.phase = "done"
        self.save()

    def start_polish(self, es: cma.CMAEvolutionStrategy) -> None:
        """Set up the NLopt phase around the CMA-ES result."""
        s, v, n = self.state, self.variables, self.settings.nlopt
        center = np.asarray(s.best_x, float)
        half = np.maximum(n.polish_radius * np.asarray(es.stds, float), 10.0 * n.xtol_abs_s)
        lower = np.maximum(center - half, v.lower)
        upper = np.minimum(center + half, v.upper)
        s.phase = "nlopt"
        s.nlopt = self.nlopt_phase(center, lower, upper)

    def nlopt_phase(self, start, lower, upper) -> NloptPhase:
        s = self.state
        return NloptPhase(
            start=np.asarray(start, float),
            lower=np.asarray(lower, float),
            upper=np.asarray(upper, float),
            max_eval=self.settings.max_evaluations - s.evaluations,
            evaluations_before=s.evaluations,
            failed_before=s.failed_evaluations,
        )

    # -- NLopt through Drake's MathematicalProgram
    def run_nlopt(self) -> None:
        s, v, n = self.state, self.variables, self.settings.nlopt
        if s.nlopt is None:
            s.nlopt = self.nlopt_phase(v.initial, v.lower, v.upper)
        ns = s.nlopt
        dim = len(v.names)
        if ns.max_eval < 2 * dim + 1:  # BOBYQA's initial model needs 2n+1 points
            s.stop_reason["nlopt"] = f"skipped: {ns.max_eval} evaluations left"
            s.phase = "done"
            self.save()
            return
        if self.serial_evaluator is None:
            # NLopt is serial: a pool already started (and warm) serves it one jump at a
            # time; otherwise this process evaluates (the same results either way)
            self.serial_evaluator = self.population_evaluator or PopulationEvaluator(
                self.problem.spec(), threads=1
            )
        # resume: the deterministic algorithm is replayed; recorded points are not re-simulated
        s.evaluations = ns.evaluations_before
        s.failed_evaluations = ns.failed_before
        recorded = len(ns.cache)
        history_until = s.history[-1]["evaluations"] if s.history else 0
        scale = v.scale
        cache = ns.cache
        raised: list[BaseException] = []

        def cost(u):
            if raised:  # NLopt swallows exceptions: stop at once and re-raise after Solve
                raise raised[0]
            is_autodiff = u.dtype == object
            values = ExtractValue(u).ravel() if is_autodiff else np.asarray(u, float)
            x = values * scale
            key = x.tobytes()
            try:
                if key not in cache:
                    cache[key] = self.score(self.serial_evaluator(x[np.newaxis])[0])
                apex = cache[key]
                self.note(x, apex)
                done = s.evaluations - ns.evaluations_before
                if done % n.evaluations_per_checkpoint == 0 and s.evaluations > history_until:
                    self.record_history({"generation_best_apex_m": s.best_apex_m})
                    if len(cache) > recorded:
                        self.save()
                    self.notify()
            except BaseException as err:
                raised.append(err)
                raise
            f = self.cost(apex)
            if is_autodiff:
                return AutoDiffXd(f, np.zeros(u[0].derivatives().size))
            return f

        prog = MathematicalProgram()
        u = prog.NewContinuousVariables(dim, "u")
        prog.AddBoundingBoxConstraint(ns.lower / scale, ns.upper / scale, u)
        prog.AddCost(cost, u, description="negative apex height (m)")
        options = SolverOptions()
        sid = NloptSolver.id()
        options.SetOption(sid, NloptSolver.AlgorithmName(), n.algorithm)
        options.SetOption(sid, NloptSolver.MaxEvalName(), int(ns.max_eval))
        options.SetOption(
            sid, NloptSolver.XAbsoluteToleranceName(), float(n.xtol_abs_s / scale.max())
        )
        options.SetOption(sid, NloptSolver.XRelativeToleranceName(), 0.0)
        options.SetOption(sid, NloptSolver.FAbsoluteToleranceName(), float(n.ftol_abs_m))
        result = NloptSolver().Solve(prog, ns.start / scale, options)
        if raised:
            raise raised[0]
        code = int(result.get_solver_details().status)
        s.stop_reason["nlopt"] = NLOPT_STATUS.get(code, f"status {code}")
        last_entry = s.history[-1]["evaluations"] if s.history else None
        if last_entry != s.evaluations:
            self.record_history({"generation_best_apex_m": s.best_apex_m})
        s.phase = "done"
        self.save()

    # -- IPOPT through Drake's MathematicalProgram, with finite-difference gradients
    def run_ipopt(self) -> None:
        s, v, ip = self.state, self.variables, self.settings.ipopt
        if s.nlopt is None:
            s.nlopt = self.nlopt_phase(v.initial, v.lower, v.upper)
        record = s.nlopt
        if self.population_evaluator is None:
            self.population_evaluator = self.make_population_evaluator()
        # resume: IPOPT is deterministic and replayed; recorded points are not re-simulated
        s.evaluations = record.evaluations_before
        s.failed_evaluations = record.failed_before
        recorded = len(record.cache)
        history_until = s.history[-1]["evaluations"] if s.history else 0
        cache, counted = record.cache, set()
        scale = v.scale
        lower, upper = record.lower, record.upper
        steps = ip.fd_step * scale
        budget = self.settings.max_evaluations

        def objectives(points: list[np.ndarray]) -> list[float]:
            """The objective of each point; new ones evaluated together (in parallel)."""
            keys = [p.tobytes() for p in points]
            new = {k: p for k, p in zip(keys, points, strict=True) if k not in cache}
            fresh = {k for k in keys if k not in counted}
            if s.evaluations + len(fresh) > budget:
                raise _BudgetSpent
            if new:
                outcomes = self.population_evaluator(np.array(list(new.values())))
                for k, outcome in zip(new, outcomes, strict=True):
                    cache[k] = self.score(outcome)
            for k, p in zip(keys, points, strict=True):
                if k not in counted:
                    counted.add(k)
                    self.note(p, cache[k])
            return [cache[k] for k in keys]

        def checkpoint() -> None:
            if s.evaluations > history_until:
                self.record_history({"generation_best_apex_m": s.best_apex_m})
                if len(cache) > recorded:
                    self.save()
                self.notify()

        def cost(u):
            is_autodiff = u.dtype == object
            values = ExtractValue(u).ravel() if is_autodiff else np.asarray(u, float)
            x = np.clip(values * scale, lower, upper)
            if not is_autodiff:
                return self.cost(objectives([x])[0])
            points, plan = [x], []
            for i in range(x.size):
                e = np.zeros(x.size)
                e[i] = steps[i]
                forward = bool(x[i] + steps[i] <= upper[i])
                backward = bool(x[i] - steps[i] >= lower[i])
                kinds = ("+" if forward else "") + ("-" if backward else "")
                plan.append(kinds)
                points += [x + e] * forward + [x - e] * backward
            f = objectives(points)
            checkpoint()
            grad, j = np.zeros(x.size), 1
            for i, kinds in enumerate(plan):
                if kinds == "+-":
                    grad[i] = (f[j] - f[j + 1]) / (2 * steps[i])
                elif kinds == "+":
                    grad[i] = (f[j] - f[0]) / steps[i]
                elif kinds == "-":
                    grad[i] = (f[0] - f[j]) / steps[i]
                j += len(kinds)
            # the cost is -objective, of the scaled variable u = x / scale
            return AutoDiffXd(self.cost(f[0]), (-grad * scale) @ ExtractGradient(u))

        prog = MathematicalProgram()
        u = prog.NewContinuousVariables(len(v.names), "u")
        prog.AddBoundingBoxConstraint(lower / scale, upper / scale, u)
        prog.AddCost(cost, u, description="negative apex height (m)")
        options = SolverOptions()
        sid = IpoptSolver.id()
        for name, value in (
            ("print_level", 0),
            ("tol", float(ip.tol)),
            ("max_iter", int(ip.max_iterations)),
            ("hessian_approximation", "limited-memory"),
            ("acceptable_tol", float(10 * ip.tol)),
            ("acceptable_iter", 5),
            # start at the warm start itself (a bang-bang optimum lies on its bounds)
            ("bound_push", 1e-10),
            ("bound_frac", 1e-10),
            # the apex's gradients are mm per unit: a small barrier, the cost in mm
            ("mu_init", float(ip.mu_init)),
            ("obj_scaling_factor", 1000.0),
        ):
            options.SetOption(sid, name, value)
        try:
            result = IpoptSolver().Solve(prog, record.start / scale, options)
            s.stop_reason["ipopt"] = result.get_solution_result().name
        except _BudgetSpent:
            s.stop_reason["budget"] = budget
        last_entry = s.history[-1]["evaluations"] if s.history else None
        if last_entry != s.evaluations:
            self.record_history({"generation_best_apex_m": s.best_apex_m})
        s.phase = "done"
        self.save()

    def status(self, interrupted: bool) -> str:
        """``interrupted``, ``budget``, ``failed`` (NLopt gave up) or ``converged``."""
        reasons = self.state.stop_reason
        nlopt_reason = reasons.get("nlopt")
        if interrupted:
            return "interrupted"
        if "budget" in reasons or nlopt_reason in NLOPT_BUDGET:
            return "budget"
        ipopt_reason = reasons.get("ipopt")
        if ipopt_reason == "kIterationLimit":
            return "budget"
        if ipopt_reason is not None and ipopt_reason != "kSolutionFound":
            return "failed"  # IPOPT gave up; the best point found so far is still reported
        if (
            nlopt_reason is not None
            and nlopt_reason not in NLOPT_CONVERGED
            and not str(nlopt_reason).startswith("skipped")
        ):
            return "failed"  # NLopt gave up; the best point found so far is still reported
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
        batch = {"nlopt": 1, "ipopt": 2 * n + 1}.get(settings.method, settings.cmaes.popsize)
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
        run.state = loaded.state
        run.elapsed_before = float(run.state.wall_time_s)
    s = run.state
    if s.phase == "cmaes" and scheduler is not None:
        run.population_evaluator = factory()  # an unreachable scheduler fails before any work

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
        if s.phase == "cmaes":
            run.run_cmaes()
        if s.phase == "nlopt":
            run.run_nlopt()
        if s.phase == "ipopt":
            run.run_ipopt()
    except (KeyboardInterrupt, ClusterLost) as err:
        # a lost Dask cluster ends the run as Ctrl-C does: the best so far, resumable
        interrupted = True
        lost = err if isinstance(err, ClusterLost) else None
        if s.phase in ("nlopt", "ipopt") and s.nlopt is not None:
            run.save()  # the NLopt record holds only finished evaluations: keep them all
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
