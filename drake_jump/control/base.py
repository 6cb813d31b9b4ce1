"""What a stimulation family is: the interface every layer above reads.

A *control* is one jump's stimulation: for each MTC, STIM(t) from its equilibrium level
STIM0 (the initial state's) on. A *family* is a class of controls described by a few
numbers (one switch per MTC; a switch-off then a switch-on; ...): a subclass of
:class:`Control`. Everything above this layer -- the Diagram's controller system, the
compiled path, the optimisers, result files and studies -- reads a control only through
this interface and never asks which family it has:

- ``kernel``: the compiled function pair that computes STIM(t) from the control's
  parameter vector (:meth:`Control.parameters`) and a per-MTC *phase* vector, the same
  functions in the Diagram's controller and in the compiled path
  (:class:`StimulationKernel`);
- :meth:`Control.breakpoints`: the times at which STIM is not smooth (switches, ends of
  ramps); both engines end their integration steps exactly there and call the kernel's
  ``segment`` function, which sets the phase for the smooth segment that follows, so no
  step straddles a jump or kink of STIM;
- :meth:`Control.to_dict` / :func:`~drake_jump.control.registry.control_from_dict`: the
  control in result files and checkpoints (with its ``family`` name);
- :class:`DecisionVariables`: a family's decision variables for the optimisers (a
  vector <-> a control, with initial value, scale and bounds per variable).

Adding a family means adding one module with a Control subclass, its kernel and its
decision variables, and naming it in :mod:`drake_jump.control.registry`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from drake_jump.util.checks import MUSCLES, number
from drake_jump.util.errors import InputError

N_MUSCLES = len(MUSCLES)


class StimulationKernel(NamedTuple):
    """The compiled functions of a family (numba ``njit``), with these signatures:

    - ``stimulation(t, parameters, phase, out)``: STIM (6,) at time ``t`` into ``out``;
    - ``segment(t, parameters, phase)``: set ``phase`` (6,) for the smooth segment that
      starts at ``t`` (called at t = 0 and at every breakpoint).

    ``parameters`` is the control's :meth:`Control.parameters` vector (float64) and
    ``phase`` a float64 vector (6,) that ``stimulation`` reads: it makes an MTC behave as
    past a switch from the segment's start on, whatever the time of a trial stage.
    """

    stimulation: Callable
    segment: Callable
    n_parameters: int


class Control(ABC):
    """One jump's stimulation; subclasses are the families (module docstring)."""

    family: ClassVar[str]
    """The family's name in files (``switch_time``, ``countermovement``, ...)."""
    kernel: ClassVar[StimulationKernel]
    default_posture: ClassVar[str | None] = None
    """Posture a jump of this family starts from when none is given (when the parameter
    set has it; else the set's default posture)."""
    heel_contact: ClassVar[bool] = False
    """Whether jumps of this family start flat-footed (the heel contact switched on)."""
    max_time_s: ClassVar[float] = 1.0
    """s: a jump that has not left the floor by then never will."""
    no_takeoff_penalty_m: ClassVar[float] = 0.0
    """m: what an optimiser subtracts from the CM height at the time limit of a jump
    that never took off, so that staying on the floor never beats jumping."""

    @abstractmethod
    def parameters(self, stim0: Sequence[float]) -> np.ndarray:
        """The kernel's parameter vector (float64, ``kernel.n_parameters``) for a start
        at the equilibrium levels ``stim0`` (6,)."""

    @abstractmethod
    def breakpoints(self, stim0: Sequence[float]) -> np.ndarray:
        """Sorted times (s) at which STIM is not smooth."""

    @property
    @abstractmethod
    def switch_on_times(self) -> np.ndarray:
        """s (6,): when each MTC's STIM starts its rise to maximal (a summary's
        ``switch_times_s``)."""

    @property
    @abstractmethod
    def rise_rate(self) -> float:
        """1/s: dSTIM/dt of the rise to maximal (inf: instant)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping with the key ``family``; :meth:`from_dict` reads it back."""

    @classmethod
    @abstractmethod
    def from_dict(cls, data: Any, where: str = "control") -> Control:
        """The control of a :meth:`to_dict` mapping; InputError naming ``where``."""

    def stimulation(self, t: float, stim0: Sequence[float]) -> np.ndarray:
        """STIM (6,) at time ``t`` (s) from the levels ``stim0``: the kernel's value."""
        p = self.parameters(stim0)
        phase = np.zeros(N_MUSCLES)
        self.kernel.segment(float(t), p, phase)
        out = np.empty(N_MUSCLES)
        self.kernel.stimulation(float(t), p, phase, out)
        return out

    def phase_at(self, t: float, stim0: Sequence[float]) -> np.ndarray:
        """The phase vector (6,) for the smooth segment that starts at ``t``."""
        phase = np.zeros(N_MUSCLES)
        self.kernel.segment(float(t), self.parameters(stim0), phase)
        return phase

    def describe(self) -> str:
        """One line for messages."""
        return f"{self.family} control {self.to_dict()}"


