"""Muscle-tendon physics as pure, compiled functions (no hidden state).

Hill-type MTC of van Soest & Bobbert (1993) with Hatze (1977) excitation dynamics, as
specified in docs/model.md section 2. Every function is a numba ``njit`` function of scalars
so that the same source serves the Drake LeafSystem, the compiled fast path and the
analysis; ``np.vectorize`` wrappers (suffix ``_v``) accept arrays.

Units: SI; relative CE length ``l_rel = l_CE / l_CE,opt``; relative force
``f = F / F_max``; CE velocity ``v`` in l_CE,opt/s, positive when lengthening.
"""

from __future__ import annotations

import math

import numpy as np

from drake_jump.model.numba_cache import jit
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES, ModelParameters, pe_stiffness

# ---------------------------------------------------------------- packed parameters
# Column of the per-MTC parameter table (shape (6, N_MUSCLE_COLUMNS)).
FMAX, LCE_OPT, LSE_SLACK, WIDTH, KSE, KPE = range(6)
COEF = 6  # l_OI coefficients start here: ankle a0 a1 a2, knee a0 a1 a2, hip a0 a1 a2
N_MUSCLE_COLUMNS = COEF + 9

# Entry of the common-constants vector.
(
    A_REL,
    B_REL,
    SLOPFAC,
    FASYMPT,
    SLOPLIN,
    FISOM_MIN,
    Q_FULL,
    R_PE,
    HATZE_M,
    HATZE_C,
    ETA,
    NU,
    HATZE_K,
    Q0,
) = range(14)
N_CONSTANTS = 14

# Column of the per-MTC kernel output (shape (6, N_OUTPUTS)).
(
    OUT_L_OI,
    OUT_V_OI,
    OUT_F_SE,
    OUT_F_PE,
    OUT_F_CE,
    OUT_Q,
    OUT_V_CE,
    OUT_DGAMMA,
    OUT_L_SE,
    OUT_F_ISOM,
) = range(10)
N_OUTPUTS = 10

N_MUSCLES = len(MUSCLE_NAMES)
N_JOINTS = len(JOINT_NAMES)


def pack(params: ModelParameters) -> tuple[np.ndarray, np.ndarray]:
    """Pack a parameter set into the (table, constants) arrays the kernels read."""
    table = np.zeros((N_MUSCLES, N_MUSCLE_COLUMNS))
    ce, act = params.contractile, params.activation
    for i, m in enumerate(params.muscles):
        table[i, FMAX] = m.max_isometric_force
        table[i, LCE_OPT] = m.optimal_ce_length
        table[i, LSE_SLACK] = m.tendon_slack_length
        table[i, WIDTH] = m.force_length_width
        table[i, KSE] = m.se_stiffness
        table[i, KPE] = pe_stiffness(
            m.max_isometric_force, m.optimal_ce_length, m.force_length_width, ce.pe_rest_length_rel
        )
        for j, joint in enumerate(JOINT_NAMES):
            table[i, COEF + 3 * j : COEF + 3 * j + 3] = m.mtc_length[joint]
    const = np.zeros(N_CONSTANTS)
    const[A_REL] = ce.hill_a_rel
    const[B_REL] = ce.hill_b_rel
    const[SLOPFAC] = ce.eccentric_slope_factor
    const[FASYMPT] = ce.eccentric_force_asymptote
    const[SLOPLIN] = ce.eccentric_linear_slope
    const[FISOM_MIN] = ce.min_isometric_force
    const[Q_FULL] = ce.full_speed_active_state
    const[R_PE] = ce.pe_rest_length_rel
    const[HATZE_M] = act.rate_constant
    const[HATZE_C] = act.max_calcium
    const[ETA] = act.calcium_sensitivity
    const[NU] = act.hill_exponent
    const[HATZE_K] = act.length_sensitivity_k
    const[Q0] = act.min_active_state
    return table, const


