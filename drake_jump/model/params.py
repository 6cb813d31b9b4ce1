"""Model parameters: typed, validated dataclasses loaded strictly from YAML.

The schema is that of ``sdf/revised.yaml``; every field below names its unit, its
domain and the symbol of docs/model.md / van Soest & Bobbert (1993). A parameter set is
chosen by name (``revised``, the default, or ``original``) or by the path of a user's
own YAML file in the same schema. Unknown or missing keys, values of the wrong type,
non-finite or non-physical values raise :class:`~drake_jump.util.errors.ParameterError`
naming the key and the file; so does a ``skeleton`` that is not an SDF file of the four
segments and their hinges (:func:`skeleton_file`, checked when the set is loaded).
"""

from __future__ import annotations

import dataclasses
import math
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from drake_jump.model.resources import MAX_FILE_BYTES, check_skeleton, model_directory
from drake_jump.util.checks import MUSCLES
from drake_jump.util.errors import ParameterError

MUSCLE_NAMES: tuple[str, ...] = MUSCLES
"""The six MTCs, in the order used by every array of the package."""

JOINT_NAMES: tuple[str, ...] = ("ankle", "knee", "hip")
"""The muscle-spanned joints, in the order of the geometry angles."""

SEGMENT_NAMES: tuple[str, ...] = ("foot", "shank", "thigh", "hat")
"""The four segments, from the ground up."""

SKELETON_JOINTS: tuple[tuple[str, str, str], ...] = (
    ("toe", "world", "foot"),
    ("ankle", "foot", "shank"),
    ("knee", "shank", "thigh"),
    ("hip", "thigh", "hat"),
)
"""The hinges of the skeleton SDF (name, parent link, child link), from the ground up."""

BUILTIN_SETS: tuple[str, ...] = ("revised", "original")


def _finite(value: Any, where: str) -> float:
    if isinstance(value, str) and _reads_as_number(value):
        # YAML 1.1 reads 1e4 (no decimal point) and quoted numbers as text
        raise ParameterError(
            f"{where}: expected a number, got the text {value!r} (write numbers unquoted "
            f"and exponents with a decimal point, e.g. 1.0e4)"
        )
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where}: expected a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the floats
        raise ParameterError(
            f"{where}: must be finite, got an integer too large for a float"
        ) from None
    if not math.isfinite(value):
        raise ParameterError(f"{where}: must be finite, got {value!r}")
    return value


def _reads_as_number(text: str) -> bool:
    """A text that is a finite number, such as YAML's reading of 1e4."""
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _positive(value: Any, where: str) -> float:
    value = _finite(value, where)
    if value <= 0.0:
        raise ParameterError(f"{where}: must be > 0, got {value!r}")
    return value


def _in_range(value: Any, where: str, low: float, high: float) -> float:
    value = _finite(value, where)
    if not low < value < high:
        raise ParameterError(f"{where}: must lie in ({low}, {high}), got {value!r}")
    return value


@dataclass(frozen=True)
class ParameterRange:
    """The physical range of one parameter: a value outside [low, high] is refused at
    load (and by every manipulation, which builds its set anew)."""

    key: str
    """The key in the YAML schema; ``muscles.*`` stands for each of the six MTCs."""
    low: float
    high: float
    unit: str
    reason: str
    """Where the range comes from (the value of the shipped sets is well inside it)."""


