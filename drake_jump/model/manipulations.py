"""Manipulations of the musculoskeletal model: one line each, composable, recorded.

A manipulation is a string, one line of a study file or one ``--manipulation`` of the
command line. :func:`apply_manipulations` applies a list of them to a *copy* of a
:class:`~drake_jump.model.params.ModelParameters` (the caller's set is never changed) and
returns the new parameters, the condition's :class:`ConditionSettings` (start posture
and STIM ramp rate) and the normalised strings, which go into the Model's
``manipulations`` and from there into the provenance of every result.

=====================================  ==============================================
``strengthen:MUSCLES:FACTOR``          F_max of the named MTCs times FACTOR (> 0). SE
                                       and PE stiffness follow F_max (docs/model.md 2.2:
                                       both are defined relative to F_max).
``tendon-compliance:MUSCLES:FACTOR``   SE strain at F_max times FACTOR (> 0), so k_SE
                                       is divided by FACTOR^2.
``monoarticular-gas``                  GAS's knee terms of l_OI frozen at their value
                                       in the start posture: knee coefficients
                                       [a0 + a1 x0 + a2 x0^2, 0, 0], x0 the knee
                                       geometry angle (rad) there. GAS then spans the
                                       ankle only; its l_OI at the start is unchanged.
``posture:NAME``                       start from a named posture of the set.
``posture:P1,P2,P3,P4``                start from explicit absolute segment angles
                                       phi1..phi4 (rad, docs/model.md section 1).
``posture:depth=D``                    start from the squat-depth posture D (> 0) of
                                       :mod:`drake_jump.model.posture`: the default
                                       posture's joint flexion times D, balanced on
                                       the toe.
``ramp-rate:R``                        STIM rises at R (1/s, > 0, or ``inf``) after
                                       the switch instead of instantly (a control
                                       setting, not a parameter).
``one-leg``                            one leg pushes off, see :func:`one_leg`.
``set:DOTTED.PATH=VALUE``              any field of the YAML schema, e.g.
                                       ``set:muscles.VAS.max_isometric_force=10000``,
                                       ``set:default_posture=original``; list entries
                                       by index (``...mtc_length.knee.1=0``); segment
                                       mass/inertia as ``segments.hat.mass``; a
                                       boolean as true/false, yes/no or 1/0
                                       (``set:heel_contact.enabled=true``).
``scale:DOTTED.PATH=FACTOR``           a numeric field (or every number of a list)
                                       times FACTOR, e.g.
                                       ``scale:activation.rate_constant=0.5``.
=====================================  ==============================================

MUSCLES is a comma-separated list of :data:`~drake_jump.model.params.MUSCLE_NAMES` or
``ALL``. ``set``/``scale`` go through ``to_dict() -> edit -> parameters_from_dict`` so
that every value is validated as if read from a parameter file.

**Order semantics.** Manipulations of the parameters (``strengthen``,
``tendon-compliance``, ``one-leg``, ``set``, ``scale``) apply in the order given, each
to the result of the ones before (order matters only where two touch the same field,
e.g. ``set:`` of an F_max then ``strengthen`` of it). Then the start posture is chosen
(``posture:``; a ``depth=`` posture is balanced with the masses of the manipulated
set), and only then is ``monoarticular-gas`` applied, so GAS is always frozen at the
condition's actual start posture, wherever the string stands in the list. The
normalised strings are returned in this effective order. ``posture``, ``ramp-rate``,
``one-leg`` and ``monoarticular-gas`` may each appear at most once.

A chosen posture becomes the default posture of the returned set (explicit angles are
stored under the posture name ``explicit``, a depth posture under ``depth=D``), so the
Model's equilibrium, the parameters recorded with each result and
:attr:`ConditionSettings.posture` all agree.

Errors: a malformed string (unknown manipulation, unknown muscle, bad number, unknown
parameter path, unknown posture) raises :class:`~drake_jump.util.errors.InputError` whose
one-line message names the manipulation string; a manipulation that makes the set
non-physical raises :class:`~drake_jump.util.errors.ParameterError` naming it; a start
posture without static equilibrium raises :class:`~drake_jump.util.errors.EquilibriumError`
from :meth:`AppliedManipulations.model` (with ``check_equilibrium=True``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from drake_jump.model.parameter_paths import (
    editable_dict,
    format_number,
    is_number,
    locate,
    rebuild,
    scaled,
    typed_like,
)
from drake_jump.model.params import (
    JOINT_NAMES,
    MUSCLE_NAMES,
    SEGMENT_NAMES,
    ModelParameters,
    SegmentOverride,
)
from drake_jump.model.posture import segment_mass_properties, squat_depth_posture
from drake_jump.model.skeleton import geometry_angles, posture_to_positions
from drake_jump.util import checks
from drake_jump.util.errors import InputError, ParameterError

ALL_MUSCLES = "ALL"
"""The word that selects all six MTCs in a MUSCLES list."""

LEG_SEGMENTS: tuple[str, ...] = tuple(s for s in SEGMENT_NAMES if s != "hat")
"""The segments of the (lumped) legs: foot, shank, thigh."""

TRUNK_SEGMENT = "hat"
"""The segment that carries the other leg in ``one-leg``."""

EXPLICIT_POSTURE = "explicit"
"""Posture name under which ``posture:P1,P2,P3,P4`` stores its angles."""

MANIPULATION_KINDS: tuple[str, ...] = (
    "strengthen",
    "tendon-compliance",
    "monoarticular-gas",
    "posture",
    "ramp-rate",
    "one-leg",
    "set",
    "scale",
)
"""Every manipulation keyword, in the order of the module docstring."""

# phases of application (see the module docstring)
_PARAMETERS, _POSTURE, _GEOMETRY, _CONTROL = range(4)
_ONCE = ("posture", "ramp-rate", "one-leg", "monoarticular-gas")


# ============================================================================ results


@dataclass(frozen=True)
class ConditionSettings:
    """What a condition sets besides the parameters: start posture and STIM ramp."""

    posture_name: str
    """Name of the start posture in the manipulated set (its default posture)."""
    posture: tuple[float, float, float, float]
    """Start posture: absolute segment angles phi1..phi4, rad."""
    ramp_rate: float = math.inf
    """STIM rise rate after each switch, 1/s; ``inf`` = instant (the reference)."""

    def simulate_options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`drake_jump.sim.simulation.simulate` for this condition."""
        return {"posture": self.posture_name, "ramp_rate": self.ramp_rate}


