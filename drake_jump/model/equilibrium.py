"""Initial muscle states: static equilibrium in a posture (docs/model.md section 3), or explicit.

At rest (v = 0) in a posture, gamma0 = c STIM0 keeps calcium constant, each CE is
isometric (F_SE = q F_isom F_max + F_PE, so dl_CE/dt = 0) and the MTC moments balance
gravity at ankle, knee and hip. Six MTCs over three joints leave freedom; the state
chosen minimises sum over MTCs of (F_SE / (F_max F_isom))^2, with F_isom at the CE
length the SE law implies for that F_SE, under q0 <= q <= 1.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.model import physics
from drake_jump.model.params import MUSCLE_NAMES, HeelContactParameters, ModelParameters
from drake_jump.model.skeleton import geometry_angles, posture_to_positions
from drake_jump.util.cache import cache_folder, content_key
from drake_jump.util.errors import EquilibriumError, InputError
from drake_jump.util.files import atomic_write_text

N = physics.N_MUSCLES


@dataclass(frozen=True)
class InitialState:
    """Posture and muscle state at t = 0; the plant starts at rest (v = 0)."""

    posture_phi: tuple[float, float, float, float]
    """Absolute segment angles phi1..phi4, rad."""
    stim0: tuple[float, ...]
    """STIM0 per MTC, in [0, 1]: the level before each switch."""
    lce_rel0: tuple[float, ...]
    """CE length / optimum length per MTC, > 0."""
    gamma0: tuple[float, ...]
    """Free calcium per MTC, mol/l, >= 0."""
    source: str = "explicit"
    """``equilibrium`` (solved here) or ``explicit`` (given by the user)."""
    tendon_force: tuple[float, ...] | None = field(default=None, compare=False)
    """F_SE per MTC (N) for a solved equilibrium."""
    heel_force: float | None = field(default=None, compare=False)
    """Vertical force of the floor on the heel (N) for an equilibrium solved with the
    heel contact on (0 when the heel is off the floor); None otherwise."""

    def __post_init__(self) -> None:
        _check_vector(self.posture_phi, 4, "posture_phi")
        _check_vector(self.stim0, N, "stim0", 0.0, 1.0)
        _check_vector(self.lce_rel0, N, "lce_rel0", 0.0, None, strict_low=True)
        _check_vector(self.gamma0, N, "gamma0", 0.0, None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "posture_phi": list(self.posture_phi),
            "stim0": list(self.stim0),
            "lce_rel0": list(self.lce_rel0),
            "gamma0": list(self.gamma0),
            "source": self.source,
        }

    @classmethod
    def from_mapping(cls, data: Any, where: str = "initial state") -> InitialState:
        """From a mapping with keys posture_phi, stim0, lce_rel0, gamma0 (the format of
        ``initial_state`` in the published runs); unknown or missing keys are errors."""
        keys = ("posture_phi", "stim0", "lce_rel0", "gamma0")
        if not isinstance(data, dict):
            raise InputError(f"{where}: expected a mapping with keys {', '.join(keys)}")
        for key in data:
            if key not in keys and key != "source":
                raise InputError(f"{where}: unknown key {key!r}")
        for key in keys:
            if key not in data:
                raise InputError(f"{where}: missing key {key!r}")
        try:
            return cls(**{k: tuple(_numbers(data[k], k)) for k in keys})
        except InputError as err:
            raise InputError(f"{where}: {err}") from None


def _numbers(value: Any, where: str) -> list[float]:
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise InputError(f"{where}: expected a list of numbers")
    out = []
    for v in value:
        if isinstance(v, str) and _reads_as_number(v):
            # YAML 1.1 reads 7e-6 (no decimal point) and quoted numbers as text
            raise InputError(
                f"{where}: expected a number, got the text {v!r} (write numbers unquoted "
                f"and exponents with a decimal point, e.g. 7.0e-6)"
            )
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)):
            raise InputError(f"{where}: {v!r} is not a number")
        try:
            out.append(float(v))
        except OverflowError:
            raise InputError(f"{where}: an integer too large for a float") from None
    return out


def _reads_as_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _check_vector(values, n, name, low=None, high=None, strict_low=False) -> None:
    if len(values) != n:
        raise InputError(f"{name}: expected {n} values, got {len(values)}")
    for i, v in enumerate(values):
        label = f"{name}[{MUSCLE_NAMES[i]}]" if n == N else f"{name}[{i}]"
        if not math.isfinite(v):
            raise InputError(f"{label}: must be finite, got {v}")
        if low is not None and (v <= low if strict_low else v < low):
            raise InputError(f"{label}: must be {'>' if strict_low else '>='} {low}, got {v}")
        if high is not None and v > high:
            raise InputError(f"{label}: must be <= {high}, got {v}")


def _muscle_state_from_force(f_se, l_oi, table, const):
    """CE length, F_isom, F_PE and active state implied by tendon forces (arrays (6,))."""
    l_se = np.array(
        [
            physics.se_length(f, table[i, physics.LSE_SLACK], table[i, physics.KSE])
            for i, f in enumerate(f_se)
        ]
    )
    l_ce = l_oi - l_se
    lopt = table[:, physics.LCE_OPT]
    f_isom = np.array(
        [
            physics.force_length(
                l_ce[i] / lopt[i], table[i, physics.WIDTH], const[physics.FISOM_MIN]
            )
            for i in range(N)
        ]
    )
    f_pe = np.array(
        [
            physics.pe_force(l_ce[i], lopt[i], const[physics.R_PE], table[i, physics.KPE])
            for i in range(N)
        ]
    )
    q = (f_se - f_pe) / (table[:, physics.FMAX] * f_isom)
    return l_ce, f_isom, f_pe, q


def _cache_file(table: np.ndarray, const: np.ndarray, posture_phi, gravity) -> Path | None:
    """The cache file of an equilibrium: a hash of everything it is computed from (the
    packed parameters, the posture and the generalized gravity, bit for bit, and the
    content of this solver's source and of every package module it imports, with the
    libraries' versions: :func:`~drake_jump.util.cache.content_key`), in
    ``$DRAKE_JUMP_CACHE/equilibrium`` (default ``~/.cache/drake_jump``); None if the
    folder cannot be made."""
    h = hashlib.sha256(content_key(__file__).encode())
    for array in (table, const, posture_phi, gravity):
        h.update(np.ascontiguousarray(array, dtype=float).tobytes())
    try:
        folder = cache_folder("equilibrium")
    except OSError:
        return None
    return folder / f"{h.hexdigest()[:32]}.json"


_CACHED_FIELDS = ("posture_phi", "stim0", "lce_rel0", "gamma0", "tendon_force")


def _read_cached(path: Path | None) -> InitialState | None:
    """The equilibrium stored at ``path``; None if missing or unreadable in any way."""
    if path is None:
        return None
    try:
        data = json.loads(path.read_text())
        fields = {k: tuple(float(v) for v in data[k]) for k in _CACHED_FIELDS}
        return InitialState(source="equilibrium", **fields)
    except (OSError, ValueError, TypeError, KeyError, InputError):
        return None


def solve_equilibrium(
    params: ModelParameters,
    posture_phi,
    generalized_gravity: np.ndarray,
    posture_name: str = "posture",
) -> InitialState:
    """Static equilibrium of docs/model.md section 3 at ``posture_phi``.

    ``generalized_gravity`` (4,) is the plant's gravity generalized force at the posture
    (toe, ankle, knee, hip); the MTC moments must cancel its last three entries.
    Raises EquilibriumError when no admissible state exists.

    A solved equilibrium is stored on disk (:func:`_cache_file`; its floats exactly), so
    a later process reads it instead of solving again (SLSQP, about 0.3 s).
    """
    table, const = physics.pack(params)
    phi = np.asarray(posture_phi, dtype=float)
    path = _cache_file(table, const, phi, generalized_gravity)
    cached = _read_cached(path)
    if cached is not None and cached.posture_phi == tuple(float(v) for v in posture_phi):
        return cached
    init = _solve(table, const, posture_phi, generalized_gravity, posture_name)
    if path is not None:
        record = {k: list(getattr(init, k)) for k in _CACHED_FIELDS}
        try:
            atomic_write_text(path, json.dumps(record))
        except (OSError, InputError):
            pass  # a cache that cannot be written only costs time
    return init


# extreme parameters (l_OI coefficients near the largest float) overflow on the way to
# an EquilibriumError: that error says it, numpy's warnings would only add lines
@np.errstate(over="ignore", invalid="ignore", divide="ignore")
def _solve(table, const, posture_phi, generalized_gravity, posture_name) -> InitialState:
    # imported here: SciPy's optimize takes 0.3 s to import, and a cached equilibrium
    # does not need it
    from scipy.optimize import minimize

    angles = geometry_angles(posture_to_positions(posture_phi))
    grad = np.zeros((N, 3))
    l_oi = np.zeros(N)
    for i in range(N):
        coefs = table[i, physics.COEF : physics.COEF + 9]
        l_oi[i] = physics.mtc_length(coefs, angles)
        physics.mtc_length_gradient(coefs, angles, grad[i])
    fmax = table[:, physics.FMAX]
    # Moment of MTC i on joint j is -F_i grad[i, j]; balance: a_mat @ (F / F_max) = rhs.
    # The unknowns are e_i = sqrt(F_i / F_max) (the SE extension in units of its
    # extension at F_max): F = F_max e^2 keeps every function smooth where the SE law's
    # square root is not (F = 0).
    a_mat = -grad.T * fmax
    rhs = -np.asarray(generalized_gravity, float)[1:4]
    q0 = const[physics.Q0]

    def state(e):
        return _muscle_state_from_force(fmax * e * e, l_oi, table, const)

    def cost(e):
        _, f_isom, _, _ = state(e)
        return float(np.sum((e * e / f_isom) ** 2))

    def q_bounds(e):
        _, _, _, q = state(e)
        return np.concatenate([q - q0, 1.0 - q])

    # start where every MTC has a small active state (q ~ 0.05) at its slack-SE length:
    # feasible for the bounds on q even where F_isom is tiny
    _, f_isom_slack, _, _ = state(np.zeros(N))
    e_start = np.sqrt(0.05 * f_isom_slack)
    sol = minimize(
        cost,
        e_start,
        method="SLSQP",
        bounds=[(0.0, 2.0)] * N,
        constraints=[
            {
                "type": "eq",
                "fun": lambda e: a_mat @ (e * e) - rhs,
                "jac": lambda e: a_mat * (2.0 * e),
            },
            {"type": "ineq", "fun": q_bounds},
        ],
        options={"ftol": 1e-15, "maxiter": 1000},
    )
    e = sol.x
    x = e * e
    residual = float(np.max(np.abs(a_mat @ x - rhs)))
    l_ce, f_isom, f_pe, q = state(e)
    where = f"{posture_name} {[round(float(v), 4) for v in posture_phi]}"
    if residual > 1e-6 * max(1.0, float(np.max(np.abs(rhs)))) or (
        np.any(q < q0 - 1e-9) or np.any(q > 1.0 + 1e-9)
    ):
        raise EquilibriumError(
            f"no static equilibrium in {where}: the MTCs cannot balance the gravitational "
            f"moments {np.round(rhs, 1).tolist()} N m there (residual {residual:.3g} N m, "
            f"active states within [{q0}, 1]: {bool(np.all((q >= q0 - 1e-9) & (q <= 1 + 1e-9)))})"
        )
    q = np.clip(q, q0, 1.0 - 1e-12)
    lopt = table[:, physics.LCE_OPT]
    l_rel = l_ce / lopt
    gamma = np.array(
        [
            physics.calcium_for_active_state(
                q[i], l_rel[i], const[physics.ETA], const[physics.HATZE_K], const[physics.NU], q0
            )
            for i in range(N)
        ]
    )
    stim0 = gamma / const[physics.HATZE_C]
    if np.any(stim0 > 1.0 + 1e-9):
        raise EquilibriumError(f"no static equilibrium in {where}: STIM0 would exceed 1")
    return InitialState(
        posture_phi=tuple(float(v) for v in posture_phi),
        stim0=tuple(float(v) for v in np.clip(stim0, 0.0, 1.0)),
        lce_rel0=tuple(float(v) for v in l_rel),
        gamma0=tuple(float(v) for v in gamma),
        source="equilibrium",
        tendon_force=tuple(float(v) for v in x * fmax),
    )


# ----------------------------------------------------------------------------- standing

HEEL_PLACEMENT_TOLERANCE_M = 2e-3
"""m: with the heel contact on, a posture whose heel lies within this of the floor (above
or below) stands on its heel; one whose heel is higher stands on the toe alone, and one
whose heel is deeper is an error (the posture's foot angle is not a standing one)."""
HEEL_PLACEMENT_PRECISION_M = 1e-12
"""m: the placed heel's penetration matches F_heel / k to within this."""


@dataclass(frozen=True)
class PostureStatics:
    """What the standing equilibrium needs of the skeleton in a posture at rest."""

    generalized_gravity: np.ndarray
    """Gravity's generalized force (toe, ankle, knee, hip), N m, (4,)."""
    heel_height: float
    """m, above the floor (negative: penetration)."""
    heel_jacobian: np.ndarray
    """d z_heel / d q, m/rad, (4,): only the toe entry is non-zero (the heel is on the foot)."""
    weight: float
    """Body weight, N."""


def place_heel(
    posture_phi,
    heel: HeelContactParameters,
    statics: Callable[[np.ndarray], PostureStatics],
    posture_name: str = "posture",
) -> tuple[tuple[float, float, float, float], float]:
    """Foot angle and heel force of a posture standing at rest on toe and heel.

    In the plant's relative coordinates the muscles exert no generalized force on the
    toe coordinate (their moments on the foot and on the shank cancel), so its balance
    holds gravity against the heel: ``tau_g,toe + (dz_heel/dq_toe) F_heel = 0``. (It is
    the foot's own moment balance about the toe, gravity on the foot + the ankle
    muscles' moment + the ankle's joint force + the heel force, summed with that of
    the segments above it.) That gives F_heel, which must lie in [0, W]: F_heel < 0
    means the CM is in front of the toe, F_heel > W that it is behind the heel (the toe
    would have to pull). The heel then sinks by F_heel / k (the penalty contact at
    rest): phi1 is turned, by about 1e-3 rad, until it does (Newton), with phi2..phi4
    (the shank, thigh and HAT orientations) kept. Returns the posture (phi1..phi4, rad)
    and F_heel (N); a posture whose heel is more than
    :data:`HEEL_PLACEMENT_TOLERANCE_M` above the floor is returned unchanged with
    F_heel = 0. Raises EquilibriumError when the posture cannot stand.
    """
    phi = np.array(posture_phi, dtype=float)
    where = f"{posture_name} {[round(float(v), 4) for v in posture_phi]}"
    s = statics(phi)
    if s.heel_height > HEEL_PLACEMENT_TOLERANCE_M:
        return tuple(float(v) for v in phi), 0.0
    if s.heel_height < -HEEL_PLACEMENT_TOLERANCE_M:
        raise EquilibriumError(
            f"no static equilibrium in {where}: its heel is {-s.heel_height * 1e3:.1f} mm "
            f"below the floor (a foot standing flat has phi1 = "
            f"{heel.foot_flat_angle:.4f} rad)"
        )
    force = 0.0
    for _ in range(50):
        jac_toe = float(s.heel_jacobian[0])
        force = -float(s.generalized_gravity[0]) / jac_toe
        if force < 0.0:
            raise EquilibriumError(
                f"no static equilibrium in {where}: the CM is in front of the toe, the heel "
                f"would have to pull ({force:.0f} N)"
            )
        if force > s.weight:
            raise EquilibriumError(
                f"no static equilibrium in {where}: the CM is behind the heel, the toe would "
                f"have to pull ({s.weight - force:.0f} N)"
            )
        gap = s.heel_height + force / heel.stiffness  # want height = -F / k
        if abs(gap) < HEEL_PLACEMENT_PRECISION_M:
            return tuple(float(v) for v in phi), force
        phi[0] -= gap / jac_toe
        s = statics(phi)
    raise EquilibriumError(f"no static equilibrium in {where}: the heel placement did not converge")


def solve_standing_equilibrium(
    params: ModelParameters,
    posture_phi,
    statics: Callable[[np.ndarray], PostureStatics],
    posture_name: str = "posture",
) -> InitialState:
    """Static equilibrium in a posture with the heel contact on.

    :func:`place_heel` finds the foot angle at which the heel (if it is on the floor)
    carries the share of the weight the toe balance leaves it; then the MTCs balance
    gravity at ankle, knee and hip there exactly as in :func:`solve_equilibrium` (the
    heel force has no generalized force on those coordinates). ``statics(phi)`` gives
    the plant's statics in a posture. The returned state records ``heel_force``.
    """
    phi, force = place_heel(posture_phi, params.heel_contact, statics, posture_name)
    init = solve_equilibrium(
        params, phi, statics(np.asarray(phi)).generalized_gravity, posture_name
    )
    return replace(init, heel_force=force)