# ---------------------------------------------------------------- CE force-length


@jit
def force_length(l_rel: float, width: float, f_min: float = 1e-5) -> float:
    """Isometric CE force-length relation F_isom(l_rel), in F_max (van Soest & Bobbert 1993).

    ``max(f_min, 1 - ((l_rel - 1) / width)^2)``: a parabola of half-width ``width``.
    """
    return max(f_min, 1.0 - ((l_rel - 1.0) / width) ** 2)


# ---------------------------------------------------------------- CE force-velocity


@jit
def _fv_coefficients(q, l_rel, width, a_rel, b_rel, slopfac, fasympt, f_min, q_full):
    """F_isom, a*, b*, vfact and the eccentric hyperbola's p1, p2, p3 (docs/model.md 2.3)."""
    f_isom = force_length(l_rel, width, f_min)
    a_star = a_rel if l_rel <= 1.0 else a_rel * f_isom
    vfact = min(1.0, q / q_full)
    b_star = b_rel * vfact
    p2 = -fasympt * f_isom
    p1 = -(1.0 / slopfac) * b_star * (f_isom + p2) ** 2 / (f_isom + a_star)
    p3 = -p1 / (f_isom + p2)
    return f_isom, a_star, b_star, vfact, p1, p2, p3


@jit
def ce_velocity(
    f: float,
    q: float,
    l_rel: float,
    width: float,
    a_rel: float = 0.41,
    b_rel: float = 5.2,
    slopfac: float = 2.0,
    fasympt: float = 1.5,
    sloplin: float = 200.0,
    f_min: float = 1e-5,
    q_full: float = 0.3,
) -> float:
    """CE velocity (l_CE,opt/s, + lengthening) from relative CE force ``f`` and active state.

    Inverse of the force-velocity relation of van Soest & Bobbert (1993): Hill's
    hyperbola when concentric, a hyperbola of asymptote ``fasympt F_isom`` and slope
    factor ``slopfac`` when eccentric, replaced by its tangent of slope ``vfact *
    sloplin`` near the asymptote. Negative forces are treated as zero force.
    """
    f_isom, a_star, b_star, vfact, p1, p2, p3 = _fv_coefficients(
        q, l_rel, width, a_rel, b_rel, slopfac, fasympt, f_min, q_full
    )
    fq = max(f, 0.0) / q
    if fq <= f_isom:
        return -(b_star * (f_isom + a_star) / (fq + a_star) - b_star)
    slope = vfact * sloplin
    if fq > -math.sqrt(-p1 / slope) - p2:
        return slope * (fq + p2) + p3 + 2.0 * math.sqrt(-p1 * slope)
    return p1 / (fq + p2) + p3


@jit
def ce_force(
    v: float,
    q: float,
    l_rel: float,
    width: float,
    a_rel: float = 0.41,
    b_rel: float = 5.2,
    slopfac: float = 2.0,
    fasympt: float = 1.5,
    sloplin: float = 200.0,
    f_min: float = 1e-5,
    q_full: float = 0.3,
) -> float:
    """Relative CE force f = F_CE / F_max at CE velocity ``v`` (l_CE,opt/s): the forward
    force-velocity relation whose inverse is :func:`ce_velocity` (for v above -v_max)."""
    f_isom, a_star, b_star, vfact, p1, p2, p3 = _fv_coefficients(
        q, l_rel, width, a_rel, b_rel, slopfac, fasympt, f_min, q_full
    )
    if v <= 0.0:
        fq = b_star * (f_isom + a_star) / (b_star - v) - a_star
    else:
        slope = vfact * sloplin
        v_lin = p3 + math.sqrt(-p1 * slope)
        if v > v_lin:
            fq = (v - p3 - 2.0 * math.sqrt(-p1 * slope)) / slope - p2
        else:
            fq = p1 / (v - p3) - p2
    return q * fq


# ---------------------------------------------------------------- elastic elements


