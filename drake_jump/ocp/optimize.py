"""Optimal control of the squat jump: the switch times that maximise the apex height.

The problem (MODEL.md section 4): each MTC's STIM switches once, from its equilibrium
level STIM0 to maximal; the criterion is the apex height of the CM. The start is a
static equilibrium, so shifting all six switch times by the same amount shifts the
whole jump in time and leaves the apex unchanged: one MTC, the *reference*, is fixed
at its initial switch time and the other five are the decision variables, and each
candidate is simulated with its first switch at t = 0 (so that the small drift of the
equilibrium during a pause cannot make the optimum depend on the reference time).
Each variable keeps its initial value, scale and bounds together
(:class:`SwitchTimeVariable`), and every back end reads them from there:

- ``cmaes`` (default): CMA-ES through pycma, an ask/tell loop whose population is
  evaluated in parallel (:mod:`drake_jump.ocp.parallel`), seeded, stopping when the apex
  heights of recent generations agree within ``tolfun_m``, when the best has stalled,
  or when the budget is spent;
- ``nlopt``: Drake's MathematicalProgram solved by NloptSolver with a derivative-free
  algorithm (BOBYQA by default), serial;
- ``cmaes+nlopt``: CMA-ES, then NLopt polishing its result within a box of a few of
  CMA-ES's final standard deviations.

Long runs write a checkpoint atomically after every generation (every
``evaluations_per_checkpoint`` evaluations for NLopt); :func:`optimize` with
``resume=True`` continues from it and reaches the same result as an uninterrupted run
(CMA-ES's state and its own random generator are pickled; NLopt, being deterministic,
is replayed from its recorded evaluations). Ctrl-C stops cleanly with the best result.

>>> model = load_model("revised")
>>> problem = SwitchTimeProblem.create(model)
>>> result = optimize(problem, OptimizerSettings(seed=1), workers=2)
>>> result.switch_times_s, result.apex_height_m
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import pickle
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.cli.common import PUBLISHED_RUN_A_SWITCH_TIMES, to_jsonable
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp.parallel import (
    DEFAULT_CONNECT_TIMEOUT_S,
    STATE_KEYS,
    EvaluationSpec,
    PopulationEvaluator,
)
from drake_jump.sim.simulation import Model, check_ramp_rate, simulate
from drake_jump.util.errors import InputError

METHODS = ("cmaes", "nlopt", "cmaes+nlopt")
"""Optimiser back ends (module docstring)."""
DEFAULT_ENGINE = "compiled"
"""Preferred evaluator engine; ``diagram`` is used while :mod:`drake_jump.fast.compiled` is absent."""
DEFAULT_REFERENCE_MUSCLE = "HAM"
"""The MTC whose switch time is fixed: the first to switch in the published run A."""
DEFAULT_LOWER_S = 0.0
"""s: default lower bound of every free switch time (a switch before t = 0 is meaningless)."""
DEFAULT_UPPER_S = 0.5
"""s: default upper bound: 0.41 s after the reference switch, longer than a whole push-off
(about 0.26 s from the first switch), so no sensible switch is excluded."""
DEFAULT_SCALE_S = 0.02
"""s: default scale of each switch time: CMA-ES's initial standard deviation (with
``sigma0 = 1``), and the unit of NLopt's scaled variables."""
DEFAULT_MAX_EVALUATIONS = 5000
"""Default budget of jumps per optimisation (the default CMA-ES run converges in 2100-3000)."""
DERIVATIVE_FREE_PREFIXES = ("LN_", "GN_")
"""NLopt algorithm families that use no gradient (local and global)."""
FAILED_APEX_M = 0.0
"""m: the apex given to a candidate whose simulation failed (worse than any jump)."""
CHECKPOINT_FORMAT = "drake_jump optimisation checkpoint"
CHECKPOINT_VERSION = 1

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


class CheckpointError(InputError):
    """A checkpoint file is missing, corrupt, or belongs to another problem."""


# ----------------------------------------------------------------------------- variables


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(f"{where}: {value!r} is not a number")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{where}: must be finite, got {v}")
    return v


@dataclass(frozen=True)
class SwitchTimeVariable:
    """One decision variable: the switch time of one MTC (s), with what every back end needs."""

    muscle: str
    """MTC name (SOL..HAM)."""
    initial_s: float
    """s: the starting value (CMA-ES's mean, NLopt's initial guess)."""
    scale_s: float
    """s, > 0: the typical size of a change (CMA-ES's initial standard deviation with
    sigma0 = 1; the unit of NLopt's scaled variable)."""
    lower_s: float
    """s, >= 0: lower bound."""
    upper_s: float
    """s, > lower_s: upper bound."""

    def __post_init__(self) -> None:
        if self.muscle not in MUSCLE_NAMES:
            raise InputError(
                f"unknown muscle {self.muscle!r}: use one of {', '.join(MUSCLE_NAMES)}"
            )
        m = self.muscle
        lo = _number(self.lower_s, f"lower bound of {m}")
        hi = _number(self.upper_s, f"upper bound of {m}")
        x0 = _number(self.initial_s, f"initial switch time of {m}")
        scale = _number(self.scale_s, f"scale of {m}")
        if lo < 0:
            raise InputError(f"lower bound of {m}: switch times must be >= 0 s, got {lo:g}")
        if lo > hi:
            raise InputError(f"bounds of {m} are inverted: lower {lo:g} s > upper {hi:g} s")
        if lo == hi:
            raise InputError(f"bounds of {m} are empty: lower = upper = {lo:g} s")
        if not lo <= x0 <= hi:
            raise InputError(
                f"initial switch time of {m} ({x0:g} s) lies outside its bounds [{lo:g}, {hi:g}] s"
            )
        if scale <= 0:
            raise InputError(f"scale of {m}: must be > 0 s, got {scale:g}")