# ----------------------------------------------------------------------------- variables


@dataclass(frozen=True)
class Variable:
    """One decision variable (a time, s) with what every optimiser back end needs."""

    name: str
    """``SOL`` (a switch time), ``SOL.off``, ``SOL.on_delay``, ..."""
    initial: float
    """s: the starting value (CMA-ES's mean, NLopt's initial guess)."""
    scale: float
    """s, > 0: the typical size of a change (CMA-ES's initial standard deviation with
    sigma0 = 1; the unit of NLopt's scaled variable)."""
    lower: float
    """s, >= 0: lower bound."""
    upper: float
    """s, > lower: upper bound."""

    def __post_init__(self) -> None:
        n = self.name
        lo = number(self.lower, f"lower bound of {n}")
        hi = number(self.upper, f"upper bound of {n}")
        x0 = number(self.initial, f"initial value of {n}")
        scale = number(self.scale, f"scale of {n}")
        if lo < 0:
            raise InputError(f"lower bound of {n}: must be >= 0 s, got {lo:g}")
        if lo > hi:
            raise InputError(f"bounds of {n} are inverted: lower {lo:g} s > upper {hi:g} s")
        if lo == hi:
            raise InputError(f"bounds of {n} are empty: lower = upper = {lo:g} s")
        if not lo <= x0 <= hi:
            raise InputError(f"initial value of {n} ({x0:g} s) lies outside [{lo:g}, {hi:g}] s")
        if scale <= 0:
            raise InputError(f"scale of {n}: must be > 0 s, got {scale:g}")

    def to_dict(self) -> dict[str, float]:
        return {
            "initial_s": self.initial,
            "scale_s": self.scale,
            "lower_s": self.lower,
            "upper_s": self.upper,
        }


class DecisionVariables(ABC):
    """A family's decision variables: a vector ``x`` (one entry per :attr:`variables`)
    and the control it stands for. Instances are frozen dataclasses of plain data, so
    they cross process boundaries (a worker maps ``x`` to a control itself)."""

    family: ClassVar[type[Control]]
    """The family of the controls :meth:`control` makes."""
    default_minimum_cm_height: ClassVar[str | None] = None
    """Default limit of how low the CM may go in an optimisation: a posture name (its CM
    height at rest) or None (no limit)."""

    @property
    @abstractmethod
    def variables(self) -> tuple[Variable, ...]:
        """The variables, in the order of a decision vector."""

    @abstractmethod
    def control(self, x: Sequence[float]) -> Control:
        """The control a candidate ``x`` is simulated with."""

    @abstractmethod
    def simulated_switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The times (s) of the control a candidate ``x`` is simulated with, in the
        family's own layout (six switch times; twelve off then on times; ...)."""

    @abstractmethod
    def decision_vector(self, control: Control) -> np.ndarray:
        """The decision vector of a control of this family (inverse of :meth:`control`,
        up to the shift of a free start)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (what makes two problems the same)."""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)

    @property
    def initial(self) -> np.ndarray:
        return np.array([v.initial for v in self.variables])

    @property
    def scale(self) -> np.ndarray:
        return np.array([v.scale for v in self.variables])

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower for v in self.variables])

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper for v in self.variables])

    def check_vector(self, x: Sequence[float]) -> np.ndarray:
        """``x`` as a float array of the right length, else InputError."""
        x = np.asarray(x, dtype=float)
        if x.shape != (len(self.variables),):
            raise InputError(
                f"decision vector: expected {len(self.variables)} values, got {x.shape}"
            )
        return x