class AppliedManipulations(NamedTuple):
    """The result of :func:`apply_manipulations`; unpacks as (parameters, settings, strings)."""

    parameters: ModelParameters
    """The manipulated copy of the parameter set."""
    settings: ConditionSettings
    manipulations: tuple[str, ...]
    """Normalised manipulation strings in effective order (what was applied)."""


# ============================================================================ parsing


def _number(text: str, what: str, manipulation: str, *, positive: bool = True) -> float:
    try:
        value = float(text.strip())
    except ValueError:
        raise InputError(
            f"manipulation {manipulation!r}: {what} {text!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise InputError(f"manipulation {manipulation!r}: {what} must be finite, got {text!r}")
    if positive and value <= 0:
        raise InputError(f"manipulation {manipulation!r}: {what} must be > 0, got {text!r}")
    return value


def _muscles(text: str, manipulation: str) -> tuple[str, ...] | None:
    """Muscle names in MUSCLE_NAMES order, or None for ALL."""
    names = [n.strip() for n in text.split(",")]
    if names == [ALL_MUSCLES]:
        return None
    out = set()
    for n in names:
        if n == ALL_MUSCLES:
            raise InputError(f"manipulation {manipulation!r}: ALL cannot be combined with names")
        if n not in MUSCLE_NAMES:
            raise InputError(
                f"manipulation {manipulation!r}: unknown muscle {n!r} "
                f"(use {', '.join(MUSCLE_NAMES)} or ALL)"
            )
        out.add(n)
    return tuple(m for m in MUSCLE_NAMES if m in out)


@dataclass(frozen=True)
class Manipulation:
    """A parsed manipulation. Subclasses apply it to parameters or to the settings."""

    kind: str = dataclasses.field(init=False, default="")
    phase: int = dataclasses.field(init=False, default=_PARAMETERS)
    given: str = dataclasses.field(default="", compare=False, repr=False, kw_only=True)
    """The string as written (named in error messages); empty when built in code."""

    @property
    def text(self) -> str:
        """The normalised string (reads back as the same manipulation)."""
        raise NotImplementedError

    @property
    def label(self) -> str:
        """The string as written, else the normalised one: what error messages name."""
        return self.given or self.text

    def check(self, parameters: ModelParameters) -> None:
        """Raise InputError if the manipulation cannot refer to ``parameters`` (no plant)."""

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        """A manipulated copy of ``parameters`` (the argument is never changed)."""
        return parameters

    def _fail(self, message: str) -> InputError:
        return InputError(f"manipulation {self.label!r}: {message}")


@dataclass(frozen=True)
class _MuscleFactor(Manipulation):
    muscles: tuple[str, ...] | None = None
    """Selected MTCs in MUSCLE_NAMES order; None = ALL."""
    factor: float = 1.0

    @property
    def selected(self) -> tuple[str, ...]:
        return MUSCLE_NAMES if self.muscles is None else self.muscles

    @property
    def text(self) -> str:
        names = ALL_MUSCLES if self.muscles is None else ",".join(self.muscles)
        return f"{self.kind}:{names}:{format_number(self.factor)}"


@dataclass(frozen=True)
class Strengthen(_MuscleFactor):
    """``strengthen:MUSCLES:FACTOR``: F_max (N) of the named MTCs times FACTOR."""

    kind: str = dataclasses.field(init=False, default="strengthen")

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        for name in self.selected:
            force = parameters.muscle(name).max_isometric_force * self.factor
            parameters = parameters.with_muscle(name, max_isometric_force=force)
        return parameters


@dataclass(frozen=True)
class TendonCompliance(_MuscleFactor):
    """``tendon-compliance:MUSCLES:FACTOR``: SE strain at F_max of the named MTCs times FACTOR."""

    kind: str = dataclasses.field(init=False, default="tendon-compliance")

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        for name in self.selected:
            strain = parameters.muscle(name).tendon_strain_at_max_force * self.factor
            parameters = parameters.with_muscle(name, tendon_strain_at_max_force=strain)
        return parameters


@dataclass(frozen=True)
class MonoarticularGas(Manipulation):
    """``monoarticular-gas``: GAS's knee terms of l_OI frozen at the start posture."""

    kind: str = dataclasses.field(init=False, default="monoarticular-gas")
    phase: int = dataclasses.field(init=False, default=_GEOMETRY)

    @property
    def text(self) -> str:
        return self.kind

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        return freeze_joint_terms(parameters, "GAS", "knee", parameters.posture())


@dataclass(frozen=True)
class Posture(Manipulation):
    """``posture:NAME``, ``posture:P1,P2,P3,P4`` (rad) or ``posture:depth=D``."""

    kind: str = dataclasses.field(init=False, default="posture")
    phase: int = dataclasses.field(init=False, default=_POSTURE)
    name: str | None = None
    angles: tuple[float, float, float, float] | None = None
    depth: float | None = None

    @property
    def text(self) -> str:
        if self.name is not None:
            return f"posture:{self.name}"
        if self.angles is not None:
            return "posture:" + ",".join(format_number(a) for a in self.angles)
        return f"posture:depth={format_number(self.depth)}"

    @property
    def posture_key(self) -> str:
        """Name of the posture in the manipulated set."""
        if self.name is not None:
            return self.name
        if self.angles is not None:
            return EXPLICIT_POSTURE
        return f"depth={format_number(self.depth)}"

    def check(self, parameters: ModelParameters) -> None:
        if self.name is not None and self.name not in parameters.postures:
            known = ", ".join(sorted(parameters.postures))
            raise self._fail(f"unknown posture {self.name!r}: this set has {known}")

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        self.check(parameters)
        if self.name is not None:
            return dataclasses.replace(parameters, default_posture=self.name)
        if self.angles is not None:
            phi = self.angles
        else:
            phi = squat_depth_posture(parameters, self.depth)
        postures = dict(parameters.postures)
        postures[self.posture_key] = tuple(float(a) for a in phi)
        return dataclasses.replace(parameters, postures=postures, default_posture=self.posture_key)


@dataclass(frozen=True)
class RampRate(Manipulation):
    """``ramp-rate:R``: STIM rises at R (1/s) after each switch (a control setting)."""

    kind: str = dataclasses.field(init=False, default="ramp-rate")
    phase: int = dataclasses.field(init=False, default=_CONTROL)
    rate: float = math.inf

    @property
    def text(self) -> str:
        return f"ramp-rate:{format_number(self.rate)}"


@dataclass(frozen=True)
class OneLeg(Manipulation):
    """``one-leg``: one leg pushes off; see :func:`one_leg`."""

    kind: str = dataclasses.field(init=False, default="one-leg")

    @property
    def text(self) -> str:
        return self.kind

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        return one_leg(parameters)


@dataclass(frozen=True)
class SetParameter(Manipulation):
    """``set:DOTTED.PATH=VALUE``: one field of the YAML schema replaced."""

    kind: str = dataclasses.field(init=False, default="set")
    path: tuple[str, ...] = ()
    value: Any = None
    value_text: str = ""

    @property
    def text(self) -> str:
        return f"set:{'.'.join(self.path)}={self.value_text}"

    def check(self, parameters: ModelParameters) -> None:
        self._edit(parameters)

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        return rebuild(parameters, self._edit(parameters), self.label)

    def _edit(self, parameters: ModelParameters) -> dict[str, Any]:
        # the current value only gives the type, so a segment needs no plant
        data = editable_dict(parameters, self.path, with_plant=False)
        container, key, old = locate(data, self.path, self.label)
        container[key] = typed_like(old, self.value, self.label, self.path, self.value_text)
        return data


@dataclass(frozen=True)
class ScaleParameter(Manipulation):
    """``scale:DOTTED.PATH=FACTOR``: a numeric field (or each number of a list) times FACTOR."""

    kind: str = dataclasses.field(init=False, default="scale")
    path: tuple[str, ...] = ()
    factor: float = 1.0

    @property
    def text(self) -> str:
        return f"scale:{'.'.join(self.path)}={format_number(self.factor)}"

    def check(self, parameters: ModelParameters) -> None:
        self._edit(parameters, with_plant=False)

    def apply(self, parameters: ModelParameters) -> ModelParameters:
        return rebuild(parameters, self._edit(parameters, with_plant=True), self.label)

    def _edit(self, parameters: ModelParameters, with_plant: bool) -> dict[str, Any]:
        data = editable_dict(parameters, self.path, with_plant=with_plant)
        container, key, old = locate(data, self.path, self.label)
        container[key] = scaled(old, self.factor, self.label, self.path)
        return data


def parse_manipulation(text: str | Manipulation) -> Manipulation:
    """Parse one manipulation string (syntax only; see :func:`check_manipulations`).

    Raises InputError naming the string for an unknown manipulation, an unknown muscle
    or a bad number.
    """
    if isinstance(text, Manipulation):
        return text
    manipulation = _parse(text)
    return dataclasses.replace(manipulation, given=text.strip())


def _parse(text: str) -> Manipulation:
    if not isinstance(text, str):
        raise InputError(f"manipulation {text!r}: expected a string such as 'strengthen:VAS:1.2'")
    raw = text.strip()
    kind, sep, arg = raw.partition(":")
    kind = kind.strip()
    arg = arg.strip()
    if kind not in MANIPULATION_KINDS:
        raise InputError(
            f"manipulation {raw!r}: unknown manipulation {kind!r} "
            f"(one of {', '.join(MANIPULATION_KINDS)})"
        )
    if kind in ("monoarticular-gas", "one-leg"):
        if sep:
            raise InputError(f"manipulation {raw!r}: {kind} takes no argument")
        return MonoarticularGas() if kind == "monoarticular-gas" else OneLeg()
    if not arg:
        raise InputError(f"manipulation {raw!r}: {kind} needs an argument after ':'")
    if kind in ("strengthen", "tendon-compliance"):
        muscles, sep2, factor = arg.rpartition(":")
        if not sep2 or not muscles.strip():
            raise InputError(f"manipulation {raw!r}: expected {kind}:MUSCLES:FACTOR")
        cls = Strengthen if kind == "strengthen" else TendonCompliance
        return cls(muscles=_muscles(muscles, raw), factor=_number(factor, "factor", raw))
    if kind == "posture":
        return _parse_posture(arg, raw)
    if kind == "ramp-rate":
        try:
            rate = checks.rate(arg)
        except InputError as err:
            raise InputError(f"manipulation {raw!r}: {err}") from None
        return RampRate(rate=rate)
    # set / scale
    path_text, sep2, value = arg.partition("=")
    if not sep2:
        what = "VALUE" if kind == "set" else "FACTOR"
        raise InputError(f"manipulation {raw!r}: expected {kind}:DOTTED.PATH={what}")
    path = tuple(p.strip() for p in path_text.strip().split("."))
    if not all(path):
        raise InputError(f"manipulation {raw!r}: malformed parameter path {path_text.strip()!r}")
    value = value.strip()
    if kind == "scale":
        return ScaleParameter(path=path, factor=_number(value, "factor", raw, positive=False))
    if not value:
        raise InputError(f"manipulation {raw!r}: no value after '='")
    parsed = _parse_value(value, raw)
    text = format_number(parsed) if is_number(parsed) else value
    return SetParameter(path=path, value=parsed, value_text=text)


def _parse_posture(arg: str, raw: str) -> Posture:
    if arg.startswith("depth="):
        return Posture(depth=_number(arg[len("depth=") :], "squat depth", raw))
    if "," in arg:
        parts = arg.split(",")
        if len(parts) != 4:
            raise InputError(
                f"manipulation {raw!r}: expected 4 segment angles phi1..phi4 (rad), "
                f"got {len(parts)}"
            )
        angles = tuple(_number(p, "segment angle", raw, positive=False) for p in parts)
        return Posture(angles=angles)
    try:
        float(arg)
    except ValueError:
        return Posture(name=arg)
    raise InputError(f"manipulation {raw!r}: expected a posture name, 4 angles or depth=D")


def _parse_value(text: str, raw: str) -> Any:
    """A number, else a YAML scalar or list (``[0.05, 0, 0]``, ``original``); the
    entries of a list that read as numbers (``1e-3``, ``nan``) are numbers."""
    try:
        return float(text)
    except ValueError:
        pass
    import yaml

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        raise InputError(f"manipulation {raw!r}: cannot read the value {text!r}") from None
    if isinstance(value, list):
        # YAML 1.1 reads 1e-3 (no decimal point), nan and inf as text: numbers, as above
        value = [_list_item(v) for v in value]
    return value


def _list_item(value: Any) -> Any:
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    return value


def check_manipulations(
    parameters: ModelParameters, manipulations: Iterable[str | Manipulation]
) -> tuple[Manipulation, ...]:
    """Parse every string and check it against ``parameters`` without building a plant.

    Catches what a study loader must reject before anything runs: unknown
    manipulations, muscles, postures or parameter paths, bad numbers, and repeats of
    the manipulations allowed once. Returns the parsed manipulations in the given order.
    """
    parsed = tuple(parse_manipulation(m) for m in manipulations)
    seen: dict[str, str] = {}
    for m in parsed:
        if m.kind in _ONCE:
            if m.kind in seen:
                raise InputError(
                    f"manipulation {m.label!r}: {m.kind} given twice (also {seen[m.kind]!r})"
                )
            seen[m.kind] = m.label
        m.check(parameters)
    return parsed


def apply_manipulations(
    parameters: ModelParameters, manipulations: Iterable[str | Manipulation] = ()
) -> AppliedManipulations:
    """Apply manipulation strings to a copy of ``parameters`` (order: module docstring).

    Returns (parameters, settings, normalised strings in effective order). Raises
    InputError for malformed strings and ParameterError (naming the manipulation) when
    the result is not a valid parameter set.
    """
    parsed = check_manipulations(parameters, manipulations)
    ordered = sorted(parsed, key=lambda m: m.phase)  # stable: given order within a phase
    out = copy.deepcopy(parameters)  # a copy even when nothing changes: its dicts are not shared
    ramp_rate = math.inf
    for m in ordered:
        if isinstance(m, RampRate):
            ramp_rate = m.rate
            continue
        try:
            out = m.apply(out)
        except (ParameterError, InputError) as err:
            message = str(err)
            if not message.startswith("manipulation "):
                message = f"manipulation {m.label!r}: {message}"
            raise type(err)(message) from None
    settings = ConditionSettings(
        posture_name=out.default_posture, posture=out.posture(), ramp_rate=ramp_rate
    )
    return AppliedManipulations(out, settings, tuple(m.text for m in ordered))


def normalise_manipulations(manipulations: Iterable[str | Manipulation]) -> tuple[str, ...]:
    """The normalised strings of ``manipulations``, in the given order (syntax check only)."""
    return tuple(parse_manipulation(m).text for m in manipulations)


# ============================================================================ GAS, one leg


def freeze_joint_terms(
    parameters: ModelParameters, muscle: str, joint: str, posture_phi: Sequence[float]
) -> ModelParameters:
    """A copy in which ``muscle``'s l_OI terms of ``joint`` are constant at ``posture_phi``.

    The coefficients (a0 m, a1 m/rad, a2 m/rad^2) become (a0 + a1 x0 + a2 x0^2, 0, 0)
    with x0 the geometry angle (rad) of ``joint`` in the posture (absolute segment
    angles phi1..phi4, rad): l_OI is unchanged there and no longer depends on that
    joint, so the MTC exerts no moment about it.
    """

    x0 = float(geometry_angles(posture_to_positions(posture_phi))[JOINT_NAMES.index(joint)])
    old = parameters.muscle(muscle).mtc_length
    a0, a1, a2 = old[joint]
    lengths = dict(old)
    lengths[joint] = (a0 + a1 * x0 + a2 * x0 * x0, 0.0, 0.0)
    return parameters.with_muscle(muscle, mtc_length=lengths)


def one_leg(parameters: ModelParameters) -> ModelParameters:
    """A copy in which one leg pushes off and the other is carried by the HAT.

    The model lumps both legs (docs/model.md section 1), so: every MTC's F_max is halved (its
    SE and PE stiffness follow); foot, shank and thigh keep half their mass and half
    their inertia about their CM (same lengths and CM positions); the HAT carries the
    other leg, i.e. its mass grows by half the leg mass, so the total mass is unchanged.
    A segment override cannot move the HAT's CM, so the carried mass is taken to sit
    at the HAT's CM with the HAT's own radius of gyration: its inertia about its CM
    scales with its mass, I_HAT (m_HAT + m_leg/2) / m_HAT. (That adds about 0.9 kg m^2
    in the revised set, close to the inertia of a 13 kg, 0.9 m rod about its centre,
    i.e. of the carried leg about its own CM.) Masses and inertias are read from the
    plant, so earlier overrides are respected.

    The heavier HAT moves the whole-body CM: in the revised squat it ends 6 mm in front
    of the toe, so that posture is no longer balanced on the toe hinge; combine with
    ``posture:depth=1`` for the squat re-balanced with the one-leg masses.
    """
    props = segment_mass_properties(parameters)
    segments = dict(parameters.segments)
    carried = 0.0
    for seg in LEG_SEGMENTS:
        mass, inertia = props[seg]
        segments[seg] = SegmentOverride(mass=0.5 * mass, inertia=0.5 * inertia)
        carried += 0.5 * mass
    mass, inertia = props[TRUNK_SEGMENT]
    segments[TRUNK_SEGMENT] = SegmentOverride(
        mass=mass + carried, inertia=inertia * (mass + carried) / mass
    )
    muscles = tuple(
        dataclasses.replace(m, max_isometric_force=0.5 * m.max_isometric_force)
        for m in parameters.muscles
    )
    return dataclasses.replace(parameters, muscles=muscles, segments=segments)


def posture_manipulation(posture_phi: Sequence[float]) -> str:
    """The ``posture:P1,P2,P3,P4`` string of explicit segment angles (rad)."""
    return Posture(angles=tuple(float(a) for a in posture_phi)).text
