"""Checkpoints of an optimisation: the run's state, written after every generation.

A checkpoint is a pickle of a mapping (``format``, ``version``, ``fingerprint``,
``problem``, ``settings``, ``state``) written atomically and synced to disk
(:func:`~drake_jump.util.files.atomic_write_bytes`), so a killed run leaves the last
finished generation. ``state`` is a :class:`RunState`: counters, history, the best
candidate, CMA-ES's own state (pycma's object and its private random generator,
:class:`Randn`) or the NLopt phase's record of finished evaluations
(:class:`NloptPhase`).

Reading a checkpoint runs none of its content. A checkpoint is a file a user hands in
(``--resume``), and an ordinary unpickler calls whatever callable the file names: an
allow-list of modules is no defence (``numpy.testing``'s ``runstring`` is ``exec``,
``numpy.load`` unpickles another file, a dotted name such as ``os.system`` is found in any
module that imports ``os``), nor is one of classes alone, since unpickling calls a class
it is given (pycma's ``CMAEvolutionStrategy(...)`` evaluates option strings and may
write log files). :class:`_CheckpointUnpickler` therefore (i) resolves only exact
(module, name) pairs: the pycma classes a CMA-ES pickle refers to, this module's
classes, a few function references pycma's options hold, and numpy's reconstructors
of dtypes, arrays, scalars and random generators; (ii) calls nothing but those
reconstructors, each with a check of its arguments' types; (iii) makes an object of a
listed class with ``cls.__new__(cls)`` and fills its ``__dict__`` (no ``__init__``, no
``__setstate__`` of a Python class, no ``setattr``), and adds list, dict and set items
through the built-in types' own methods, with keys of plain types. A file that asks for
anything else is refused with one line naming what it asked for; a checkpoint of
another pycma version that refers to other classes is refused the same way (start the
run again). A data format (JSON and ``.npz``) was the other choice; it would mean
rebuilding pycma's CMAEvolutionStrategy from its internal attributes (some thirty
objects of twenty classes), tied to one pycma version just the same, and would not read
the checkpoints written so far. The first save of each phase is read back with the
same reader (:func:`write_checkpoint`), so a run never writes a checkpoint it cannot
resume.

A checkpoint belongs to one problem and one set of optimiser settings (everything but
the budget): :func:`fingerprint` is their digest and :func:`check_matches` names what
differs when a checkpoint of another problem is resumed. It is a regular file:
:func:`check_file_kind` refuses a folder, a FIFO and a device (``/dev/null``).
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import importlib
import io
import json
import math
import os
import pickle
import stat
import sys
import warnings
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


# ----------------------------------------------------------------------------- reading
#
# What a checkpoint may hold, by exact (module, name); any other global is refused
# before its module is imported. The lists are what a real checkpoint refers to
# (pickletools on a run's file: pycma 4.x, numpy 2.x; numpy 1.x's module names of the
# same functions are read as numpy 2's).

_CLASSES = {
    "cma.boundary_handler": ("BoundTransform",),
    "cma.evolution_strategy": (
        "CMAEvolutionStrategy",
        "_CMASolutionDict_functional",
        "_CMAStopDict",
        "_StopTolXStagnation",
    ),
    "cma.logger": ("CMADataLogger",),
    "cma.optimization_tools": ("BestSolution",),
    "cma.options_parameters": ("CMAOptions", "CMAParameters"),
    "cma.recombination_weights": ("RecombinationWeights",),
    "cma.sampler": ("GaussFullSampler",),
    "cma.sigma_adaptation": ("CMAAdaptSigmaCSA",),
    "cma.transformations": (
        "BoxConstraintsLinQuadTransformation",
        "DiagonalDecoding",
        "GenoPheno",
        "RoundIntegerVariables",
    ),
    "cma.utilities.utils": (
        "BlancClass",
        "DictFromTagsInString",
        "ElapsedWCTime",
        "MoreToWrite",
        "SolutionDict",
    ),
    __name__: ("NloptPhase", "Randn", "RunState"),
}
"""Plain Python classes. An object of one is made by ``cls.__new__(cls)`` and its
``__dict__`` is filled; the class is never called (its ``__init__`` never runs: pycma's
would evaluate option strings and may write log files). None of them defines
``__new__``, ``__setstate__``, ``__setattr__``, ``__hash__`` or ``__eq__``, and those
that are lists or dicts get their items through ``list``'s and ``dict``'s own methods."""
_VALUES = {
    "cma.evolution_strategy": ("_cc_from_c1", "_pass"),
    "cma.options_parameters": ("is_feasible",),
    "numpy.linalg": ("eigh",),
    "numpy": ("ndarray",),
    "numpy.random._mt19937": ("MT19937",),
}
"""Functions pycma's options hold and the types the reconstructors take: references the
reader hands out but never calls."""
_STATEFUL = ("numpy.random.mtrand.RandomState", "numpy.random._mt19937.MT19937")
"""Types (besides arrays and dtypes) whose own ``__setstate__`` a checkpoint may call:
numpy's random generator and its bit generator, whose state is numbers."""
_MODULE_ALIASES = {
    "numpy.core.multiarray": "numpy._core.multiarray",
    "numpy.core.numeric": "numpy._core.numeric",
}
"""numpy 1.x's names of the reconstructors (numpy 2 renamed the package)."""
_BIT_GENERATOR = "MT19937"


