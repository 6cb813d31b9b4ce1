"""Code generation of the fast path: the skeleton's dynamics compiled from the MultibodyPlant.

Nothing of the skeleton is written by hand here. The plant built from the SDF is
converted to its symbolic form (``plant.ToSymbolic()``); its mass matrix, bias and
gravity terms and the CM kinematics are evaluated symbolically at symbolic q and v,
turned into SymPy, reduced by common-subexpression elimination and printed as a numba
function. That function, the muscles' kernel (:mod:`drake_jump.model.physics`, shared with
the Diagram) and a compiled Dormand-Prince integrator with exact take-off location
(:mod:`drake_jump.fast.integrator`) simulate a push-off in about a millisecond.

Two kinds of files are written to ``$DRAKE_JUMP_CACHE/compiled`` (default
``~/.cache/drake_jump``; see :mod:`drake_jump.util.cache`), so that a process compiles
nothing a process before it on the same machine compiled:

- ``skeleton_<key>.py``, the generated skeleton terms, named by a cheap fingerprint of
  the plant (:func:`plant_fingerprint`: the numeric plant's terms at fixed states, its
  body and joint names, the heel flag, this generator's source and the versions of
  the libraries), so a later process skips ``ToSymbolic()`` and the CSE; its last
  line is a checksum of the rest, and a file that fails it is generated again.
- ``jump_<hash>.py``, one module per skeleton and stimulation kernel
  (:func:`jump_module`): the skeleton terms, imports of the family's kernel functions
  and the right-hand side and integrator of :mod:`drake_jump.fast.integrator_template`,
  all plain module-level numba functions (:func:`drake_jump.model.numba_cache.jit`,
  whose machine code is cached by the content of the sources it is compiled from). The
  module's text records the versions and the hash of every source compiled into it
  (the kernels' and the integrator's modules and every package module they import), and
  the file's name is the hash of its text: a change to the muscles, the kernel or the
  template gives a new module, so that two copies of the package never share one.

Files are created atomically and never rewritten with the same content, so processes
that generate the same module at once (pool workers, test workers) are safe. The tests
check this path against the Diagram.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import threading
import types
from pathlib import Path

import numpy as np
import pydrake.symbolic as sym
from numba.core.dispatcher import Dispatcher
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable, JointIndex

from drake_jump.control.base import StimulationKernel
from drake_jump.util.cache import cache_folder, file_digest, source_closure, source_label, versions
from drake_jump.util.files import atomic_write_text

FUNCTION = "skeleton_terms"
"""Name of the generated function (see :func:`generate_skeleton_source`)."""


def generate_skeleton_source(plant: MultibodyPlant, heel: bool = True) -> str:
    """Python/numba source of ``skeleton_terms(q, v, heel_point, M, h, cm, jac, bias,
    heel)`` for ``plant``.

    The expressions are the plant's own: CalcMassMatrix, CalcBiasTerm,
    CalcGravityGeneralizedForces, CalcCenterOfMassPositionInWorld and the CM Jacobian
    and bias acceleration, evaluated on ``plant.ToSymbolic()``; for a point of the foot
    (``heel_point``: x, z in the foot frame, m) its height above the floor (``heel[0]``,
    m) and the vertical row of its translational Jacobian (``heel[1:]``, m/rad), from
    the symbolic plant's CalcPointsPositions and CalcJacobianTranslationalVelocity at a
    symbolic point. Without ``heel`` (a model without heel contact) the function has the
    same signature but leaves ``heel`` unwritten: its other expressions, and so their
    rounding, are then those of the skeleton alone.
    """
    # imported here: sympy takes 0.3 s to import, and only a new skeleton needs it
    import sympy
    from sympy.printing.pycode import PythonCodePrinter

    nq = plant.num_positions()
    sp = plant.ToSymbolic()
    ctx = sp.CreateDefaultContext()
    q = sym.MakeVectorVariable(nq, "q")
    v = sym.MakeVectorVariable(nq, "v")
    sp.SetPositions(ctx, q)
    sp.SetVelocities(ctx, v)
    world = sp.world_frame()
    mass_matrix = sp.CalcMassMatrix(ctx)
    gravity, coriolis = sp.CalcGravityGeneralizedForces(ctx), sp.CalcBiasTerm(ctx)
    h = [gravity[i] - coriolis[i] for i in range(nq)]
    cm = sp.CalcCenterOfMassPositionInWorld(ctx)
    jac = sp.CalcJacobianCenterOfMassTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, world, world
    )
    bias = sp.CalcBiasCenterOfMassTranslationalAcceleration(
        ctx, JacobianWrtVariable.kV, world, world
    )
    memo: dict = {}
    for i in range(nq):
        for var, name in ((q[i], f"q{i}"), (v[i], f"v{i}")):
            s = sympy.Symbol(name, real=True)
            memo[var.get_id()] = s
            memo[s] = var
    heel_targets: list[tuple[str, object]] = []
    if heel:
        foot = sp.GetBodyByName("foot").body_frame()
        point = sym.MakeVectorVariable(2, "heel")
        p_foot = np.array(
            [[sym.Expression(point[0])], [sym.Expression(0.0)], [sym.Expression(point[1])]]
        )
        p_world = sp.CalcPointsPositions(ctx, foot, p_foot, world)
        jac_heel = sp.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, foot, p_foot, world, world
        )
        heel_targets.append(("heel[0]", p_world[2, 0]))
        heel_targets += [(f"heel[{1 + i}]", jac_heel[2, i]) for i in range(nq)]
        for i, name in enumerate(("hx", "hz")):
            s = sympy.Symbol(name, real=True)
            memo[point[i].get_id()] = s
            memo[s] = point[i]
    targets: list[tuple[str, object]] = []
    for i in range(nq):
        for j in range(nq):
            targets.append((f"M[{i}, {j}]", mass_matrix[i, j]))
    targets += [(f"h[{i}]", h[i]) for i in range(nq)]
    targets += [("cm[0]", cm[0]), ("cm[1]", cm[2])]
    for row, axis in ((0, 0), (1, 2)):
        targets += [(f"jac[{row}, {i}]", jac[axis, i]) for i in range(nq)]
    targets += [("bias[0]", bias[0]), ("bias[1]", bias[2])]
    targets += heel_targets

    def to_sympy(e):
        if isinstance(e, sym.Expression):
            return sympy.sympify(sym.to_sympy(e, memo=memo))
        return sympy.Float(float(e))

    exprs = [to_sympy(e) for _, e in targets]
    replacements, reduced = sympy.cse(exprs, symbols=sympy.numbered_symbols("t"))
    printer = PythonCodePrinter({"fully_qualified_modules": True})
    lines = [
        '"""Generated by drake_jump.fast.compiled from a MultibodyPlant: do not edit."""',
        "import math",
        "",
        "from drake_jump.model.numba_cache import jit",
        "",
        "",
        "@jit",
        f"def {FUNCTION}(q, v, heel_point, M, h, cm, jac, bias, heel):",
    ]
    lines += [f"    q{i} = q[{i}]" for i in range(nq)]
    lines += [f"    v{i} = v[{i}]" for i in range(nq)]
    if heel:
        lines += ["    hx = heel_point[0]", "    hz = heel_point[1]"]
    lines += [f"    {s} = {printer.doprint(e)}" for s, e in replacements]
    lines += [
        f"    {name} = {printer.doprint(e)}" for (name, _), e in zip(targets, reduced, strict=True)
    ]
    return "\n".join(lines) + "\n"


GENERATOR = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
"""Hash of this file: a change to the generator invalidates every cached skeleton."""
TEMPLATE = Path(__file__).with_name("integrator_template.py")
"""The right-hand side and integrator copied into every generated module."""
BINDINGS = ("# <bindings>\n", "# </bindings>\n")
"""The markers of the template's block that a generated module replaces."""
CHECKSUM = "# sha256 "
"""The last line of a cached skeleton source: the hash of the text before it."""