class VariableVectors:
    """The arrays every back end reads from a set of decision variables: initial value,
    scale and bounds (s), one entry per variable of ``decision_variables``."""

    @property
    def decision_variables(self) -> tuple:
        raise NotImplementedError

    @property
    def initial(self) -> np.ndarray:
        return np.array([v.initial_s for v in self.decision_variables])

    @property
    def scale(self) -> np.ndarray:
        return np.array([v.scale_s for v in self.decision_variables])

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower_s for v in self.decision_variables])

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper_s for v in self.decision_variables])


@dataclass(frozen=True)
class SwitchTimeVariables(VariableVectors):
    """The decision variables of the switch-time problem.

    ``reference_muscle`` is fixed at ``reference_time_s``; ``free`` holds the other five
    MTCs in SOL..HAM order. A decision vector ``x`` is the five free switch times (s).
    """

    reference_muscle: str
    reference_time_s: float
    """s, >= 0: the fixed switch time of the reference MTC."""
    free: tuple[SwitchTimeVariable, ...]
    first_switch_at_zero: bool = True
    """Simulate every candidate with its first switch at t = 0 (all six shifted by the
    same amount). The equilibrium start is static only to the residue of the posture's
    four-decimal angles: a pause of 0.1 s before the first switch lowers the apex by
    about 0.06 mm, so without the shift the optimum would depend on the reference time.
    False simulates the switch times as they are (for a start that is not static)."""

    def __post_init__(self) -> None:
        if self.reference_muscle not in MUSCLE_NAMES:
            raise InputError(
                f"reference muscle {self.reference_muscle!r}: use one of {', '.join(MUSCLE_NAMES)}"
            )
        where = f"switch time of the reference {self.reference_muscle}"
        if _number(self.reference_time_s, where) < 0:
            raise InputError(f"{where}: must be >= 0 s, got {self.reference_time_s}")
        expected = tuple(m for m in MUSCLE_NAMES if m != self.reference_muscle)
        if tuple(v.muscle for v in self.free) != expected:
            raise InputError(f"free variables: expected {expected} in this order")

    @classmethod
    def create(
        cls,
        initial_switch_times: Sequence[float] | Mapping[str, float] = PUBLISHED_RUN_A_SWITCH_TIMES,
        reference_muscle: str = DEFAULT_REFERENCE_MUSCLE,
        lower_s: float = DEFAULT_LOWER_S,
        upper_s: float = DEFAULT_UPPER_S,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        scale_s: float | Mapping[str, float] = DEFAULT_SCALE_S,
        first_switch_at_zero: bool = True,
    ) -> SwitchTimeVariables:
        """Variables from six initial switch times (SOL..HAM, s, or a mapping by muscle);
        the reference MTC is fixed at its initial time. ``lower_s``/``upper_s`` bound every
        free switch time, ``bounds`` overrides them per muscle (``{"GAS": (0.05, 0.3)}``)."""
        if reference_muscle not in MUSCLE_NAMES:
            raise InputError(
                f"reference muscle {reference_muscle!r}: use one of {', '.join(MUSCLE_NAMES)}"
            )
        initial = _by_muscle(initial_switch_times, "initial switch times")
        scales = (
            _by_muscle(scale_s, "scales")
            if isinstance(scale_s, Mapping)
            else dict.fromkeys(MUSCLE_NAMES, scale_s)
        )
        bounds = dict(bounds or {})
        for name in bounds:
            if name not in MUSCLE_NAMES:
                raise InputError(f"bounds: unknown muscle {name!r}")
        if reference_muscle in bounds:
            raise InputError(f"bounds: {reference_muscle} is the fixed reference muscle")
        free = []
        for name in MUSCLE_NAMES:
            if name == reference_muscle:
                continue
            lo, hi = bounds.get(name, (lower_s, upper_s))
            free.append(SwitchTimeVariable(name, initial[name], scales[name], lo, hi))
        return cls(
            reference_muscle, initial[reference_muscle], tuple(free), bool(first_switch_at_zero)
        )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.muscle for v in self.free)

    @property
    def decision_variables(self) -> tuple[SwitchTimeVariable, ...]:
        return self.free

    def switch_times(self, x: Sequence[float]) -> np.ndarray:
        """All six switch times (SOL..HAM, s) from a decision vector ``x`` (5, s)."""
        values = dict(zip(self.names, np.asarray(x, float), strict=True))
        values[self.reference_muscle] = self.reference_time_s
        return np.array([values[m] for m in MUSCLE_NAMES])

    def simulated_switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The six switch times (s) a candidate ``x`` is simulated with: :meth:`switch_times`,
        shifted so the first is at t = 0 when :attr:`first_switch_at_zero`."""
        ts = self.switch_times(x)
        return ts - ts.min() if self.first_switch_at_zero else ts

    def decision_vector(self, switch_times: Sequence[float]) -> np.ndarray:
        """The five free switch times (s) of six switch times (SOL..HAM)."""
        ts = dict(zip(MUSCLE_NAMES, np.asarray(switch_times, float), strict=True))
        return np.array([ts[m] for m in self.names])

    def to_dict(self) -> dict[str, Any]:
        return {
            "reference_muscle": self.reference_muscle,
            "reference_time_s": self.reference_time_s,
            "first_switch_at_zero": self.first_switch_at_zero,
            "free": {
                v.muscle: {
                    "initial_s": v.initial_s,
                    "scale_s": v.scale_s,
                    "lower_s": v.lower_s,
                    "upper_s": v.upper_s,
                }
                for v in self.free
            },
        }


def _by_muscle(values: Any, what: str) -> dict[str, float]:
    if isinstance(values, Mapping):
        unknown = [k for k in values if k not in MUSCLE_NAMES]
        if unknown:
            raise InputError(f"{what}: unknown muscle {unknown[0]!r}")
        missing = [m for m in MUSCLE_NAMES if m not in values]
        if missing:
            raise InputError(f"{what}: missing {', '.join(missing)}")
        return {m: _number(values[m], f"{what} ({m})") for m in MUSCLE_NAMES}
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise InputError(f"{what}: expected 6 numbers (SOL..HAM), got {values!r}")
    if len(values) != len(MUSCLE_NAMES):
        raise InputError(f"{what}: expected 6 values (SOL..HAM), got {len(values)}")
    return {m: _number(v, f"{what} ({m})") for m, v in zip(MUSCLE_NAMES, values, strict=True)}


# ----------------------------------------------------------------------------- problem


def resolve_engine(engine: str | None = None) -> str:
    """The evaluator engine to use: ``engine``, or for None the compiled engine when
    :mod:`drake_jump.fast.compiled` imports, else the Diagram."""
    if engine is None:
        try:
            import drake_jump.fast.compiled  # noqa: F401
        except ImportError:
            return "diagram"
        return DEFAULT_ENGINE
    if engine not in ("compiled", "diagram"):
        raise InputError(f"unknown engine {engine!r}: use compiled or diagram")
    if engine == "compiled":
        try:
            import drake_jump.fast.compiled  # noqa: F401
        except ImportError as err:
            raise InputError(f"engine compiled is not available ({err})") from None
    return engine


@dataclass(frozen=True)
class SwitchTimeProblem:
    """Maximise the apex height of a model over the switch times (MODEL.md section 4)."""

    model: Model
    initial_state: InitialState
    ramp_rate: float
    """1/s; ``inf``: bang-bang."""
    variables: SwitchTimeVariables
    engine: str
    """Evaluator engine used by the optimiser (the optimal jump is re-simulated on the Diagram)."""

    @classmethod
    def create(
        cls,
        model: Model,
        initial_state: InitialState | Mapping | None = None,
        posture: str | Sequence[float] | None = None,
        ramp_rate: float = math.inf,
        variables: SwitchTimeVariables | None = None,
        engine: str | None = None,
    ) -> SwitchTimeProblem:
        """The problem from ``initial_state`` or, when None, the equilibrium of ``posture``."""
        if initial_state is None:
            init = model.equilibrium(posture)
        elif isinstance(initial_state, InitialState):
            init = initial_state
        else:
            init = InitialState.from_mapping(dict(initial_state))
        return cls(
            model=model,
            initial_state=init,
            ramp_rate=check_ramp_rate(ramp_rate),
            variables=variables if variables is not None else SwitchTimeVariables.create(),
            engine=resolve_engine(engine),
        )

    def spec(self) -> EvaluationSpec:
        """What a worker needs to evaluate candidates (plain data)."""
        return EvaluationSpec.create(self.model, self.initial_state, self.ramp_rate, self.engine)

    def describe(self) -> dict[str, Any]:
        """A JSON-ready description: what makes two problems the same."""
        init = self.initial_state.to_dict()
        if init.pop("source", None) == "equilibrium":
            # an equilibrium is named by what defines it (parameters and posture): its
            # solved values differ in the 8th digit with the BLAS threads of the process
            init = {"equilibrium_of_posture_phi": init["posture_phi"]}
        return to_jsonable(
            {
                "parameters": self.model.parameters.to_dict(),
                "manipulations": list(self.model.manipulations),
                "initial_state": init,
                "ramp_rate_per_s": self.ramp_rate,
                "variables": self.variables.to_dict(),
                "engine": self.engine,
            }
        )


# ----------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class CmaesSettings:
    """CMA-ES (pycma) settings."""

    popsize: int = 24
    """Candidates per generation (several times the number of workers). The default
    problem has two optima 0.11 mm apart; with 24 every one of 24 seeds found the higher
    one, with 12 or 16 about three seeds in four (benchmarks/bench_optimize.py)."""
    sigma0: float = 1.0
    """Initial step size in units of each variable's ``scale_s``."""
    tolfun_m: float = 1e-6
    """m: stop when the apex heights of recent generations and of all of the current one
    agree within this (pycma's ``tolfun``)."""
    stall_tol_m: float = 1e-6
    """m: stop when the best apex so far has improved by less than this over the last
    ``stall_generations`` generations: the compiled jump's apex is smooth only to about
    1e-6 m, so ``tolfun`` alone may wait for a population tighter than that noise."""
    stall_generations: int | None = None
    """Generations of the stall test; None: pycma's history length, 10 + ceil(30 n / popsize)."""
    stall_median_gap_m: float = 1e-5
    """m: the stall test also needs the current generation's median apex within this of
    the best, i.e. a population gathered at the optimum (not one still exploring after a
    lucky early candidate)."""

    def stall_window(self, n_variables: int) -> int:
        """Generations over which :attr:`stall_tol_m` is tested."""
        if self.stall_generations is not None:
            return self.stall_generations
        return 10 + math.ceil(30 * n_variables / self.popsize)