PARAMETER_RANGES: tuple[ParameterRange, ...] = (
    # excitation dynamics (Hatze 1977; docs/model.md 2.4)
    ParameterRange(
        "activation.rate_constant",
        0.5,
        1000.0,
        "1/s",
        "Hatze's m: calcium time constant 1/m from 1 ms to 2 s, around the model's "
        "11.25 s^-1 (89 ms); faster makes the ODE stiff beyond any jump's step budget",
    ),
    ParameterRange(
        "activation.max_calcium",
        1e-7,
        1e-2,
        "mol/l",
        "c: free Ca2+ at full stimulation, 1.373e-4 mol/l in the model; 0.1 umol/l to "
        "10 mmol/l spans every physiological concentration",
    ),
    ParameterRange(
        "activation.calcium_sensitivity",
        100.0,
        1e7,
        "l/mol",
        "eta: 52700 (original) and 66200 (revised); 2.5 decades either way",
    ),
    ParameterRange(
        "activation.hill_exponent",
        0.5,
        10.0,
        "1",
        "nu: 3 (original) and 2 (revised); Hill coefficients of Ca2+ binding lie in 1-5",
    ),
    ParameterRange(
        "activation.length_sensitivity_k",
        1.01,
        10.0,
        "1",
        "k: 2.9 in the model; rho has a pole at l_rel = k, which must lie beyond the CE's "
        "lengths (l_rel < 1 + width)",
    ),
    ParameterRange(
        "activation.min_active_state",
        1e-6,
        0.5,
        "1",
        "q0: 0.005 in the model; the active state of a resting muscle, far below half",
    ),
    # contractile element (van Soest & Bobbert 1993; docs/model.md 2.3)
    ParameterRange(
        "contractile.hill_a_rel",
        0.05,
        2.0,
        "1",
        "a_rel: 0.41 in the model; measured a/F0 lie in 0.1-0.6 (Hill 1938; Winters 1990)",
    ),
    ParameterRange(
        "contractile.hill_b_rel",
        0.5,
        50.0,
        "1/s",
        "b_rel: 5.2 s^-1 in the model, i.e. v_max = b/a = 12.7 l_opt/s; v_max of human "
        "muscle lies in 2-25 l_opt/s",
    ),
    ParameterRange(
        "contractile.eccentric_slope_factor",
        0.1,
        100.0,
        "1",
        "slopfac: 2 in the model (van Soest & Bobbert 1993)",
    ),
    ParameterRange(
        "contractile.eccentric_force_asymptote",
        1.0,
        3.0,
        "1",
        "fasympt: 1.5 in the model; eccentric force rises to 1.5-1.8 F_isom (Katz 1939), "
        "and must exceed F_isom",
    ),
    ParameterRange(
        "contractile.eccentric_linear_slope",
        1.0,
        1e5,
        "1",
        "sloplin: 200 in the model (van Soest & Bobbert 1993)",
    ),
    ParameterRange(
        "contractile.min_isometric_force",
        1e-12,
        0.1,
        "1",
        "the floor of F_isom, 1e-5 in the model: a numerical guard, far below F_max",
    ),
    ParameterRange(
        "contractile.full_speed_active_state",
        1e-3,
        1.0,
        "1",
        "0.3 in the model: an active state, at most 1",
    ),
    ParameterRange(
        "contractile.pe_rest_length_rel",
        1.0,
        3.0,
        "1",
        "r_PE: 1.4 (original) and 1.5 (revised); the PE starts beyond the optimum length",
    ),
    # muscle-tendon complexes (docs/model.md 2, both legs lumped)
    ParameterRange(
        "muscles.*.max_isometric_force",
        1.0,
        1e5,
        "N",
        "F_max of both legs: 3000-9000 N in the model; 100 kN is ten times the strongest "
        "human muscle group",
    ),
    ParameterRange(
        "muscles.*.optimal_ce_length",
        0.005,
        0.5,
        "m",
        "l_CE,opt: 0.055-0.2 m in the model; human fibre lengths lie in 1-50 cm (Ward et al. 2009)",
    ),
    ParameterRange(
        "muscles.*.tendon_slack_length",
        0.001,
        1.5,
        "m",
        "l_SE,slack: 0.15-0.38 m in the model; no tendon is longer than the leg",
    ),
    ParameterRange(
        "muscles.*.force_length_width",
        0.05,
        2.0,
        "1",
        "width: 0.56 in the model (van Soest & Bobbert 1993)",
    ),
    ParameterRange(
        "muscles.*.tendon_strain_at_max_force",
        0.001,
        0.5,
        "1",
        "SE strain at F_max: 0.04 in the model; tendons strain 2-10 % at F_max and rupture "
        "near 10-15 %",
    ),
    # optional segment overrides of the SDF (both legs lumped, docs/model.md 1)
    ParameterRange(
        "segments.*.mass",
        0.01,
        500.0,
        "kg",
        "2.5-56 kg in the model; no human segment weighs 500 kg",
    ),
    ParameterRange(
        "segments.*.inertia",
        1e-6,
        100.0,
        "kg m^2",
        "0.02-3.9 kg m^2 in the model; a 500 kg, 2 m rod has 167 kg m^2 about its CM",
    ),
    # optional heel contact (our choices, see HeelContactParameters)
    ParameterRange(
        "heel_contact.toe_to_heel_distance",
        0.01,
        0.5,
        "m",
        "0.20 m: the heel of a human foot lies 5-30 cm behind the metatarsal heads",
    ),
    ParameterRange(
        "heel_contact.stiffness",
        1e3,
        1e9,
        "N/m",
        "1e6 N/m: 1e9 N/m is steel on steel; stiffer is beyond any jump's step budget",
    ),
    ParameterRange(
        "heel_contact.dissipation",
        0.0,
        1e3,
        "s/m",
        "20 s/m; Hunt-Crossley dissipation of human tissue is of order 1-100 s/m",
    ),
)
"""The physical range of every numeric parameter checked at load (the postures and the
l_OI coefficients are checked by the equilibrium, the SDF by its own rules)."""

