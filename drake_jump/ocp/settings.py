"""The optimiser's settings: which method (:data:`METHODS`), the seed, the budget, and
each back end's own settings (validated by their own dataclasses,
:mod:`drake_jump.ocp.backends`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from drake_jump.ocp.backends import BACKENDS, METHODS, PIPELINES
from drake_jump.ocp.backends.base import whole
from drake_jump.ocp.backends.cmaes import CmaesSettings
from drake_jump.ocp.backends.gradient import GradientSettings
from drake_jump.ocp.backends.ipopt import IpoptSettings
from drake_jump.ocp.backends.nlopt import NloptSettings
from drake_jump.util.errors import InputError

DEFAULT_MAX_EVALUATIONS = 5000
"""Default budget of jumps per optimisation (the default CMA-ES run converges in 2100-3000)."""

__all__ = [
    "DEFAULT_MAX_EVALUATIONS",
    "METHODS",
    "CmaesSettings",
    "GradientSettings",
    "IpoptSettings",
    "NloptSettings",
    "OptimizerSettings",
]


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
    gradient: GradientSettings = field(default_factory=GradientSettings)
    """Used by ``gradient`` and ``cmaes+gradient`` only (and only then described)."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown optimizer {self.method!r}: use one of {', '.join(METHODS)}")
        whole(self.seed, "seed", 0)
        if self.seed >= 2**32:
            raise InputError(f"seed: must be < 2**32, got {self.seed}")
        whole(self.max_evaluations, "budget (max evaluations)", 1)
        for backend in BACKENDS.values():
            own = backend.settings_of(self)
            if not isinstance(own, backend.settings_type):
                raise InputError(
                    f"{backend.settings_field}: expected {backend.settings_type.__name__}, "
                    f"got {own!r}"
                )
        for backend in self.backends:
            backend.check_budget(backend.settings_of(self), self.max_evaluations)

    @property
    def backends(self) -> tuple:
        """The method's back ends, in the order they run."""
        return PIPELINES[self.method]

    def as_dict(self) -> dict[str, Any]:
        """The settings as a mapping (``ipopt`` only for the ``ipopt`` back end)."""
        out = asdict(self)
        for backend in BACKENDS.values():
            if not backend.described_always and backend not in self.backends:
                out.pop(backend.settings_field)
        return out

    def describe(self) -> dict[str, Any]:
        """What makes two runs the same optimisation (everything but the budget)."""
        out = self.as_dict()
        out.pop("max_evaluations")
        return out
