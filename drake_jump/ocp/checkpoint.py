"""Checkpoints of an optimisation: the run's state, written after every generation.

A checkpoint is a pickle of a mapping (``format``, ``version``, ``fingerprint``,
``problem``, ``settings``, ``state``) written atomically and synced to disk
(:func:`~drake_jump.util.files.atomic_write_bytes`), so a killed run leaves the last
finished generation. ``state`` is a :class:`RunState`: counters, history, the best
candidate, CMA-ES's own state (pycma's object and its private random generator,
:class:`Randn`) or the NLopt phase's record of finished evaluations
(:class:`NloptPhase`). Reading one unpickles only those classes, pycma's and numpy's
(:class:`_CheckpointUnpickler`), never an arbitrary global.

A checkpoint belongs to one problem and one set of optimiser settings (everything but
the budget): :func:`fingerprint` is their digest and :func:`check_matches` names what
differs when a checkpoint of another problem is resumed.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import json
import math
import os
import pickle
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.model.equilibrium import InitialState
from drake_jump.ocp.parallel import STATE_KEYS
from drake_jump.util.errors import InputError
from drake_jump.util.files import atomic_write_bytes

CHECKPOINT_FORMAT = "drake_jump optimisation checkpoint"
CHECKPOINT_VERSION = 2
"""2: the run's state is a :class:`RunState` (1 held a mapping)."""
EQUILIBRIUM_AGREEMENT = 1e-6
"""Relative: a checkpoint's solved equilibrium and this process's must agree this well."""


class CheckpointError(InputError):
    """A checkpoint file is missing, corrupt, or belongs to another problem."""