_RANGES: dict[str, ParameterRange] = {r.key: r for r in PARAMETER_RANGES}


def _check_range(value: float, key: str, where: str | None = None) -> float:
    """ParameterError naming ``where`` (default ``key``) unless ``value`` lies in the
    range of :data:`PARAMETER_RANGES` for ``key``."""
    limits = _RANGES[key]
    if not limits.low <= value <= limits.high:
        unit = "" if limits.unit == "1" else f" {limits.unit}"
        raise ParameterError(
            f"{where or key}: {value:g}{unit} lies outside the physical range "
            f"{limits.low:g}-{limits.high:g}{unit} ({limits.reason})"
        )
    return value


def pe_stiffness(fmax: float, lce_opt: float, width: float, r_pe: float) -> float:
    """k_PE, N/m^2: the PE carries F_max/2 at l_rel = 1 + width (docs/model.md 2.2)."""
    return 0.5 * fmax / (((1.0 + width) - r_pe) * lce_opt) ** 2


def _finite_positive_result(compute, where: str, what: str) -> None:
    """ParameterError naming ``where`` unless ``compute()`` is a finite number > 0."""
    try:
        value = compute()
    except (ZeroDivisionError, OverflowError):
        value = math.inf
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"{where}: the {what} is not a finite number > 0 ({value!r})")


def _vector(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)):
        raise ParameterError(f"{where}: expected a list of {n} numbers, got {value!r}")
    if len(value) != n:
        raise ParameterError(f"{where}: expected {n} numbers, got {len(value)}")
    return tuple(_finite(v, f"{where}[{i}]") for i, v in enumerate(value))


