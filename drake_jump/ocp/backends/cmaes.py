"""CMA-ES through pycma: an ask/tell loop whose population is evaluated in parallel
(:mod:`drake_jump.ocp.parallel`), seeded, stopping when the objectives of recent
generations agree within ``tolfun_m``, when the best has stalled, or when the budget is
spent.

Its checkpoint record is pycma's CMAEvolutionStrategy itself, pickled with its private
random generator (:class:`Randn`); its stop reasons are ``cmaes`` (pycma's own),
``stalled`` and ``budget``.
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from drake_jump.ocp.backends.base import Backend, RunContext, cost, whole
from drake_jump.ocp.state import Phase
from drake_jump.util.checks import number
from drake_jump.util.errors import InputError
from drake_jump.util.files import to_jsonable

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


class Randn:
    """CMA-ES's normal sampler on a private, picklable generator (not numpy's global)."""

    def __init__(self, seed: int) -> None:
        self.generator = np.random.RandomState(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.generator.standard_normal(shape)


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

    def __post_init__(self) -> None:
        whole(self.popsize, "popsize", 2)
        if not (number(self.sigma0, "sigma0") > 0):
            raise InputError(f"sigma0: must be > 0, got {self.sigma0}")
        for name in ("tolfun_m", "stall_tol_m", "stall_median_gap_m"):
            if not (number(getattr(self, name), name) >= 0):
                raise InputError(f"{name}: must be >= 0 m, got {getattr(self, name)}")
        if self.stall_generations is not None:
            whole(self.stall_generations, "stall_generations", 1)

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
        entries = [h for h in history if h["phase"] == Phase.CMAES]
        if len(entries) <= window:
            return False
        best = entries[-1]["best_apex_m"]
        gathered = best - entries[-1]["generation_median_apex_m"] <= self.stall_median_gap_m
        return gathered and best - entries[-1 - window]["best_apex_m"] < self.stall_tol_m


class CmaesBackend(Backend):
    """CMA-ES (module docstring)."""

    phase = Phase.CMAES
    settings_field = "cmaes"
    settings_type = CmaesSettings
    record_field = "es"

    def check_budget(self, settings: CmaesSettings, max_evaluations: int) -> None:
        if max_evaluations < settings.popsize:
            raise InputError(
                f"budget of {max_evaluations} evaluations is less than one CMA-ES "
                f"generation (popsize {settings.popsize})"
            )

    def batch(self, settings: CmaesSettings, n_variables: int) -> int:
        return settings.popsize

    def new_es(self, run: RunContext) -> cma.CMAEvolutionStrategy:
        c = run.settings.cmaes
        v = run.problem.variables
        options = {
            "popsize": c.popsize,
            "bounds": [v.lower.tolist(), v.upper.tolist()],
            "CMA_stds": v.scale.tolist(),
            "tolfun": c.tolfun_m,
            "seed": math.nan,  # pycma must not seed numpy's global generator
            "randn": Randn(run.settings.seed),
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        return _cma().CMAEvolutionStrategy(v.initial.tolist(), c.sigma0, options)

    def run(self, run: RunContext) -> None:
        s = run.state
        evaluate = run.pool()
        if s.es is None:
            s.es = self.new_es(run)
            # the start is evaluated first: a warm start (a neighbouring optimum, the
            # optimum of a smaller family) is then a lower bound of the result
            x0 = run.problem.variables.initial
            run.note(x0, run.score(evaluate(x0[np.newaxis])[0]))
        es = s.es
        c = run.settings.cmaes
        n_variables = len(run.problem.variables.names)
        budget = run.settings.max_evaluations
        while True:
            stop = dict(es.stop())
            if stop:
                s.stop_reason = {"cmaes": to_jsonable(stop)}
                break
            if c.stalled(s.history, n_variables):
                s.stop_reason = {
                    "stalled": {
                        "improvement_below_m": c.stall_tol_m,
                        "generations": c.stall_window(n_variables),
                        "median_within_m": c.stall_median_gap_m,
                    }
                }
                break
            if s.evaluations + c.popsize > budget:
                s.stop_reason = {"budget": budget}
                break
            candidates = es.ask()
            outcomes = evaluate(np.array(candidates))
            apexes = [run.score(o) for o in outcomes]
            for x, apex in zip(candidates, apexes, strict=True):
                run.note(x, apex)
            es.tell(candidates, [cost(a) for a in apexes])
            finite = [a for a in apexes if math.isfinite(a)]
            run.record_history(
                {
                    "generation_best_apex_m": max(finite) if finite else math.nan,
                    "generation_median_apex_m": float(np.median(finite)) if finite else math.nan,
                    "sigma": float(es.sigma),
                }
            )
            run.save()
            run.notify()

    def spread(self, run: RunContext) -> np.ndarray:
        """CMA-ES's final standard deviations per variable."""
        return np.asarray(run.state.es.stds, float)

    def status(self, stop_reason: dict[str, Any]) -> str | None:
        return None  # its own stops and a stall are convergence; "budget" is the run's


BACKEND = CmaesBackend()