class RefusedError(pickle.UnpicklingError):
    """A checkpoint asks for something its reader does not do: a global outside the
    lists, a call of anything but a reconstructor with its usual arguments, ..."""


def _is_shape(value: Any) -> bool:
    return type(value) is tuple and all(type(n) is int and n >= 0 for n in value)


def _is_plain_dtype(value: Any) -> bool:
    return isinstance(value, np.dtype) and not value.hasobject


def _is_key(value: Any) -> bool:
    """A dict key or set item whose hashing and comparison run no Python code."""
    if type(value) is tuple:
        return all(_is_key(v) for v in value)
    return type(value) in (str, bytes, int, float, bool, type(None)) or (
        isinstance(value, np.generic) and not isinstance(value, np.object_)
    )


def _dtype_args(a: tuple) -> bool:
    return 1 <= len(a) <= 3 and type(a[0]) is str and all(type(b) is bool for b in a[1:])


def _reconstruct_args(a: tuple) -> bool:
    return len(a) == 3 and a[0] is np.ndarray and _is_shape(a[1]) and type(a[2]) in (bytes, str)


def _scalar_args(a: tuple) -> bool:
    return len(a) == 2 and _is_plain_dtype(a[0]) and type(a[1]) is bytes


def _frombuffer_args(a: tuple) -> bool:
    return (
        len(a) in (4, 5)
        and type(a[0]) in (bytes, bytearray)
        and _is_plain_dtype(a[1])
        and _is_shape(a[2])
        and type(a[3]) is str
        and a[3] in ("C", "F")
        and (len(a) == 4 or a[4] is None or _is_shape(a[4]))
    )


def _bit_generator_args(a: tuple) -> bool:
    mt = _allowed()[("numpy.random._mt19937", "MT19937")]
    return len(a) <= 1 and all(b is mt or (type(b) is str and b == _BIT_GENERATOR) for b in a)


def _random_state_args(a: tuple) -> bool:
    allowed = _allowed()
    mt = allowed[("numpy.random._mt19937", "MT19937")]
    ctor = allowed[("numpy.random._pickle", "__bit_generator_ctor")]
    first = len(a) >= 1 and (type(a[0]) is mt or (type(a[0]) is str and a[0] == _BIT_GENERATOR))
    return first and len(a) <= 2 and (len(a) == 1 or a[1] is ctor)


_CALLS = {
    ("numpy", "dtype"): _dtype_args,
    ("numpy._core.multiarray", "_reconstruct"): _reconstruct_args,
    ("numpy._core.multiarray", "scalar"): _scalar_args,
    ("numpy._core.numeric", "_frombuffer"): _frombuffer_args,
    ("numpy.random._pickle", "__bit_generator_ctor"): _bit_generator_args,
    ("numpy.random._pickle", "__randomstate_ctor"): _random_state_args,
}
"""The only callables a checkpoint may call, numpy's reconstructors of a dtype, an array,
a scalar and a random generator, each with a check of its arguments' types (strings,
shapes, bytes, a dtype without Python objects)."""