_FINGERPRINT_STATES = (
    (np.array([0.31, -0.47, 0.83, -1.21]), np.array([0.7, -1.3, 2.1, -0.4])),
    (np.array([-0.12, 0.95, -0.38, 0.56]), np.array([-2.2, 0.3, -0.9, 1.7])),
    (np.array([0.05, 0.21, -1.4, 1.05]), np.array([0.0, 0.0, 0.0, 0.0])),
)
"""(q, v) at which :func:`plant_fingerprint` evaluates the numeric plant."""
_FINGERPRINT_HEEL_POINT = np.array([[-0.043], [0.0], [-0.021]])
"""A point of the foot frame (m) whose position and Jacobian enter the fingerprint."""


def cache_directory() -> Path:
    """Folder of the generated modules (``$DRAKE_JUMP_CACHE/compiled``, see
    :mod:`drake_jump.util.cache`)."""
    return cache_folder("compiled")


def plant_fingerprint(plant: MultibodyPlant, heel: bool = True) -> str:
    """A key of the skeleton source :func:`generate_skeleton_source` gives for ``plant``,
    without generating it (a few milliseconds instead of seconds).

    It hashes what the generated expressions are made of: the numeric plant's mass
    matrix, bias and gravity terms, CM position, CM Jacobian and bias acceleration (and
    with ``heel`` a foot point's position and Jacobian) at fixed states, bit for bit;
    the names of its bodies and joints and its numbers of positions and velocities;
    ``heel``; the generator's own source (:data:`GENERATOR`) and the versions of pydrake
    and SymPy, which print the expressions.
    """
    nq = plant.num_positions()
    ctx = plant.CreateDefaultContext()
    world = plant.world_frame()
    values: list[np.ndarray] = []
    for q, v in _FINGERPRINT_STATES:
        plant.SetPositions(ctx, np.resize(q, nq))
        plant.SetVelocities(ctx, np.resize(v, plant.num_velocities()))
        values += [
            plant.CalcMassMatrix(ctx),
            plant.CalcBiasTerm(ctx),
            plant.CalcGravityGeneralizedForces(ctx),
            plant.CalcCenterOfMassPositionInWorld(ctx),
            plant.CalcJacobianCenterOfMassTranslationalVelocity(
                ctx, JacobianWrtVariable.kV, world, world
            ),
            plant.CalcBiasCenterOfMassTranslationalAcceleration(
                ctx, JacobianWrtVariable.kV, world, world
            ),
        ]
        if heel:
            foot = plant.GetBodyByName("foot").body_frame()
            values += [
                plant.CalcPointsPositions(ctx, foot, _FINGERPRINT_HEEL_POINT, world),
                plant.CalcJacobianTranslationalVelocity(
                    ctx, JacobianWrtVariable.kV, foot, _FINGERPRINT_HEEL_POINT, world, world
                ),
            ]
    bodies = [plant.get_body(BodyIndex(i)).name() for i in range(plant.num_bodies())]
    joints = [
        f"{j.name()}:{j.type_name()}"
        for j in (plant.get_joint(JointIndex(i)) for i in range(plant.num_joints()))
    ]
    h = hashlib.sha256()
    for part in (
        GENERATOR,
        versions(),
        f"heel={bool(heel)} nq={nq} nv={plant.num_velocities()}",
        ",".join(bodies),
        ",".join(joints),
    ):
        h.update(part.encode() + b"\0")
    for value in values:
        h.update(np.ascontiguousarray(value, dtype=float).tobytes())
    return h.hexdigest()


