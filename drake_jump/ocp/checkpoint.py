"""Checkpoints of an optimisation: the run's state, written after every generation.

A checkpoint is a pickle of a mapping (``format``, ``version``, ``fingerprint``,
``problem``, ``settings``, ``state``) written atomically and synced to disk
(:func:`~drake_jump.util.files.atomic_write_bytes`), so a killed run leaves the last
finished generation. ``state`` is a :class:`~drake_jump.ocp.state.RunState`: counters,
history, the best candidate and each back end's record (CMA-ES's pycma object with its
private random generator, NLopt's and IPOPT's records of finished evaluations,
:mod:`drake_jump.ocp.backends`). Reading one runs none of its content
(:mod:`drake_jump.ocp.safe_pickle`); the first save of each phase is read back with the
same reader (:func:`write_checkpoint`), so a run never writes a checkpoint it cannot
resume. A checkpoint written before IPOPT had a record of its own holds it as NLopt's:
:func:`read_checkpoint` moves it.

A checkpoint belongs to one problem and one set of optimiser settings (everything but
the budget): :func:`fingerprint` is their digest and :func:`check_matches` names what
differs when a checkpoint of another problem is resumed. It is a regular file:
:func:`check_file_kind` refuses a folder, a FIFO and a device (``/dev/null``).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import pickle
import stat
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.model.equilibrium import InitialState
from drake_jump.ocp.backends.gradient import GradientRecord
from drake_jump.ocp.backends.ipopt import IpoptRecord
from drake_jump.ocp.backends.nlopt import NloptRecord
from drake_jump.ocp.parallel import STATE_KEYS
from drake_jump.ocp.safe_pickle import RefusedError, allowed_object
from drake_jump.ocp.safe_pickle import loads as _loads
from drake_jump.ocp.state import Phase, RunState
from drake_jump.util.errors import InputError
from drake_jump.util.files import atomic_write_bytes

CHECKPOINT_FORMAT = "drake_jump optimisation checkpoint"
CHECKPOINT_VERSION = 2
"""2: the run's state is a :class:`RunState` (1 held a mapping)."""
EQUILIBRIUM_AGREEMENT = 1e-6
"""Relative: a checkpoint's solved equilibrium and this process's must agree this well."""
_REPLAY_RECORDS = {"nlopt": NloptRecord, "ipopt": IpoptRecord, "gradient": GradientRecord}
"""The :class:`RunState` fields of the replayed back ends' records, and their types."""


class CheckpointError(InputError):
    """A checkpoint file is missing, corrupt, or belongs to another problem."""


@dataclass(frozen=True)
class Checkpoint:
    """The contents of a checkpoint file."""

    fingerprint: str
    problem: dict[str, Any]
    """The problem's :meth:`~drake_jump.ocp.problem.OptimalControlProblem.describe`."""
    settings: dict[str, Any]
    """The optimiser settings' ``describe()``."""
    state: RunState