def _resolve(module: str, name: str) -> Any:
    """The object at ``module.name``, or None (not in this version of the library)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy.core's deprecation
        try:
            return getattr(importlib.import_module(module), name, None)
        except ImportError:
            return None


@functools.cache
def _allowed() -> dict[tuple[str, str], Any]:
    """Every (module, name) a checkpoint may refer to, and its object."""
    names = [(m, n) for m, ns in _CLASSES.items() for n in ns]
    names += [(m, n) for m, ns in _VALUES.items() for n in ns] + list(_CALLS)
    objects = {key: _resolve(*key) for key in names}
    return {key: obj for key, obj in objects.items() if obj is not None}


@functools.cache
def _classes() -> frozenset[type]:
    allowed = _allowed()
    return frozenset(allowed[(m, n)] for m, ns in _CLASSES.items() for n in ns if (m, n) in allowed)


@functools.cache
def _stateful() -> tuple[type, ...]:
    found = (_resolve(*path.rsplit(".", 1)) for path in _STATEFUL)
    return (np.ndarray, np.dtype, *(t for t in found if isinstance(t, type)))


def _calls() -> list[tuple[Any, Any]]:
    allowed = _allowed()
    return [(allowed[key], check) for key, check in _CALLS.items() if key in allowed]


def _describe(obj: Any) -> str:
    name = getattr(obj, "__qualname__", None) or type(obj).__qualname__
    module = getattr(obj, "__module__", None) or type(obj).__module__
    return f"{module}.{name}"


class _Dispatch(dict):
    """An opcode table: an opcode left out is refused, one pickle does not know is corrupt."""

    def __missing__(self, code: int):
        if code in pickle._Unpickler.dispatch:
            raise RefusedError(f"pickle opcode {bytes([code])!r}")
        raise pickle.UnpicklingError(f"invalid opcode {bytes([code])!r}")


class _CheckpointUnpickler(pickle._Unpickler):
    """The standard library's pure-Python unpickler with its opcode table restricted (the
    C unpickler's cannot be): globals only from the lists above, calls (REDUCE) only of
    numpy's reconstructors with checked arguments, objects only of the listed classes and
    made without calling them (NEWOBJ with no arguments, BUILD filling ``__dict__``),
    items added through ``list``'s, ``dict``'s and ``set``'s own methods with keys of
    plain types. No opcode that calls a class (INST, OBJ), no persistent ids, extension
    codes or out-of-band buffers."""

    dispatch = _Dispatch(
        (code, load)
        for code, load in pickle._Unpickler.dispatch.items()
        if bytes([code])
        not in (
            pickle.INST,
            pickle.OBJ,
            pickle.PERSID,
            pickle.BINPERSID,
            pickle.EXT1,
            pickle.EXT2,
            pickle.EXT4,
            pickle.NEXT_BUFFER,
            pickle.READONLY_BUFFER,
        )
    )

    def find_class(self, module: str, name: str) -> Any:
        obj = _allowed().get((_MODULE_ALIASES.get(module, module), name))
        if obj is None:
            raise RefusedError(f"{module}.{name}")
        return obj

    def load_reduce(self) -> None:
        stack = self.stack
        args = stack.pop()
        func = stack[-1]
        for allowed, check in _calls():
            if func is allowed:
                if type(args) is not tuple or not check(args):
                    raise RefusedError(f"a call of {_describe(func)} with other arguments")
                stack[-1] = func(*args)
                return
        raise RefusedError(f"a call of {_describe(func)}")

    dispatch[pickle.REDUCE[0]] = load_reduce

    def _new(self, cls: Any, args: Any, kwargs: Any = None) -> None:
        if not (isinstance(cls, type) and cls in _classes()):
            raise RefusedError(f"an object of {_describe(cls)}")
        if type(args) is not tuple or args or kwargs not in (None, {}):
            raise RefusedError(f"an object of {_describe(cls)} made with arguments")
        self.append(cls.__new__(cls))

    def load_newobj(self) -> None:
        args = self.stack.pop()
        self._new(self.stack.pop(), args)

    dispatch[pickle.NEWOBJ[0]] = load_newobj

    def load_newobj_ex(self) -> None:
        kwargs = self.stack.pop()
        args = self.stack.pop()
        self._new(self.stack.pop(), args, kwargs if type(kwargs) is dict else None)

    dispatch[pickle.NEWOBJ_EX[0]] = load_newobj_ex

    def load_build(self) -> None:
        state = self.stack.pop()
        inst = self.stack[-1]
        if type(inst) in _classes():
            if type(state) is not dict or not all(type(k) is str for k in state):
                raise RefusedError(f"a state of {_describe(type(inst))} other than attributes")
            inst.__dict__.update({sys.intern(k): v for k, v in state.items()})
        elif isinstance(inst, _stateful()) and not isinstance(inst, type):
            inst.__setstate__(state)
            if isinstance(inst, np.dtype) and inst.hasobject:
                raise RefusedError("a dtype of Python objects")
        else:
            raise RefusedError(f"a state of {_describe(type(inst))}")

    dispatch[pickle.BUILD[0]] = load_build

    def _target(self, kind: type) -> Any:
        target = self.stack[-1]
        if not isinstance(target, kind):
            raise RefusedError(f"{kind.__name__} items added to {_describe(type(target))}")
        return target

    def _keys(self, keys: list) -> None:
        if not all(_is_key(k) for k in keys):
            raise RefusedError("a key of a type other than str, bytes, a number or a tuple")

    def load_append(self) -> None:
        value = self.stack.pop()
        list.append(self._target(list), value)

    dispatch[pickle.APPEND[0]] = load_append

    def load_appends(self) -> None:
        items = self.pop_mark()
        list.extend(self._target(list), items)

    dispatch[pickle.APPENDS[0]] = load_appends

    def load_setitem(self) -> None:
        value = self.stack.pop()
        key = self.stack.pop()
        self._keys([key])
        dict.__setitem__(self._target(dict), key, value)

    dispatch[pickle.SETITEM[0]] = load_setitem

    def load_setitems(self) -> None:
        items = self.pop_mark()
        self._keys(items[0::2])
        target = self._target(dict)
        for i in range(0, len(items) - 1, 2):
            dict.__setitem__(target, items[i], items[i + 1])

    dispatch[pickle.SETITEMS[0]] = load_setitems

    def load_dict(self) -> None:
        items = self.pop_mark()
        self._keys(items[0::2])
        self.append(dict(zip(items[0::2], items[1::2], strict=False)))

    dispatch[pickle.DICT[0]] = load_dict

    def load_additems(self) -> None:
        items = self.pop_mark()
        self._keys(items)
        set.update(self._target(set), items)

    dispatch[pickle.ADDITEMS[0]] = load_additems

    def load_frozenset(self) -> None:
        items = self.pop_mark()
        self._keys(items)
        self.append(frozenset(items))

    dispatch[pickle.FROZENSET[0]] = load_frozenset


def _loads(data: bytes) -> Any:
    """Unpickle ``data`` with :class:`_CheckpointUnpickler`."""
    return _CheckpointUnpickler(io.BytesIO(data)).load()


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
    runs no code: :class:`_CheckpointUnpickler`."""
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
    return Checkpoint(
        fingerprint=data["fingerprint"], problem=problem, settings=settings, state=state
    )