@dataclass(frozen=True)
class MuscleParameters:
    """One muscle-tendon complex (docs/model.md section 2)."""

    name: str
    """MTC name, one of :data:`MUSCLE_NAMES`."""
    max_isometric_force: float
    """F_max, N, > 0: CE force at optimum length, maximal active state, v = 0."""
    optimal_ce_length: float
    """l_CE,opt, m, > 0."""
    tendon_slack_length: float
    """l_SE,slack, m, > 0: SE length below which it carries no force."""
    force_length_width: float
    """width, dimensionless, > 0: half-width of the force-length parabola in l_CE,opt."""
    tendon_strain_at_max_force: float
    """SE strain at F_max, dimensionless, in (0, 1); 0.04 in the reference model."""
    mtc_length: dict[str, tuple[float, float, float]]
    """l_OI polynomial (a0 m, a1 m/rad, a2 m/rad^2) per joint of :data:`JOINT_NAMES`."""

    def __post_init__(self) -> None:
        where = f"muscles.{self.name}"
        _positive(self.max_isometric_force, f"{where}.max_isometric_force")
        _positive(self.optimal_ce_length, f"{where}.optimal_ce_length")
        _positive(self.tendon_slack_length, f"{where}.tendon_slack_length")
        _positive(self.force_length_width, f"{where}.force_length_width")
        _in_range(self.tendon_strain_at_max_force, f"{where}.tendon_strain_at_max_force", 0, 1)
        for f in dataclasses.fields(self):
            if f"muscles.*.{f.name}" in _RANGES:
                _check_range(getattr(self, f.name), f"muscles.*.{f.name}", f"{where}.{f.name}")
        if set(self.mtc_length) != set(JOINT_NAMES):
            raise ParameterError(f"{where}.mtc_length: needs exactly the joints {JOINT_NAMES}")
        _finite_positive_result(
            lambda: self.se_stiffness,
            where,
            "SE stiffness k_SE = max_isometric_force / "
            "(tendon_strain_at_max_force tendon_slack_length)^2",
        )

    @property
    def se_stiffness(self) -> float:
        """k_SE, N/m^2: F_SE = k_SE (l_SE - l_SE,slack)^2 reaches F_max at the given strain."""
        extension = self.tendon_strain_at_max_force * self.tendon_slack_length
        return self.max_isometric_force / extension**2


@dataclass(frozen=True)
class ContractileParameters:
    """CE constants common to all MTCs (van Soest & Bobbert 1993; docs/model.md 2.2-2.3)."""

    hill_a_rel: float = 0.41
    """a_rel, dimensionless, > 0: Hill's a / F_max."""
    hill_b_rel: float = 5.2
    """b_rel, 1/s, > 0: Hill's b / l_CE,opt."""
    eccentric_slope_factor: float = 2.0
    """slopfac, > 0: df/dv at v = 0 of the eccentric branch over the concentric one."""
    eccentric_force_asymptote: float = 1.5
    """fasympt, > 1: eccentric force asymptote in units of F_isom."""
    eccentric_linear_slope: float = 200.0
    """sloplin, > 0: dv/df (l_CE,opt/s per F_max) where the linear tail replaces the hyperbola."""
    min_isometric_force: float = 1e-5
    """Lower bound of F_isom, dimensionless, > 0 (keeps the CE velocity finite)."""
    full_speed_active_state: float = 0.3
    """Active state above which the maximal CE velocity is not reduced, in (0, 1]."""
    pe_rest_length_rel: float = 1.5
    """r_PE, dimensionless, > 0: relative CE length where the PE starts to carry force."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _positive(getattr(self, f.name), f"contractile.{f.name}")
        if self.eccentric_force_asymptote <= 1.0:
            raise ParameterError("contractile.eccentric_force_asymptote: must be > 1")
        if self.full_speed_active_state > 1.0:
            raise ParameterError("contractile.full_speed_active_state: must be <= 1")
        for f in dataclasses.fields(self):
            _check_range(getattr(self, f.name), f"contractile.{f.name}")


@dataclass(frozen=True)
class ActivationParameters:
    """Hatze (1977) excitation dynamics (docs/model.md 2.4)."""

    rate_constant: float = 11.25
    """m, 1/s, > 0: d gamma/dt = m (c STIM - gamma)."""
    max_calcium: float = 1.373e-4
    """c, mol/l, > 0: free calcium concentration at STIM = 1."""
    calcium_sensitivity: float = 66200.0
    """eta, l/mol, > 0."""
    hill_exponent: float = 2.0
    """nu, dimensionless, > 0."""
    length_sensitivity_k: float = 2.9
    """k, dimensionless, > 1: rho = eta (k - 1) l_rel / (k - l_rel)."""
    min_active_state: float = 0.005
    """q0, dimensionless, in (0, 1): active state at zero calcium."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _positive(getattr(self, f.name), f"activation.{f.name}")
        if self.length_sensitivity_k <= 1.0:
            raise ParameterError("activation.length_sensitivity_k: must be > 1")
        _in_range(self.min_active_state, "activation.min_active_state", 0, 1)
        for f in dataclasses.fields(self):
            _check_range(getattr(self, f.name), f"activation.{f.name}")