def _checked(text: str) -> str | None:
    """The source of a cached skeleton file's text, None if its checksum fails."""
    body, sep, tail = text.rpartition(CHECKSUM)
    if not sep or not body.endswith("\n") or tail.strip() != _sha(body):
        return None
    return body


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _create(path: Path, text: str) -> None:
    """Make ``path`` hold ``text``: a missing file is created atomically (a temporary
    file hard-linked into place, so of processes doing this at once one wins and the
    others keep its file); a file with other content (corrupt) is replaced atomically.
    A file that already holds ``text`` is left alone (another process may be importing
    it)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        tmp.write_text(text)
        try:
            os.link(tmp, path)
            return
        except FileExistsError:
            pass
        except OSError:  # no hard links here: fall back to a rename
            if not path.exists():
                os.replace(tmp, path)
                return
    finally:
        tmp.unlink(missing_ok=True)
    try:
        if path.read_text() == text:
            return
    except (OSError, UnicodeDecodeError):
        pass
    atomic_write_text(path, text)


def skeleton_source(plant: MultibodyPlant, heel: bool = True) -> tuple[str, Path]:
    """The source :func:`generate_skeleton_source` gives for ``plant`` and the cached
    file holding it; generated only when the file of its :func:`plant_fingerprint` is
    missing or fails its checksum."""
    path = cache_directory() / f"skeleton_{plant_fingerprint(plant, heel)[:24]}.py"
    try:
        source = _checked(path.read_text())
    except (OSError, UnicodeDecodeError):
        source = None
    if source is None:
        source = generate_skeleton_source(plant, heel=heel)
        _create(path, source + CHECKSUM + _sha(source) + "\n")
    return source, path


_LOADED: dict[Path, types.ModuleType] = {}


def _import(path: Path) -> types.ModuleType:
    """Import the generated module at ``path`` (once per process)."""
    if path not in _LOADED:
        name = f"drake_jump_generated_{path.stem}"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        _LOADED[path] = module
    return _LOADED[path]


def load_skeleton_terms(plant: MultibodyPlant, heel: bool = True):
    """The compiled ``skeleton_terms`` of ``plant`` alone (generated and written once per
    machine, imported once per process); see :func:`generate_skeleton_source` for
    ``heel``."""
    _, path = skeleton_source(plant, heel=heel)
    return getattr(_import(path), FUNCTION)


def _module_level(function, role: str) -> tuple[str, str]:
    """(module, name) by which a kernel's compiled ``function`` is imported."""
    py_func = getattr(function, "py_func", None)
    if not isinstance(function, Dispatcher) or py_func is None:
        raise TypeError(f"kernel {role}: a numba function is needed, got {function!r}")
    module, name = py_func.__module__, py_func.__name__
    if getattr(sys.modules.get(module), name, None) is not function:
        raise TypeError(
            f"kernel {role}: {module}.{name} must be a module-level numba function "
            "(the generated integrator imports it by name)"
        )
    return module, name


