"""The restricted unpickler of checkpoints (:mod:`drake_jump.ocp.checkpoint`).

Reading a checkpoint runs none of its content. A checkpoint is a file a user hands in
(``--resume``), and an ordinary unpickler calls whatever callable the file names: an
allow-list of modules is no defence (``numpy.testing``'s ``runstring`` is ``exec``,
``numpy.load`` unpickles another file, a dotted name such as ``os.system`` is found in any
module that imports ``os``), nor is one of classes alone, since unpickling calls a class
it is given (pycma's ``CMAEvolutionStrategy(...)`` evaluates option strings and may
write log files). :class:`CheckpointUnpickler` therefore (i) resolves only exact
(module, name) pairs: the pycma classes a CMA-ES pickle refers to, the run's state and
the back ends' records, a few function references pycma's options hold, and numpy's reconstructors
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
same reader (:func:`~drake_jump.ocp.checkpoint.write_checkpoint`), so a run never
writes a checkpoint it cannot resume.

Classes of this package that moved keep their old (module, name) readable
(:data:`_RENAMED`), so the checkpoints written before still resume.
"""

from __future__ import annotations

import functools
import importlib
import io
import pickle
import sys
import warnings
from typing import Any

import numpy as np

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
    "drake_jump.ocp.state": ("RunState",),
    "drake_jump.ocp.backends.cmaes": ("Randn",),
    "drake_jump.ocp.backends.nlopt": ("NloptRecord",),
    "drake_jump.ocp.backends.ipopt": ("IpoptRecord",),
    "drake_jump.ocp.backends.gradient": ("GradientRecord",),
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
_RENAMED = {
    ("drake_jump.ocp.checkpoint", "RunState"): ("drake_jump.ocp.state", "RunState"),
    ("drake_jump.ocp.checkpoint", "Randn"): ("drake_jump.ocp.backends.cmaes", "Randn"),
    ("drake_jump.ocp.checkpoint", "NloptPhase"): ("drake_jump.ocp.backends.nlopt", "NloptRecord"),
}
"""This package's classes that moved, by the (module, name) the checkpoints written
before name them: read as the class of :data:`_CLASSES` they became (the old
``NloptPhase`` of an IPOPT run is NLopt's record until
:func:`~drake_jump.ocp.checkpoint.read_checkpoint` moves it to IPOPT's)."""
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


def allowed_object(module: str, name: str) -> Any:
    """The object a checkpoint may refer to as ``module.name`` (None if it may not, or
    this version of the library has none)."""
    return _allowed().get((module, name))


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


class CheckpointUnpickler(pickle._Unpickler):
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
        key = (_MODULE_ALIASES.get(module, module), name)
        obj = _allowed().get(_RENAMED.get(key, key))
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


def loads(data: bytes) -> Any:
    """Unpickle ``data`` with :class:`CheckpointUnpickler`."""
    return CheckpointUnpickler(io.BytesIO(data)).load()