@dataclass(frozen=True)
class SegmentOverride:
    """Optional replacement of a segment's mass and inertia given in the SDF."""

    mass: float | None = None
    """kg, > 0; None keeps the SDF value."""
    inertia: float | None = None
    """Moment of inertia about the CM, about the hinge axis, kg m^2, > 0; None keeps the SDF."""


@dataclass(frozen=True)
class HeelContactParameters:
    """Optional unilateral contact between the heel and the floor (docs/model.md section 1,
    "Heel contact"); off in the reference model, which stands on its toe hinge alone.

    The heel is a point of the foot. Where it lies is given the way one measures it on a
    standing subject: the foot angle phi1 at which the foot stands flat (the heel just
    touching the floor) and the heel's distance behind the toe along the floor then.
    The defaults are our choice (the reference model has no heel), from Winter (2009,
    Biomechanics and Motor Control of Human Movement, 4th ed., table 4.1) for a body
    height of 1.80 m: ankle height 0.039 H = 0.070 m above the floor, so with the
    model's 0.165 m toe-ankle foot the foot is flat at phi1 = pi - asin(0.070 / 0.165) =
    2.7035 rad, and the heel 0.05 m behind the ankle, 0.20 m behind the toe (foot length
    0.152 H = 0.27 m with the toe hinge at the metatarsal heads).

    The contact force is normal to the floor (vertical), zero when the heel is above it,
    and a compliant Hunt & Crossley (1975, J Appl Mech 42:440-445) penalty force
    ``F = k d max(0, 1 + c dd/dt)`` for a penetration d > 0, the law of Drake's
    compliant point contact; it is continuous as the heel lands and lifts off. No
    friction: with the toe hinged to the floor, the heel moves (almost) vertically
    near the floor.
    """

    enabled: bool = False
    """True: the Diagram (and the compiled path) include the heel contact."""
    foot_flat_angle: float = 2.7035
    """rad, in (pi/2, pi): foot angle phi1 (toe->ankle, from +x) at which the heel
    touches the floor."""
    toe_to_heel_distance: float = 0.20
    """m, > 0: distance of the heel behind the toe, along the floor, with the foot flat."""
    stiffness: float = 1.0e6
    """k, N/m, > 0: penetration stiffness. Our choice: standing, the heel bears about
    half the body weight (~400 N) and sinks about 0.4 mm."""
    dissipation: float = 20.0
    """c, s/m, >= 0: Hunt-Crossley dissipation. Our choice: the body's bounce on the
    heel (about 24 Hz) is damped to about 0.6 of critical at the standing penetration."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ParameterError(
                f"heel_contact.enabled: expected true or false, got {self.enabled!r}"
            )
        angle = _finite(self.foot_flat_angle, "heel_contact.foot_flat_angle")
        if not math.pi / 2 < angle <= math.pi:
            raise ParameterError(
                f"heel_contact.foot_flat_angle: must lie in (pi/2, pi] rad (the heel behind "
                f"the toe, the ankle above the floor), got {angle!r}"
            )
        _positive(self.toe_to_heel_distance, "heel_contact.toe_to_heel_distance")
        _positive(self.stiffness, "heel_contact.stiffness")
        if _finite(self.dissipation, "heel_contact.dissipation") < 0:
            raise ParameterError(
                f"heel_contact.dissipation: must be >= 0, got {self.dissipation!r}"
            )
        for key in ("toe_to_heel_distance", "stiffness", "dissipation"):
            _check_range(getattr(self, key), f"heel_contact.{key}")

    @property
    def heel_in_foot(self) -> tuple[float, float]:
        """Heel point (x, z), m, in the foot frame (origin at the toe, x towards the
        ankle): the point that lies ``toe_to_heel_distance`` behind the toe on the
        floor when phi1 = ``foot_flat_angle``."""
        a, d = self.foot_flat_angle, self.toe_to_heel_distance
        return (-d * math.cos(a), d * math.sin(a))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ModelParameters:
    """A complete parameter set: skeleton file, postures, CE, activation and six MTCs."""

    name: str
    skeleton: str
    """URI of the SDF skeleton: ``package://drake_jump/...`` or a path relative to ``source``."""
    muscles: tuple[MuscleParameters, ...]
    contractile: ContractileParameters
    activation: ActivationParameters
    postures: dict[str, tuple[float, float, float, float]]
    """Named postures: absolute segment angles phi1..phi4, rad (docs/model.md section 1)."""
    default_posture: str = "squat"
    description: str = ""
    segments: dict[str, SegmentOverride] = field(default_factory=dict)
    """Per-segment mass/inertia overrides of the SDF (empty for the published sets)."""
    source: str = ""
    """File the set was loaded from (provenance)."""
    heel_contact: HeelContactParameters = field(default_factory=HeelContactParameters)
    """Optional heel-floor contact (off unless ``enabled``)."""

    def __post_init__(self) -> None:
        names = tuple(m.name for m in self.muscles)
        if names != MUSCLE_NAMES:
            raise ParameterError(f"muscles: expected {MUSCLE_NAMES} in this order, got {names}")
        if self.default_posture not in self.postures:
            raise ParameterError(
                f"default_posture: {self.default_posture!r} is not one of {sorted(self.postures)}"
            )
        for seg in self.segments:
            if seg not in SEGMENT_NAMES:
                raise ParameterError(f"segments: unknown segment {seg!r}, expected {SEGMENT_NAMES}")
            for key in ("mass", "inertia"):
                value = getattr(self.segments[seg], key)
                if value is not None:
                    where = f"segments.{seg}.{key}"
                    _check_range(_positive(value, where), f"segments.*.{key}", where)
        r_pe = self.contractile.pe_rest_length_rel
        for m in self.muscles:
            _finite_positive_result(
                lambda m=m: pe_stiffness(
                    m.max_isometric_force, m.optimal_ce_length, m.force_length_width, r_pe
                ),
                f"muscles.{m.name}",
                "PE stiffness k_PE = max_isometric_force / 2 / ((1 + force_length_width - "
                "contractile.pe_rest_length_rel) optimal_ce_length)^2",
            )

    def with_heel_contact(self, enabled: bool = True, **changes: Any) -> ModelParameters:
        """A copy with the heel contact switched on (or off) and any of its other fields
        of :class:`HeelContactParameters` replaced."""
        heel = dataclasses.replace(self.heel_contact, enabled=enabled, **changes)
        return dataclasses.replace(self, heel_contact=heel)

    def muscle(self, name: str) -> MuscleParameters:
        """The MTC called ``name``."""
        return self.muscles[MUSCLE_NAMES.index(name)]

    def posture(self, name: str | None = None) -> tuple[float, float, float, float]:
        """Absolute segment angles of a named posture (the default one when None)."""
        key = self.default_posture if name is None else name
        if key not in self.postures:
            raise ParameterError(f"unknown posture {key!r}: this set has {sorted(self.postures)}")
        return self.postures[key]

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping in the YAML schema (for result provenance and round trips)."""
        out = {
            "name": self.name,
            "description": self.description,
            "skeleton": self.recorded_skeleton(),
            "default_posture": self.default_posture,
            "postures": {k: list(v) for k, v in self.postures.items()},
            "contractile": dataclasses.asdict(self.contractile),
            "activation": dataclasses.asdict(self.activation),
            "muscles": {
                m.name: {
                    "max_isometric_force": m.max_isometric_force,
                    "optimal_ce_length": m.optimal_ce_length,
                    "tendon_slack_length": m.tendon_slack_length,
                    "force_length_width": m.force_length_width,
                    "tendon_strain_at_max_force": m.tendon_strain_at_max_force,
                    "mtc_length": {j: list(m.mtc_length[j]) for j in JOINT_NAMES},
                }
                for m in self.muscles
            },
        }
        out["heel_contact"] = self.heel_contact.to_dict()
        if self.segments:
            out["segments"] = {
                k: {kk: vv for kk, vv in dataclasses.asdict(v).items() if vv is not None}
                for k, v in self.segments.items()
            }
        return out

    def recorded_skeleton(self) -> str:
        """The skeleton as :meth:`to_dict` records it: a ``package://`` URI or an absolute
        path as given, a relative path resolved against the folder of ``source`` (so
        that a result's parameters find the SDF from any working folder)."""
        uri = self.skeleton
        if "://" in uri or not uri.strip() or Path(uri).is_absolute() or not self.source:
            return uri
        return str((Path(self.source).parent / uri).absolute())

    def with_muscle(self, name: str, **changes: Any) -> ModelParameters:
        """A copy in which MTC ``name`` has the given fields replaced."""
        muscles = tuple(
            dataclasses.replace(m, **changes) if m.name == name else m for m in self.muscles
        )
        return dataclasses.replace(self, muscles=muscles)


# ----------------------------------------------------------------------------- loading

_TOP_REQUIRED = ("name", "skeleton", "postures", "contractile", "activation", "muscles")
_TOP_OPTIONAL = ("description", "default_posture", "segments", "heel_contact")
_MUSCLE_KEYS = (
    "max_isometric_force",
    "optimal_ce_length",
    "tendon_slack_length",
    "force_length_width",
    "tendon_strain_at_max_force",
    "mtc_length",
)


def _check_keys(
    mapping: Any, where: str, required: tuple[str, ...], optional: tuple[str, ...] = ()
) -> Mapping[str, Any]:
    if not isinstance(mapping, Mapping):
        raise ParameterError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    for key in mapping:
        if key not in required and key not in optional:
            raise ParameterError(f"{where}: unknown key {key!r}")
    for key in required:
        if key not in mapping:
            raise ParameterError(f"{where}: missing key {key!r}")
    return mapping


def _mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ParameterError(f"{where}: expected a mapping, got {type(value).__name__}")
    return value


def _dataclass_from(cls, mapping: Any, where: str):
    names = tuple(f.name for f in dataclasses.fields(cls))
    _check_keys(mapping, where, required=names)
    return cls(**{k: _finite(mapping[k], f"{where}.{k}") for k in names})


def parameters_from_dict(data: Any, source: str = "<dict>") -> ModelParameters:
    """Build and validate a :class:`ModelParameters` from a mapping in the YAML schema.

    Raises ParameterError whose message starts with ``source``.
    """
    try:
        return _parameters_from_dict(data, source)
    except ParameterError as err:
        message = str(err)
        if not message.startswith(source):
            message = f"{source}: {message}"
        raise ParameterError(message) from None


def _parameters_from_dict(data: Any, source: str) -> ModelParameters:
    data = _check_keys(data, "top level", _TOP_REQUIRED, _TOP_OPTIONAL)
    if not isinstance(data["name"], str):
        raise ParameterError("name: expected a string")
    if not isinstance(data["skeleton"], str):
        raise ParameterError("skeleton: expected a string (package:// URI or path)")
    skeleton_file(data["skeleton"], source)
    postures_raw = _mapping(data["postures"], "postures")
    postures = {str(k): _vector(v, 4, f"postures.{k}") for k, v in postures_raw.items()}
    if not postures:
        raise ParameterError("postures: at least one posture is needed")
    muscles_raw = _check_keys(data["muscles"], "muscles", required=MUSCLE_NAMES)
    muscles = []
    for name in MUSCLE_NAMES:
        m = _check_keys(muscles_raw[name], f"muscles.{name}", required=_MUSCLE_KEYS)
        lengths = _check_keys(m["mtc_length"], f"muscles.{name}.mtc_length", required=JOINT_NAMES)
        muscles.append(
            MuscleParameters(
                name=name,
                mtc_length={
                    j: _vector(lengths[j], 3, f"muscles.{name}.mtc_length.{j}") for j in JOINT_NAMES
                },
                **{
                    k: _finite(m[k], f"muscles.{name}.{k}")
                    for k in _MUSCLE_KEYS
                    if k != "mtc_length"
                },
            )
        )
    segments = {}
    if data.get("segments"):
        seg_raw = _mapping(data["segments"], "segments")
        for seg, values in seg_raw.items():
            values = _check_keys(
                values, f"segments.{seg}", required=(), optional=("mass", "inertia")
            )
            segments[str(seg)] = SegmentOverride(
                **{k: _positive(v, f"segments.{seg}.{k}") for k, v in values.items()}
            )
    heel = HeelContactParameters()
    if data.get("heel_contact") is not None:
        heel = _heel_contact_from(data["heel_contact"])
    return ModelParameters(
        name=data["name"],
        description=str(data.get("description", "")).strip(),
        skeleton=data["skeleton"],
        default_posture=str(data.get("default_posture", "squat")),
        postures=postures,
        contractile=_dataclass_from(ContractileParameters, data["contractile"], "contractile"),
        activation=_dataclass_from(ActivationParameters, data["activation"], "activation"),
        muscles=tuple(muscles),
        segments=segments,
        source=source,
        heel_contact=heel,
    )


def skeleton_file(skeleton: str, source: str = "") -> Path:
    """The SDF file of a set's ``skeleton`` URI (a path is relative to the folder of the
    set's ``source``), checked to hold the four segments and their hinges
    (:data:`SEGMENT_NAMES`, :data:`SKELETON_JOINTS`); ParameterError naming the file."""
    folder = Path(source).parent if source else None
    return check_skeleton(skeleton, folder, links=SEGMENT_NAMES, joints=SKELETON_JOINTS)


def _heel_contact_from(mapping: Any) -> HeelContactParameters:
    names = tuple(f.name for f in dataclasses.fields(HeelContactParameters))
    _check_keys(mapping, "heel_contact", required=names)
    values: dict[str, Any] = {}
    for key in names:
        if key == "enabled":
            if not isinstance(mapping[key], bool):
                raise ParameterError(
                    f"heel_contact.enabled: expected true or false, got {mapping[key]!r}"
                )
            values[key] = mapping[key]
        else:
            values[key] = _finite(mapping[key], f"heel_contact.{key}")
    return HeelContactParameters(**values)


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (YAML requires
    unique keys; PyYAML alone keeps the last one silently). Merge keys (``<<``) still
    work."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key: the constructor says so
                    break
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        None,
                        None,
                        f"duplicate key {key!r} (line {key_node.start_mark.line + 1})",
                        key_node.start_mark,
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def read_yaml(path: str | Path, what: str = "file") -> Any:
    """Read a YAML file, turning every failure into a one-line ParameterError."""
    path = Path(path)
    try:
        exists, folder = path.exists(), path.is_dir()
        mode = path.stat().st_mode if exists else 0
    except OSError as err:  # e.g. a name too long for the file system
        raise ParameterError(f"{path}: cannot look up the {what} ({err.strerror or err})") from None
    if not exists:
        raise ParameterError(f"{path}: {what} does not exist")
    if folder:
        raise ParameterError(f"{path}: is a folder, expected a YAML {what}")
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):  # /dev/zero would never end
        raise ParameterError(f"{path}: is a device, expected a YAML {what}")
    try:
        with path.open("rb") as stream:  # a pipe (<(...)) is fine, to a limit
            data = stream.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise ParameterError(
                f"{path}: larger than {MAX_FILE_BYTES >> 20} MB, not a YAML {what}"
            )
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ParameterError(f"{path}: cannot read {what}: {err}") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader
    except yaml.YAMLError as err:
        first = str(err).splitlines()[0] if str(err) else "syntax error"
        raise ParameterError(f"{path}: not valid YAML ({first})") from None


def load_parameters(name_or_path: str | Path = "revised") -> ModelParameters:
    """Load a parameter set by name (``revised``, ``original``) or from a YAML file."""
    text = str(name_or_path)
    if text in BUILTIN_SETS:
        path = model_directory() / f"{text}.yaml"
    elif text.endswith((".yaml", ".yml")) or "/" in text or Path(text).exists():
        path = Path(text)
    else:
        raise ParameterError(
            f"unknown model {text!r}: use one of {', '.join(BUILTIN_SETS)} or a YAML file path"
        )
    data = read_yaml(path, "parameter file")
    return parameters_from_dict(data, source=str(path))