@dataclass(frozen=True)
class NloptSettings:
    """Drake NloptSolver settings (derivative-free algorithms only)."""

    algorithm: str = "LN_BOBYQA"
    """An NLopt algorithm name without derivatives (LN_* or GN_*)."""
    xtol_abs_s: float = 1e-6
    """s: stop when a step changes every switch time by less than this."""
    ftol_abs_m: float = 1e-9
    """m: stop when a step changes the apex by less than this."""
    polish_radius: float = 3.0
    """Half-width of the polishing box around the CMA-ES result, in CMA-ES's final
    standard deviations per switch time (at least ``10 * xtol_abs_s``)."""
    evaluations_per_checkpoint: int = 12
    """NLopt evaluates serially: write a checkpoint and a history entry this often."""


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

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown optimizer {self.method!r}: use one of {', '.join(METHODS)}")
        _whole(self.seed, "seed", 0)
        if self.seed >= 2**32:
            raise InputError(f"seed: must be < 2**32, got {self.seed}")
        _whole(self.max_evaluations, "budget (max evaluations)", 1)
        c, n = self.cmaes, self.nlopt
        _whole(c.popsize, "popsize", 2)
        if not (_number(c.sigma0, "sigma0") > 0):
            raise InputError(f"sigma0: must be > 0, got {c.sigma0}")
        for name in ("tolfun_m", "stall_tol_m", "stall_median_gap_m"):
            if not (_number(getattr(c, name), name) >= 0):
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
                "e.g. LN_BOBYQA, LN_COBYLA, LN_SBPLX, LN_NELDERMEAD)"
            )
        for name in ("xtol_abs_s", "ftol_abs_m", "polish_radius"):
            if not (_number(getattr(n, name), name) >= 0):
                raise InputError(f"{name}: must be >= 0, got {getattr(n, name)}")
        _whole(n.evaluations_per_checkpoint, "evaluations_per_checkpoint", 1)

    def describe(self) -> dict[str, Any]:
        """What makes two runs the same optimisation (everything but the budget)."""
        out = asdict(self)
        out.pop("max_evaluations")
        return out