@jit
def se_force(l_se: float, slack: float, k_se: float) -> float:
    """Series elastic force, N: ``k_SE (l_SE - l_slack)^2`` above slack, else 0."""
    d = l_se - slack
    return k_se * d * d if d > 0.0 else 0.0


@jit
def se_length(f_se: float, slack: float, k_se: float) -> float:
    """SE length, m, at which it carries ``f_se`` N (inverse of :func:`se_force`, f >= 0)."""
    return slack + math.sqrt(max(f_se, 0.0) / k_se)


@jit
def pe_force(l_ce: float, lce_opt: float, r_pe: float, k_pe: float) -> float:
    """Parallel elastic force, N: ``k_PE ((l_rel - r_PE) l_opt)^2`` above r_PE, else 0."""
    d = l_ce - r_pe * lce_opt
    return k_pe * d * d if d > 0.0 else 0.0


@jit
def largest_pe_force(lce_rel: np.ndarray, table: np.ndarray, const: np.ndarray) -> float:
    """The largest parallel elastic force of the six MTCs (N) at CE lengths ``lce_rel``
    (relative to each optimum length, as the state holds them): what a depth limit
    checks (docs/model.md 2.2 has the PE elements only against overextension, so a jump
    that stretches them has left the postures the model was built for)."""
    largest = 0.0
    for i in range(N_MUSCLES):
        lce_opt = table[i, LCE_OPT]
        f = pe_force(lce_rel[i] * lce_opt, lce_opt, const[R_PE], table[i, KPE])
        if f > largest:
            largest = f
    return largest


# ---------------------------------------------------------------- Hatze excitation


@jit
def calcium_derivative(gamma: float, stim: float, m: float = 11.25, c: float = 1.373e-4) -> float:
    """d gamma/dt, mol/(l s) = m (c STIM - gamma) (Hatze 1977)."""
    return m * (c * stim - gamma)


@jit
def calcium_sensitivity(l_rel: float, eta: float, k: float) -> float:
    """rho(l_rel), l/mol = eta (k - 1) l_rel / (k - l_rel) (Hatze 1977)."""
    l_rel = min(max(l_rel, 1e-3), k - 1e-3)  # finite during trial integration steps
    return eta * (k - 1.0) * l_rel / (k - l_rel)


@jit
def active_state(
    gamma: float, l_rel: float, eta: float, k: float, nu: float, q0: float = 0.005
) -> float:
    """Hatze active state q = (q0 + (rho gamma)^nu) / (1 + (rho gamma)^nu)."""
    x = max(calcium_sensitivity(l_rel, eta, k) * gamma, 0.0) ** nu
    return (q0 + x) / (1.0 + x)


@jit
def calcium_for_active_state(
    q: float, l_rel: float, eta: float, k: float, nu: float, q0: float = 0.005
) -> float:
    """Free calcium gamma (mol/l) giving active state ``q`` at ``l_rel``: inverse of
    :func:`active_state` for q0 <= q < 1."""
    x = (q - q0) / (1.0 - q)
    return max(x, 0.0) ** (1.0 / nu) / calcium_sensitivity(l_rel, eta, k)


# ---------------------------------------------------------------- MTC geometry


@jit
def mtc_length(coefs: np.ndarray, angles: np.ndarray) -> float:
    """l_OI, m = sum over joints of a0 + a1 x + a2 x^2; ``coefs`` (9,), ``angles`` (3,)."""
    total = 0.0
    for j in range(N_JOINTS):
        x = angles[j]
        total += coefs[3 * j] + coefs[3 * j + 1] * x + coefs[3 * j + 2] * x * x
    return total


@jit
def mtc_length_gradient(coefs: np.ndarray, angles: np.ndarray, out: np.ndarray) -> None:
    """d l_OI / d x_j (m/rad) for the three joints, written into ``out`` (3,).

    The MTC's generalized force on joint j is ``-F_SE * out[j]`` (virtual work).
    """
    for j in range(N_JOINTS):
        out[j] = coefs[3 * j + 1] + 2.0 * coefs[3 * j + 2] * angles[j]