def jump_source(skeleton: str, kernel: StimulationKernel) -> str:
    """Source of the generated module of the skeleton terms ``skeleton``
    (:func:`generate_skeleton_source`) and the family ``kernel``: ``skeleton_terms``,
    ``rhs``, ``dopri_step`` and ``integrate``, see :mod:`drake_jump.fast.integrator_template`."""
    template = TEMPLATE.read_text()
    start, end = (template.index(marker) for marker in BINDINGS)
    stim_module, stim_name = _module_level(kernel.stimulation, "stimulation")
    seg_module, seg_name = _module_level(kernel.segment, "segment")
    function = skeleton[skeleton.index("@jit") :]
    sources = [
        Path(sys.modules[name].__file__)
        for name in (stim_module, seg_module, "drake_jump.fast.integrator")
    ] + [TEMPLATE, Path(__file__)]
    files = sorted({f for source in sources for f in source_closure(source)})
    record = [f"# {versions()}"] + [f"# {source_label(f)} sha256 {file_digest(f)}" for f in files]
    bindings = [
        "# generated by drake_jump.fast.codegen: do not edit. The sources compiled in and",
        "# the versions they are compiled with (the hash of this text names the module):",
        *record,
        "",
        f"from {stim_module} import {stim_name} as stimulation",
        f"from {seg_module} import {seg_name} as segment",
        "",
        "",
        function.rstrip("\n"),
        "",
        "",
    ]
    return template[:start] + "\n".join(bindings) + template[end + len(BINDINGS[1]) :]


def jump_module(plant: MultibodyPlant, heel: bool, kernel: StimulationKernel) -> types.ModuleType:
    """The generated module of ``plant``'s skeleton terms (see
    :func:`generate_skeleton_source` for ``heel``) and the stimulation family
    ``kernel``: ``integrate(y0, args, breakpoints, max_time, rtol, atol, scale)``
    integrates from t = 0 until the vertical ground force falls to zero or
    ``max_time`` and returns (outcome code, t, y, vertical force, number of RHS
    evaluations); ``args`` is a :class:`~drake_jump.fast.integrator.RhsArgs`, whose
    ``lowest_cm`` then holds the lowest CM height of the accepted steps.
    ``skeleton_terms`` is the skeleton's. Written once per machine, compiled once per
    machine (numba's cache), imported once per process."""
    skeleton, _ = skeleton_source(plant, heel=heel)
    text = jump_source(skeleton, kernel)
    path = cache_directory() / f"jump_{_sha(text)[:24]}.py"
    if path not in _LOADED:
        _create(path, text)
    return _import(path)