class Randn:
    """CMA-ES's normal sampler on a private, picklable generator (not numpy's global)."""

    def __init__(self, seed: int) -> None:
        self.generator = np.random.RandomState(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.generator.standard_normal(shape)


@dataclass
class NloptPhase:
    """The NLopt phase of a run: its box, budget and every finished evaluation (NLopt's
    algorithms are deterministic, so a resumed phase replays them from ``cache``)."""

    start: np.ndarray
    """The starting point (a decision vector)."""
    lower: np.ndarray
    upper: np.ndarray
    """Bounds of the phase (the variables' bounds, or a box around the CMA-ES result)."""
    max_eval: int
    """Evaluations the phase may spend."""
    evaluations_before: int
    """The run's evaluations when the phase started."""
    failed_before: int
    """The run's failed evaluations when the phase started."""
    cache: dict[bytes, float] = field(default_factory=dict)
    """Objective (m) of each evaluated point, by the bytes of its decision vector."""


@dataclass
class RunState:
    """The state of one optimisation: what a checkpoint stores."""

    phase: str
    """``cmaes``, ``nlopt``, ``ipopt`` or ``done``."""
    initial_state: dict[str, Any]
    """:meth:`InitialState.to_dict` of the start, to the last bit (a resumed run starts
    where the first session did)."""
    es: Any = None
    """pycma's CMAEvolutionStrategy (None before the CMA-ES phase starts)."""
    nlopt: NloptPhase | None = None
    """The record of a deterministic back end's phase (NLopt's, or IPOPT's)."""
    evaluations: int = 0
    generations: int = 0
    """CMA-ES generations and NLopt checkpoint blocks."""
    failed_evaluations: int = 0
    wall_time_s: float = 0.0
    """s, over all sessions, at the last save."""
    history: list[dict[str, Any]] = field(default_factory=list)
    best_apex_m: float = -math.inf
    """m: the best objective so far."""
    best_x: np.ndarray | None = None
    """The decision vector of the best objective."""
    stop_reason: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Checkpoint:
    """The contents of a checkpoint file."""

    fingerprint: str
    problem: dict[str, Any]
    """The problem's :meth:`~drake_jump.ocp.problem.OptimalControlProblem.describe`."""
    settings: dict[str, Any]
    """The optimiser settings' ``describe()``."""
    state: RunState


_CHECKPOINT_MODULES = ("cma", "numpy")
_CHECKPOINT_NAMES = {(__name__, cls.__name__) for cls in (Randn, NloptPhase, RunState)}


class _CheckpointUnpickler(pickle.Unpickler):
    """Unpickles only what a checkpoint holds (pycma, numpy, this module's classes)."""

    def find_class(self, module: str, name: str):
        root = module.split(".")[0]
        if root in _CHECKPOINT_MODULES or (module, name) in _CHECKPOINT_NAMES:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in a checkpoint")


def fingerprint(problem: Mapping[str, Any], settings: Mapping[str, Any]) -> str:
    """SHA-256 of a problem's and the optimiser settings' JSON descriptions."""
    text = json.dumps({"problem": problem, "settings": settings}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def check_destination(path: Path, resume: bool) -> None:
    """That ``path`` can hold this run's checkpoint: a file path in an existing folder;
    with ``resume`` it must exist, without it it must not (no run is overwritten)."""
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a checkpoint file path")
    if not path.parent.is_dir():
        raise InputError(f"{path.parent}: folder does not exist")
    if not resume and path.exists():
        raise CheckpointError(f"{path}: checkpoint exists; resume it, or choose another file")


@contextlib.contextmanager
def checkpoint_lock(path: str | Path) -> Iterator[None]:
    """Hold ``path``'s checkpoint for one run: an exclusive flock on a lock file beside
    it (``.NAME.lock``, removed on release); a checkpoint another run holds is a
    CheckpointError at once. (The checkpoint itself cannot carry the lock: every save
    replaces the file.)"""
    path = Path(path)
    lock = path.with_name(f".{path.name}.lock")
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise CheckpointError(f"{path}: cannot lock the checkpoint ({err.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise CheckpointError(f"{path}: checkpoint in use by another run") from None
        try:
            current = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:  # not a lock file its last holder removed meanwhile
            break
        os.close(fd)
    try:
        yield
    finally:
        try:
            os.unlink(lock)
        except OSError:
            pass
        os.close(fd)


def write_checkpoint(path: Path, checkpoint: Checkpoint) -> None:
    """Write ``checkpoint`` to ``path`` atomically, synced to disk."""
    data = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "fingerprint": checkpoint.fingerprint,
        "problem": checkpoint.problem,
        "settings": checkpoint.settings,
        "state": checkpoint.state,
    }
    atomic_write_bytes(path, pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL), sync=True)


def read_checkpoint(path: str | Path) -> Checkpoint:
    """The contents of a checkpoint file, else CheckpointError."""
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
    if not isinstance(data.get("state"), RunState):
        raise CheckpointError(f"{path}: not a drake_jump optimisation checkpoint")
    return Checkpoint(
        fingerprint=data.get("fingerprint"),
        problem=data.get("problem", {}),
        settings=data.get("settings", {}),
        state=data["state"],
    )


def _differences(stored: Any, mine: Any, prefix: str) -> list[str]:
    """Dotted paths at which two JSON-ready descriptions differ (the deepest keys)."""
    if isinstance(stored, Mapping) and isinstance(mine, Mapping):
        out = []
        for key in list(mine) + [k for k in stored if k not in mine]:
            if stored.get(key) != mine.get(key):
                out += _differences(stored.get(key), mine.get(key), f"{prefix}{key}.")
        return out
    return [prefix[:-1]]


def check_matches(
    path: Path, checkpoint: Checkpoint, problem: Mapping[str, Any], settings: Mapping[str, Any]
) -> None:
    """That ``checkpoint`` is of this problem and these settings, else a CheckpointError
    naming what differs (``variables.ramp_rate_per_s``, ``optimizer seed``, ...)."""
    if checkpoint.fingerprint == fingerprint(problem, settings):
        return
    differs = _differences(checkpoint.problem, problem, "")
    differs += [f"optimizer {k}" for k, v in settings.items() if checkpoint.settings.get(k) != v]
    shown = ", ".join(differs[:4]) + (", ..." if len(differs) > 4 else "")
    what = shown if differs else "its fingerprint"
    raise CheckpointError(f"{path}: checkpoint is from another problem (differs in {what})")


def stored_initial_state(path: Path, checkpoint: Checkpoint, mine: InitialState) -> InitialState:
    """The exact initial state of a checkpointed run (a resumed run must start where the
    first session did, to the last bit), checked against this problem's ``mine``."""
    stored = checkpoint.state.initial_state
    init = InitialState(
        **{k: tuple(stored[k]) for k in STATE_KEYS}, source=stored.get("source", "explicit")
    )
    for name in ("stim0", "lce_rel0", "gamma0"):
        a, b = np.asarray(getattr(init, name)), np.asarray(getattr(mine, name))
        if np.any(np.abs(a - b) > EQUILIBRIUM_AGREEMENT * np.abs(b)):
            raise CheckpointError(
                f"{path}: checkpoint is from another problem (its {name} differs from this start's)"
            )
    return init
