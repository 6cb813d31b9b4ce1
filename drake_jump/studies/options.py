"""How a study or a sweep is run (not what it is: that is its file): processes or a
Dask cluster, budgets, fast mode, figures, progress.

Fast mode (:func:`fast_mode`: ``DRAKE_JUMP_FAST`` set to ``1``, ``true`` or ``yes``;
``0``, ``false``, ``no`` or empty is off) runs every optimisation with the file's
``fast`` settings (small budgets) and writes no animation or 3-D replay: for the test
suite, executed notebooks and quick looks.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

from drake_jump.analysis.figures import FIGURE_FORMATS
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.ocp.parallel import DEFAULT_CONNECT_TIMEOUT_S
from drake_jump.studies.jobs import default_workers
from drake_jump.studies.schema import with_options
from drake_jump.util.errors import InputError


class HasOptimizerSettings(Protocol):
    """A study or a sweep: a file with optimiser settings (and fast ones)."""

    def optimizer_settings(self, fast: bool = False) -> OptimizerSettings: ...


FAST_ENV = "DRAKE_JUMP_FAST"
"""Environment variable of fast mode: ``1``, ``true`` or ``yes`` (any case) switch it on;
``0``, ``false``, ``no`` or empty (or unset) leave it off; anything else is an error."""
_ON, _OFF = ("1", "true", "yes"), ("", "0", "false", "no")
FAST_FORMATS: tuple[str, ...] = ("png",)
"""Figure formats in fast mode: PNG only (each SVG copy costs about half a PNG's time)."""


def fast_mode() -> bool:
    """Whether :data:`FAST_ENV` switches fast mode on (see there); InputError for a value
    that is neither on nor off."""
    value = os.environ.get(FAST_ENV, "").strip().lower()
    if value in _ON:
        return True
    if value in _OFF:
        return False
    raise InputError(
        f"{FAST_ENV}={os.environ[FAST_ENV]!r}: use 1, true or yes (fast mode) or 0, false, "
        "no or nothing (off)"
    )


@dataclass(frozen=True)
class StudyOptions:
    """How to run a study (not what it is: that is the study file)."""

    workers: int = field(default_factory=default_workers)
    """Processes on this machine (default: all cores)."""
    scheduler: Any = None
    """A Dask ``distributed.Client`` or scheduler address instead of local processes."""
    optimizer: OptimizerSettings | None = None
    """Settings of every optimisation; None: the study file's (``optimizer``, or ``fast``
    with :attr:`fast_budget`), else the optimiser's defaults."""
    seed: int | None = None
    """Seed of every optimisation (None: the settings')."""
    max_evaluations: int | None = None
    """Budget of every optimisation, jumps (None: the settings')."""
    settings: Mapping[str, Any] = field(default_factory=dict)
    """Optimiser settings of every optimisation by their keys
    (:class:`~drake_jump.studies.schema.OptimizerEntry`, as in a file's ``optimizer``
    and on the command line), over the file's; :attr:`seed` and
    :attr:`max_evaluations`, when given, over these."""
    fast_budget: bool = False
    """Use the study's fast-mode optimiser settings (``fast``)."""
    animation: bool = True
    replay: bool = True
    progress: bool = True
    formats: tuple[str, ...] = FIGURE_FORMATS
    """Formats of every figure of the study folder (its report's and comparisons')."""
    command: str | None = None
    """The command line that ran the study (provenance); default ``sys.argv``."""
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S
    """s: give up on an unreachable :attr:`scheduler` (an address) after this long."""
    settings_where: str = "options"
    """What a bad value of :attr:`settings` is called in its message (``options: popsize:
    must be >= 2``; the command line names the flags instead)."""

    @classmethod
    def fast(cls, **changes: Any) -> StudyOptions:
        """Small budgets (the study's ``fast`` settings), no animation or 3-D replay, PNG
        figures only (no SVG copies): for tests and fast notebooks."""
        fast = cls(fast_budget=True, animation=False, replay=False, formats=FAST_FORMATS)
        return replace(fast, **changes)

    @classmethod
    def for_command(
        cls,
        *,
        workers: int | None = None,
        scheduler: Any = None,
        fast: bool | None = None,
        seed: int | None = None,
        max_evaluations: int | None = None,
        settings: Mapping[str, Any] | None = None,
        animation: bool = True,
        replay: bool = True,
        progress: bool = True,
        command: str | None = None,
        connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
        settings_where: str = "options",
    ) -> StudyOptions:
        """The options of ``drake-jump study`` (a study or a sweep), one policy for both:
        ``workers`` processes (default: all cores; in fast mode one, this process, since
        its budgets are too small to repay starting a pool) or a Dask ``scheduler``, not
        both; ``seed``, ``max_evaluations`` and ``settings`` (any optimiser setting by
        its key) over the file's; ``fast`` (default :func:`fast_mode`): the file's fast
        settings, no animation or 3-D replay, PNG figures only."""
        if workers is not None and scheduler is not None:
            raise InputError("give either --workers or --scheduler, not both")
        fast = fast_mode() if fast is None else bool(fast)
        return cls(
            workers=workers if workers is not None else 1 if fast else default_workers(),
            scheduler=scheduler,
            seed=seed,
            max_evaluations=max_evaluations,
            settings=dict(settings or {}),
            fast_budget=fast,
            animation=animation and not fast,
            replay=replay and not fast,
            progress=progress,
            formats=FAST_FORMATS if fast else FIGURE_FORMATS,
            command=command,
            connect_timeout_s=connect_timeout_s,
            settings_where=settings_where,
        )

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise InputError(f"workers: must be a whole number >= 1, got {self.workers!r}")

    def settings_for(self, study: HasOptimizerSettings) -> OptimizerSettings:
        """The optimiser settings of every optimisation of ``study`` (or sweep)."""
        settings = self.optimizer
        if settings is None:
            settings = study.optimizer_settings(fast=self.fast_budget)
        changes = dict(self.settings)
        if self.seed is not None:
            changes["seed"] = self.seed
        if self.max_evaluations is not None:
            changes["max_evaluations"] = self.max_evaluations
        return with_options(settings, changes, self.settings_where) if changes else settings


__all__ = ["FAST_ENV", "FAST_FORMATS", "HasOptimizerSettings", "StudyOptions", "fast_mode"]