def fingerprint(problem: Mapping[str, Any], settings: Mapping[str, Any]) -> str:
    """SHA-256 of a problem's and the optimiser settings' JSON descriptions."""
    text = json.dumps({"problem": problem, "settings": settings}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def check_file_kind(path: str | Path) -> None:
    """That ``path``, if it exists, is a regular file (or a symlink to one): a folder, a
    FIFO, ``/dev/null`` or another device cannot hold a checkpoint (it is replaced at
    every save and read back on resume). CheckpointError, one line."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return  # missing (or not looked at): the other checks say what is wrong
    if stat.S_ISREG(mode):
        return
    if stat.S_ISDIR(mode):
        raise CheckpointError(f"{path}: is a folder, expected a checkpoint file path")
    if stat.S_ISFIFO(mode):
        what = "a FIFO"
    elif stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        what = "the null device" if os.path.samefile(path, os.devnull) else "a device file"
    else:
        what = "a socket"
    raise CheckpointError(
        f"{path}: is {what}, not a regular file; a checkpoint needs a regular file path"
    )


def check_destination(path: Path, resume: bool) -> None:
    """That ``path`` can hold this run's checkpoint: a regular file path in an existing
    folder (:func:`check_file_kind`); with ``resume`` it must exist, without it it must
    not (no run is overwritten)."""
    check_file_kind(path)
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
    check_file_kind(path)  # no lock file beside /dev/null or a FIFO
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


_VERIFIED: set[tuple[str, str]] = set()
"""(checkpoint path, phase) of the saves read back once in this process."""


def write_checkpoint(path: Path, checkpoint: Checkpoint) -> None:
    """Write ``checkpoint`` to ``path`` atomically, synced to disk. The first save of each
    phase is read back with the checkpoint reader first, so that a run whose state holds
    something the reader refuses (another pycma) fails at once, not when resumed."""
    data = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "fingerprint": checkpoint.fingerprint,
        "problem": checkpoint.problem,
        "settings": checkpoint.settings,
        "state": checkpoint.state,
    }
    content = pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)
    verified = (os.path.abspath(path), checkpoint.state.phase)
    if verified not in _VERIFIED:
        try:
            _loads(content)
        except RefusedError as err:
            raise CheckpointError(
                f"{path}: this run's state holds {err}, which a checkpoint may not hold "
                f"(pycma {_library_version('cma')}); run without --checkpoint"
            ) from None
        _VERIFIED.add(verified)
    atomic_write_bytes(path, content, sync=True)


def _library_version(name: str) -> str:
    return str(getattr(sys.modules.get(name), "__version__", "?"))


START_AGAIN = "start the run again without --resume (with another --checkpoint file)"
"""What to do with a checkpoint that cannot be resumed."""


def read_checkpoint(path: str | Path) -> Checkpoint:
    """The contents of a checkpoint file, else CheckpointError (one line). Its content
    runs no code: :class:`~drake_jump.ocp.safe_pickle.CheckpointUnpickler`. A checkpoint
    of an IPOPT run written before IPOPT had its own record is read as one that has
    (:func:`_upgrade`)."""
    path = Path(path)
    check_file_kind(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint does not exist")
    try:
        content = path.read_bytes()
    except OSError as err:
        raise CheckpointError(f"{path}: cannot read the checkpoint ({err.strerror})") from None
    try:
        data = _loads(content)
    except RefusedError as err:
        raise CheckpointError(
            f"{path}: not a readable drake_jump optimisation checkpoint (it asks for {err}, "
            f"which a checkpoint may not hold); {START_AGAIN}"
        ) from None
    except Exception as err:  # any other unpickling failure: not a usable checkpoint
        raise CheckpointError(
            f"{path}: not a readable drake_jump optimisation checkpoint (corrupt or "
            f"truncated: {type(err).__name__})"
        ) from None
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a drake_jump optimisation checkpoint")
    if data.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {data.get('version')!r}, expected {CHECKPOINT_VERSION}"
        )
    problem, settings, state = data.get("problem", {}), data.get("settings", {}), data.get("state")
    wrong = _wrong_field(data.get("fingerprint"), problem, settings, state)
    if wrong:
        raise CheckpointError(f"{path}: not a drake_jump optimisation checkpoint ({wrong})")
    _upgrade(state, settings)
    return Checkpoint(
        fingerprint=data["fingerprint"], problem=problem, settings=settings, state=state
    )


def _wrong_field(key: Any, problem: Any, settings: Any, state: Any) -> str | None:
    """What in a checkpoint's contents is not of its type, or None."""
    if type(key) is not str or type(problem) is not dict or type(settings) is not dict:
        return "its fingerprint, problem or settings"
    if type(state) is not RunState:
        return "its state"
    es_type = allowed_object("cma.evolution_strategy", "CMAEvolutionStrategy")
    checks = {
        "phase": type(state.phase) is str and state.phase in {p.value for p in Phase},
        "initial_state": type(state.initial_state) is dict,
        "es": state.es is None or type(state.es) is es_type,
        "counters": all(
            type(n) is int for n in (state.evaluations, state.generations, state.failed_evaluations)
        ),
        "history": type(state.history) is list and all(type(h) is dict for h in state.history),
        "best_x": state.best_x is None or type(state.best_x) is np.ndarray,
        "stop_reason": type(state.stop_reason) is dict,
    }
    for name, record_type in _REPLAY_RECORDS.items():
        r = getattr(state, name)
        checks[name] = r is None or (
            type(r) is record_type
            and all(type(a) is np.ndarray for a in (r.start, r.lower, r.upper))
            and type(r.cache) is dict
            and all(type(k) is bytes for k in r.cache)
        )
    wrong = [name for name, ok in checks.items() if not ok]
    return f"its state's {wrong[0]}" if wrong else None


def _upgrade(state: RunState, settings: dict[str, Any]) -> None:
    """Move the IPOPT record of a checkpoint written before IPOPT had a field of its own
    (it was held as NLopt's, the only back end of an ``ipopt`` run) to that field."""
    if settings.get("method") == "ipopt" and state.nlopt is not None and state.ipopt is None:
        old = state.nlopt
        state.ipopt = IpoptRecord(**{f.name: getattr(old, f.name) for f in fields(IpoptRecord)})
        state.nlopt = None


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