# ---------------------------------------------------------------- the MTC kernel


@jit
def evaluate_mtcs(
    angles: np.ndarray,
    angular_velocities: np.ndarray,
    gamma: np.ndarray,
    l_ce: np.ndarray,
    stim: np.ndarray,
    table: np.ndarray,
    const: np.ndarray,
    out: np.ndarray,
    torque: np.ndarray,
) -> None:
    """All six MTCs at once: per-MTC quantities into ``out`` (6, N_OUTPUTS) and the joint
    moments (ankle, knee, hip; N m, generalized forces of the geometry angles) into
    ``torque`` (3,). ``angles``/``angular_velocities`` are geometry angles (rad, rad/s)."""
    grad = np.empty(N_JOINTS)
    for j in range(N_JOINTS):
        torque[j] = 0.0
    for i in range(N_MUSCLES):
        row = table[i]
        coefs = row[COEF : COEF + 9]
        lce_opt = row[LCE_OPT]
        l_oi = mtc_length(coefs, angles)
        mtc_length_gradient(coefs, angles, grad)
        v_oi = 0.0
        for j in range(N_JOINTS):
            v_oi += grad[j] * angular_velocities[j]
        l_se = l_oi - l_ce[i]
        f_se = se_force(l_se, row[LSE_SLACK], row[KSE])
        f_pe = pe_force(l_ce[i], lce_opt, const[R_PE], row[KPE])
        f_ce = f_se - f_pe
        l_rel = l_ce[i] / lce_opt
        q = active_state(gamma[i], l_rel, const[ETA], const[HATZE_K], const[NU], const[Q0])
        v_rel = ce_velocity(
            f_ce / row[FMAX],
            q,
            l_rel,
            row[WIDTH],
            const[A_REL],
            const[B_REL],
            const[SLOPFAC],
            const[FASYMPT],
            const[SLOPLIN],
            const[FISOM_MIN],
            const[Q_FULL],
        )
        out[i, OUT_L_OI] = l_oi
        out[i, OUT_V_OI] = v_oi
        out[i, OUT_F_SE] = f_se
        out[i, OUT_F_PE] = f_pe
        out[i, OUT_F_CE] = f_ce
        out[i, OUT_Q] = q
        out[i, OUT_V_CE] = v_rel * lce_opt
        out[i, OUT_DGAMMA] = calcium_derivative(gamma[i], stim[i], const[HATZE_M], const[HATZE_C])
        out[i, OUT_L_SE] = l_se
        out[i, OUT_F_ISOM] = force_length(l_rel, row[WIDTH], const[FISOM_MIN])
        for j in range(N_JOINTS):
            torque[j] -= f_se * grad[j]


# ---------------------------------------------------------------- heel contact


@jit
def heel_normal_force(
    height: float, vertical_velocity: float, stiffness: float, dissipation: float
) -> float:
    """Vertical force of the floor on the heel, N (>= 0): Hunt & Crossley (1975).

    With penetration ``d = -height`` (m) > 0, ``F = k d max(0, 1 + c dd/dt)`` where
    dd/dt = -``vertical_velocity`` (m/s); zero when the heel is above the floor. The
    force is continuous in the state (zero at first touch), only pushes, and vanishes
    when the heel leaves faster than 1/c. ``stiffness`` k in N/m, ``dissipation`` c in s/m.
    """
    d = -height
    if d <= 0.0:
        return 0.0
    return stiffness * d * max(0.0, 1.0 - dissipation * vertical_velocity)


force_length_v = np.vectorize(force_length, otypes=[float])
ce_velocity_v = np.vectorize(ce_velocity, otypes=[float])
ce_force_v = np.vectorize(ce_force, otypes=[float])