def _wrong_field(key: Any, problem: Any, settings: Any, state: Any) -> str | None:
    """What in a checkpoint's contents is not of its type, or None."""
    if type(key) is not str or type(problem) is not dict or type(settings) is not dict:
        return "its fingerprint, problem or settings"
    if type(state) is not RunState:
        return "its state"
    es_type = _allowed().get(("cma.evolution_strategy", "CMAEvolutionStrategy"))
    checks = {
        "phase": state.phase in ("cmaes", "nlopt", "ipopt", "done"),
        "initial_state": type(state.initial_state) is dict,
        "es": state.es is None or type(state.es) is es_type,
        "nlopt": state.nlopt is None or type(state.nlopt) is NloptPhase,
        "counters": all(
            type(n) is int for n in (state.evaluations, state.generations, state.failed_evaluations)
        ),
        "history": type(state.history) is list and all(type(h) is dict for h in state.history),
        "best_x": state.best_x is None or type(state.best_x) is np.ndarray,
        "stop_reason": type(state.stop_reason) is dict,
    }
    if state.nlopt is not None:
        n = state.nlopt
        checks["nlopt"] = all(type(a) is np.ndarray for a in (n.start, n.lower, n.upper)) and (
            type(n.cache) is dict and all(type(k) is bytes for k in n.cache)
        )
    wrong = [name for name, ok in checks.items() if not ok]
    return f"its state's {wrong[0]}" if wrong else None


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