def _whole(value: Any, where: str, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{where}: must be a whole number, got {value!r}")
    if value < minimum:
        raise InputError(f"{where}: must be >= {minimum}, got {value}")


def fingerprint(problem: SwitchTimeProblem, settings: OptimizerSettings) -> str:
    """SHA-256 of the problem and the optimiser settings (not the budget or workers)."""
    text = json.dumps(
        {"problem": problem.describe(), "settings": to_jsonable(settings.describe())},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()


# ----------------------------------------------------------------------------- checkpoints


class _Randn:
    """CMA-ES's normal sampler on a private, picklable generator (not numpy's global)."""

    def __init__(self, seed: int) -> None:
        self.generator = np.random.RandomState(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.generator.standard_normal(shape)


_CHECKPOINT_MODULES = ("cma", "numpy")
_CHECKPOINT_NAMES = {(__name__, "_Randn")}


class _CheckpointUnpickler(pickle.Unpickler):
    """Unpickles only what a checkpoint holds (pycma, numpy, this module's sampler)."""

    def find_class(self, module: str, name: str):
        root = module.split(".")[0]
        if root in _CHECKPOINT_MODULES or (module, name) in _CHECKPOINT_NAMES:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in a checkpoint")


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a synced temporary file and a rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # like the result files (mkstemp makes 0600)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The contents of a checkpoint file (a mapping), else CheckpointError."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint does not exist")
    try:
        data = _CheckpointUnpickler(io.BytesIO(path.read_bytes())).load()
    except Exception as err:  # any unpickling failure means "not a usable checkpoint"
        raise CheckpointError(
            f"{path}: not a readable drake_jump optimisation checkpoint ({type(err).__name__})"
        ) from None
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a drake_jump optimisation checkpoint")
    if data.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {data.get('version')!r}, expected {CHECKPOINT_VERSION}"
        )
    return data


def _check_checkpoint_matches(path: Path, data: dict, problem: dict, settings: dict, key: str):
    if data.get("fingerprint") == key:
        return
    differs = [k for k, v in problem.items() if data.get("problem", {}).get(k) != v]
    stored = data.get("settings", {})
    differs += [f"optimizer {k}" for k, v in settings.items() if stored.get(k) != v]
    what = ", ".join(differs) if differs else "its fingerprint"
    raise CheckpointError(f"{path}: checkpoint is from another problem (differs in {what})")


EQUILIBRIUM_AGREEMENT = 1e-6
"""Relative: a checkpoint's solved equilibrium and this process's must agree this well."""


def _stored_initial_state(path: Path, data: dict, problem: SwitchTimeProblem) -> InitialState:
    """The exact initial state of a checkpointed run (a resumed run must start where the
    first session did, to the last bit), checked against this problem's."""
    stored = data["state"]["initial_state"]
    init = InitialState(
        **{k: tuple(stored[k]) for k in STATE_KEYS}, source=stored.get("source", "explicit")
    )
    mine = problem.initial_state
    for name in ("stim0", "lce_rel0", "gamma0"):
        a, b = np.asarray(getattr(init, name)), np.asarray(getattr(mine, name))
        if np.any(np.abs(a - b) > EQUILIBRIUM_AGREEMENT * np.abs(b)):
            raise CheckpointError(
                f"{path}: checkpoint is from another problem (its {name} differs from this start's)"
            )
    return init


# ----------------------------------------------------------------------------- result


@dataclass
class OptimizationResult:
    """The outcome of :func:`optimize`."""

    switch_times_s: np.ndarray
    """Best switch times, SOL..HAM, s (6,), as simulated (the first at t = 0 unless the
    variables keep absolute times)."""
    decision_vector_s: np.ndarray
    """The best candidate: switch times of the free MTCs (s, (5,), in ``variables.names``
    order, the reference at ``variables.reference_time_s``)."""
    apex_height_m: float
    """Apex of the best jump on the optimiser's engine, m."""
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
    settings: OptimizerSettings
    problem: SwitchTimeProblem
    fingerprint: str
    backend: str
    failed_evaluations: int = 0
    resumed: bool = False

    @property
    def relative_switch_times_s(self) -> np.ndarray:
        """Switch times relative to the first one to switch, s (6,)."""
        return self.switch_times_s - self.switch_times_s.min()

    @property
    def switch_order(self) -> tuple[str, ...]:
        """MTC names in the order they switch on (ties keep SOL..HAM order)."""
        order = np.argsort(self.switch_times_s, kind="stable")
        return tuple(MUSCLE_NAMES[i] for i in order)

    def describe(self) -> dict[str, Any]:
        """The optimiser's side of the result file (JSON-ready)."""
        return to_jsonable(
            {
                "method": self.settings.method,
                "status": self.status,
                "stop_reason": self.stop_reason,
                "engine": self.problem.engine,
                "engine_apex_height_m": self.apex_height_m,
                "switch_times_relative_to_first_s": dict(
                    zip(MUSCLE_NAMES, self.relative_switch_times_s, strict=True)
                ),
                "switch_order": list(self.switch_order),
                "decision_vector_s": dict(
                    zip(self.problem.variables.names, self.decision_vector_s, strict=True)
                ),
                "generations": self.generations,
                "failed_evaluations": self.failed_evaluations,
                "settings": asdict(self.settings),
                "variables": self.problem.variables.to_dict(),
                "backend": self.backend,
                "resumed": self.resumed,
                "fingerprint": self.fingerprint,
                "history": self.history,
            }
        )


def result_record(result: OptimizationResult, command: str | None = None) -> dict[str, Any]:
    """The result file: the optimal jump simulated on the Diagram (the keys of
    ``drake-jump simulate --json``), plus ``evaluations``, ``wall_time_s``,
    ``optimization`` (settings, history, ...) and ``provenance``."""
    p = result.problem
    jump = simulate(
        p.model, result.switch_times_s, initial_state=p.initial_state, ramp_rate=p.ramp_rate
    )
    out = jump.record(command)
    out["evaluations"] = result.evaluations
    out["wall_time_s"] = result.wall_time_s
    out["optimization"] = result.describe()
    return out


# ----------------------------------------------------------------------------- the run


class _Run:
    """The state of one optimisation: what a checkpoint stores, and the loops."""

    def __init__(self, problem, settings, evaluator_factory, checkpoint, progress, callback):
        self.problem = problem
        self.settings = settings
        self.variables = problem.variables
        self.make_population_evaluator = evaluator_factory
        self.checkpoint = checkpoint
        self.callback = callback
        self.progress = progress
        self.bar = None
        self.started = time.perf_counter()
        self.state: dict[str, Any] = {
            "phase": "nlopt" if settings.method == "nlopt" else "cmaes",
            "es": None,
            "nlopt": None,
            "evaluations": 0,
            "generations": 0,
            "failed_evaluations": 0,
            "wall_time_s": 0.0,
            "history": [],
            "best_apex_m": -math.inf,
            "best_x": None,
            "stop_reason": {},
            "initial_state": problem.initial_state.to_dict(),
        }
        self.elapsed_before = 0.0
        self.population_evaluator = None
        self.serial_evaluator = None

    # -- bookkeeping
    def wall_time(self) -> float:
        return self.elapsed_before + time.perf_counter() - self.started

    def save(self, problem_description, settings_description, key) -> None:
        if self.checkpoint is None:
            return
        self.state["wall_time_s"] = self.wall_time()
        data = {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "fingerprint": key,
            "problem": problem_description,
            "settings": settings_description,
            "state": self.state,
        }
        _atomic_write_bytes(self.checkpoint, pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL))

    def objective(self, apex: float) -> float:
        """What the optimisers minimise: -apex (m); a failed simulation counts as FAILED_APEX_M."""
        return -apex if math.isfinite(apex) else -FAILED_APEX_M

    def note(self, x: np.ndarray, apex: float) -> None:
        s = self.state
        s["evaluations"] += 1
        if not math.isfinite(apex):
            s["failed_evaluations"] += 1
        elif apex > s["best_apex_m"]:
            s["best_apex_m"] = apex
            s["best_x"] = np.array(x, float)

    def record_history(self, entry: dict[str, Any]) -> None:
        s = self.state
        s["generations"] += 1
        entry = {
            "generation": s["generations"],
            "phase": s["phase"],
            "evaluations": s["evaluations"],
            "wall_time_s": self.wall_time(),
            "best_apex_m": s["best_apex_m"],
            **entry,
        }
        s["history"].append(entry)
        if self.bar is not None:
            self.bar.n = s["evaluations"]
            self.bar.set_postfix_str(f"best {s['best_apex_m']:.5f} m", refresh=True)

    def notify(self) -> None:
        """Hand the latest history entry (already checkpointed) to the callback."""
        if self.callback is not None:
            self.callback(dict(self.state["history"][-1]))

    # -- CMA-ES
    def new_es(self):
        import cma

        c = self.settings.cmaes
        v = self.variables
        options = {
            "popsize": c.popsize,
            "bounds": [v.lower.tolist(), v.upper.tolist()],
            "CMA_stds": v.scale.tolist(),
            "tolfun": c.tolfun_m,
            "seed": math.nan,  # pycma must not seed numpy's global generator
            "randn": _Randn(self.settings.seed),
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        return cma.CMAEvolutionStrategy(v.initial.tolist(), c.sigma0, options)

    def run_cmaes(self, save) -> None:
        s = self.state
        if s["es"] is None:
            s["es"] = self.new_es()
        es = s["es"]
        popsize = self.settings.cmaes.popsize
        if self.population_evaluator is None:
            self.population_evaluator = self.make_population_evaluator()
        while True:
            stop = dict(es.stop())
            if stop:
                s["stop_reason"] = {"cmaes": to_jsonable(stop)}
                break
            if self.stalled():
                c = self.settings.cmaes
                s["stop_reason"] = {
                    "stalled": {
                        "improvement_below_m": c.stall_tol_m,
                        "generations": c.stall_window(len(self.variables.names)),
                        "median_within_m": c.stall_median_gap_m,
                    }
                }
                break
            if s["evaluations"] + popsize > self.settings.max_evaluations:
                s["stop_reason"] = {"budget": self.settings.max_evaluations}
                break
            candidates = es.ask()
            population = np.array([self.variables.simulated_switch_times(x) for x in candidates])
            outcomes = self.population_evaluator(population)
            apexes = [o.apex_height_m for o in outcomes]
            for x, apex in zip(candidates, apexes, strict=True):
                self.note(x, apex)
            es.tell(candidates, [self.objective(a) for a in apexes])
            finite = [a for a in apexes if math.isfinite(a)]
            self.record_history(
                {
                    "generation_best_apex_m": max(finite) if finite else math.nan,
                    "generation_median_apex_m": float(np.median(finite)) if finite else math.nan,
                    "sigma": float(es.sigma),
                }
            )
            save()
            self.notify()
        if self.settings.method == "cmaes+nlopt":
            self.start_polish(es)
        else:
            s["phase"] = "done"
        save()

    def stalled(self) -> bool:
        """True when the best apex has gained less than ``stall_tol_m`` over the window
        and the latest generation's median is within ``stall_median_gap_m`` of it."""
        c = self.settings.cmaes
        window = c.stall_window(len(self.variables.names))
        entries = [h for h in self.state["history"] if h["phase"] == "cmaes"]
        if len(entries) <= window:
            return False
        best = entries[-1]["best_apex_m"]
        gathered = best - entries[-1]["generation_median_apex_m"] <= c.stall_median_gap_m
        return gathered and best - entries[-1 - window]["best_apex_m"] < c.stall_tol_m

    def start_polish(self, es) -> None:
        """Set up the NLopt phase around the CMA-ES result."""
        s, v, n = self.state, self.variables, self.settings.nlopt
        center = np.asarray(s["best_x"], float)
        half = np.maximum(n.polish_radius * np.asarray(es.stds, float), 10.0 * n.xtol_abs_s)
        lower = np.maximum(center - half, v.lower)
        upper = np.minimum(center + half, v.upper)
        s["phase"] = "nlopt"
        s["nlopt"] = self.nlopt_state(center, lower, upper)

    def nlopt_state(self, start, lower, upper) -> dict[str, Any]:
        s = self.state
        return {
            "start": np.asarray(start, float),
            "lower": np.asarray(lower, float),
            "upper": np.asarray(upper, float),
            "max_eval": self.settings.max_evaluations - s["evaluations"],
            "evaluations_before": s["evaluations"],
            "failed_before": s["failed_evaluations"],
            "cache": {},
        }

    # -- NLopt through Drake's MathematicalProgram
    def run_nlopt(self, save) -> None:
        from pydrake.autodiffutils import AutoDiffXd, ExtractValue
        from pydrake.solvers import MathematicalProgram, NloptSolver, SolverOptions

        s, v, n = self.state, self.variables, self.settings.nlopt
        if s["nlopt"] is None:
            s["nlopt"] = self.nlopt_state(v.initial, v.lower, v.upper)
        ns = s["nlopt"]
        dim = len(v.names)
        if ns["max_eval"] < 2 * dim + 1:  # BOBYQA's initial model needs 2n+1 points
            s["stop_reason"]["nlopt"] = f"skipped: {ns['max_eval']} evaluations left"
            s["phase"] = "done"
            save()
            return
        if self.serial_evaluator is None:
            # NLopt is serial: a pool already started (and warm) serves it one jump at a
            # time; otherwise this process evaluates (the same results either way)
            self.serial_evaluator = self.population_evaluator or PopulationEvaluator(
                self.problem.spec()
            )
        # resume: the deterministic algorithm is replayed; recorded points are not re-simulated
        s["evaluations"] = ns["evaluations_before"]
        s["failed_evaluations"] = ns["failed_before"]
        recorded = len(ns["cache"])
        history_until = s["history"][-1]["evaluations"] if s["history"] else 0
        scale = v.scale
        cache: dict[bytes, float] = ns["cache"]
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
                    outcome = self.serial_evaluator(v.simulated_switch_times(x)[np.newaxis])[0]
                    cache[key] = outcome.apex_height_m
                apex = cache[key]
                self.note(x, apex)
                done = s["evaluations"] - ns["evaluations_before"]
                if done % n.evaluations_per_checkpoint == 0 and s["evaluations"] > history_until:
                    self.record_history({"generation_best_apex_m": s["best_apex_m"]})
                    if len(cache) > recorded:
                        save()
                    self.notify()
            except BaseException as err:
                raised.append(err)
                raise
            f = self.objective(apex)
            if is_autodiff:
                return AutoDiffXd(f, np.zeros(u[0].derivatives().size))
            return f

        prog = MathematicalProgram()
        u = prog.NewContinuousVariables(dim, "u")
        prog.AddBoundingBoxConstraint(ns["lower"] / scale, ns["upper"] / scale, u)
        prog.AddCost(cost, u, description="negative apex height (m)")
        options = SolverOptions()
        sid = NloptSolver.id()
        options.SetOption(sid, NloptSolver.AlgorithmName(), n.algorithm)
        options.SetOption(sid, NloptSolver.MaxEvalName(), int(ns["max_eval"]))
        options.SetOption(
            sid, NloptSolver.XAbsoluteToleranceName(), float(n.xtol_abs_s / scale.max())
        )
        options.SetOption(sid, NloptSolver.XRelativeToleranceName(), 0.0)
        options.SetOption(sid, NloptSolver.FAbsoluteToleranceName(), float(n.ftol_abs_m))
        result = NloptSolver().Solve(prog, ns["start"] / scale, options)
        if raised:
            raise raised[0]
        code = int(result.get_solver_details().status)
        s["stop_reason"]["nlopt"] = NLOPT_STATUS.get(code, f"status {code}")
        last_entry = s["history"][-1]["evaluations"] if s["history"] else None
        if last_entry != s["evaluations"]:
            self.record_history({"generation_best_apex_m": s["best_apex_m"]})
        s["phase"] = "done"
        save()

    def close(self, cancel: bool) -> None:
        for ev in (self.population_evaluator, self.serial_evaluator):
            if ev is not None:
                ev.close(cancel=cancel)
        if self.bar is not None:
            self.bar.close()


def optimize(
    problem: SwitchTimeProblem,
    settings: OptimizerSettings | None = None,
    *,
    workers: int = 1,
    scheduler: Any = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    callback: Callable[[dict[str, Any]], None] | None = None,
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
) -> OptimizationResult:
    """Find the switch times of maximal apex height.

    ``workers`` processes on this machine, or ``scheduler`` (a ``distributed.Client``
    or a scheduler address such as ``tcp://host:8786``), evaluate CMA-ES's populations
    in chunks. ``checkpoint`` is written atomically after every generation; with
    ``resume`` the run continues from it (it must exist and belong to the same problem
    and settings; the budget may differ). Without ``resume`` an existing checkpoint is
    an error, so no run is overwritten. ``progress`` shows a tqdm bar on stderr;
    ``callback`` gets each history entry once it is checkpointed. A scheduler that does
    not answer within ``connect_timeout_s`` is an error before any work. Ctrl-C
    (KeyboardInterrupt) ends the run with status ``interrupted`` and the best result so
    far; the checkpoint keeps the last finished generation.
    """
    settings = settings if settings is not None else OptimizerSettings()
    problem_description = problem.describe()
    settings_description = to_jsonable(settings.describe())
    key = fingerprint(problem, settings)
    path = Path(checkpoint) if checkpoint is not None else None
    loaded = None
    if path is not None:
        if path.is_dir():
            raise InputError(f"{path}: is a folder, expected a checkpoint file path")
        if not path.parent.is_dir():
            raise InputError(f"{path.parent}: folder does not exist")
        if resume:
            loaded = read_checkpoint(path)
            _check_checkpoint_matches(path, loaded, problem_description, settings_description, key)
            problem = replace(problem, initial_state=_stored_initial_state(path, loaded, problem))
        elif path.exists():
            raise CheckpointError(f"{path}: checkpoint exists; resume it, or choose another file")
    elif resume:
        raise InputError("resume: needs a checkpoint file")

    spec = problem.spec()
    backend = ["in-process"]

    def factory() -> PopulationEvaluator:
        ev = PopulationEvaluator(
            spec, workers=workers, scheduler=scheduler, connect_timeout_s=connect_timeout_s
        )
        backend[0] = ev.backend
        return ev

    run = _Run(problem, settings, factory, path, progress, callback)
    if loaded is not None:
        run.state = loaded["state"]
        run.elapsed_before = float(run.state["wall_time_s"])
    s = run.state
    if s["phase"] == "cmaes" and scheduler is not None:
        run.population_evaluator = factory()  # an unreachable scheduler fails before any work

    def save() -> None:
        run.save(problem_description, settings_description, key)

    status = "converged"
    interrupted = False
    try:
        if progress:
            from tqdm import tqdm

            run.bar = tqdm(
                total=settings.max_evaluations,
                initial=s["evaluations"],
                unit="jump",
                desc=f"optimize {settings.method}",
                file=sys.stderr,
                dynamic_ncols=True,
                disable=None,
            )
        if s["phase"] == "cmaes":
            run.run_cmaes(save)
        if s["phase"] == "nlopt":
            run.run_nlopt(save)
    except KeyboardInterrupt:
        interrupted = True
        status = "interrupted"
        if s["phase"] == "nlopt" and s["nlopt"] is not None:
            save()  # the NLopt record holds only finished evaluations: keep them all
    finally:
        run.close(cancel=interrupted)
    nlopt_reason = s["stop_reason"].get("nlopt")
    if interrupted:
        pass
    elif "budget" in s["stop_reason"] or nlopt_reason in NLOPT_BUDGET:
        status = "budget"
    elif (
        nlopt_reason is not None
        and nlopt_reason not in NLOPT_CONVERGED
        and not str(nlopt_reason).startswith("skipped")
    ):
        status = "failed"  # NLopt gave up; the best point found so far is still reported
    if s["best_x"] is None:
        if interrupted:
            raise KeyboardInterrupt
        raise InputError("no candidate was evaluated before the run stopped")
    return OptimizationResult(
        switch_times_s=problem.variables.simulated_switch_times(s["best_x"]),
        decision_vector_s=np.array(s["best_x"], float),
        apex_height_m=float(s["best_apex_m"]),
        evaluations=int(s["evaluations"]),
        generations=int(s["generations"]),
        wall_time_s=run.wall_time(),
        status=status,
        stop_reason=to_jsonable(s["stop_reason"]),
        history=to_jsonable(s["history"]),
        settings=settings,
        problem=problem,
        fingerprint=key,
        backend=backend[0],
        failed_evaluations=int(s["failed_evaluations"]),
        resumed=loaded is not None,
    )
