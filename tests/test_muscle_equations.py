"""The muscle kernel against an independent evaluation of MODEL.md section 2.

MODEL.md is the model's specification (shared with the project, beside the repository);
docs/model.md writes the same equations and, under "In the package", the kernel's own
choices.

Both engines (the Drake Diagram's MuscleTendonSystem and the compiled fast path) call
one muscle kernel, :func:`drake_jump.model.physics.evaluate_mtcs`, so their agreement
(tests/test_engines_property.py) cannot catch an error in it. Here the published
equations and parameter values are written again in plain numpy, from MODEL.md itself
and without the package's helpers: the MTC lengths and moment arms of the polynomial
geometry (2.1), the SE and PE forces (2.2), the CE force-length and inverted
force-velocity relations (2.3) and Hatze's excitation dynamics and active state (2.4),
for both parameter sets (2.5). At random states over the physiological ranges
(hypothesis) they are compared with what the kernel returns, and with the state
derivatives and generalized forces the two engines' right-hand sides build from it.

One choice of the kernel is not in MODEL.md and is copied here: a negative CE force
(the PE pulling harder than the SE, l_CE > r_PE l_opt with a slack tendon) enters the
force-velocity relation as zero force (docs/model.md 2.3, "In the package"). Another,
the clamp of l_rel to [1e-3, k - 1e-3] in Hatze's rho, lies outside the lengths drawn.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import drake_jump

# ---------------------------------------------------------------- MODEL.md's values

MUSCLES = ("SOL", "GAS", "VAS", "RF", "GLU", "HAM")
F_MAX = np.array([8000.0, 4000.0, 9000.0, 3000.0, 5000.0, 4000.0])  # N
L_OPT = np.array([0.055, 0.055, 0.093, 0.081, 0.200, 0.104])  # m, CE optimum length
L_SLACK = np.array([0.235597, 0.376083, 0.160, 0.340, 0.150, 0.370])  # m, SE slack
WIDTH = 0.56  # width of the force-length parabola, all six
SE_STRAIN_AT_FMAX = 0.04

# l_OI coefficients [muscle, joint (ankle, knee, hip), power (a0, a1, a2)], section 2.1
L_OI_COEFFICIENTS = np.zeros((6, 3, 3))
L_OI_COEFFICIENTS[0, 0] = (0.22958272, -0.062719541, -0.0081202)  # SOL ankle
L_OI_COEFFICIENTS[1, 0] = (0.35059272, -0.062719541, -0.0081202)  # GAS ankle
L_OI_COEFFICIENTS[1, 1] = (0.043828152, -0.018551168, 0.0014643)  # GAS knee
L_OI_COEFFICIENTS[2, 1] = (0.21305311, 0.042, 0.0)  # VAS knee
L_OI_COEFFICIENTS[3, 1] = (0.30805311, 0.042, 0.0)  # RF knee
L_OI_COEFFICIENTS[3, 2] = (0.10995574, 0.035, 0.0)  # RF hip
L_OI_COEFFICIENTS[4, 2] = (0.25522126, -0.062, 0.0)  # GLU hip
L_OI_COEFFICIENTS[5, 1] = (0.081681409, -0.026, 0.0)  # HAM knee
L_OI_COEFFICIENTS[5, 2] = (0.32809737, -0.077, 0.0)  # HAM hip

A_REL, B_REL = 0.41, 5.2  # Hill constants (b in l_opt/s)
SLOPFAC, FASYMPT, SLOPLIN = 2.0, 1.5, 200.0
F_ISOM_MIN = 1e-5
Q_FULL_SPEED = 0.3  # vfact = min(1, q / 0.3)
HATZE_M, HATZE_C, HATZE_K, Q0 = 11.25, 1.373e-4, 2.9, 0.005

SETS = {  # section 2.5: what differs between the sets' muscles
    "revised": {"eta": 66200.0, "nu": 2.0, "r_pe": 1.5},
    "original": {"eta": 52700.0, "nu": 3.0, "r_pe": 1.4},
}

SQUAT = (2.5277, 0.8295, 2.5385, 0.7504)  # phi1..phi4, rad
SQUAT_L_OI = np.array([0.3127, 0.4501, 0.2848, 0.4272, 0.3661, 0.5030])  # m, 4 decimals


def geometry_angles(phi) -> np.ndarray:
    """Section 1: ankle = phi2 - phi1, knee = phi3 - phi2, hip = phi4 - phi3."""
    phi = np.asarray(phi, dtype=float)
    return phi[1:] - phi[:-1]


# ---------------------------------------------------------------- the equations


def model_md(set_name, angles, velocities, gamma, l_ce, stim) -> dict:
    """Every per-MTC quantity of MODEL.md section 2 at one state (arrays over the six
    MTCs, SOL..HAM) and the joint moments ``torque`` (ankle, knee, hip; N m)."""
    s = SETS[set_name]
    a0, a1, a2 = (L_OI_COEFFICIENTS[:, :, p] for p in range(3))
    x = np.asarray(angles)[None, :]
    l_oi = np.sum(a0 + x * (a1 + x * a2), axis=1)
    dl_dx = a1 + 2.0 * a2 * x  # (6, 3), m/rad
    v_oi = dl_dx @ np.asarray(velocities)

    # 2.2: SE and PE
    l_se = l_oi - l_ce
    k_se = F_MAX / (SE_STRAIN_AT_FMAX * L_SLACK) ** 2
    f_se = np.where(l_se > L_SLACK, k_se * (l_se - L_SLACK) ** 2, 0.0)
    l_rel = l_ce / L_OPT
    k_pe = 0.5 * F_MAX / (((1.0 + WIDTH) - s["r_pe"]) * L_OPT) ** 2
    f_pe = np.where(l_rel > s["r_pe"], k_pe * ((l_rel - s["r_pe"]) * L_OPT) ** 2, 0.0)
    f_ce = f_se - f_pe  # no muscle mass: F_SE = F_CE + F_PE

    # 2.4: Hatze
    dgamma = HATZE_M * (HATZE_C * stim - gamma)
    rho = s["eta"] * (HATZE_K - 1.0) * l_rel / (HATZE_K - l_rel)
    r = (rho * gamma) ** s["nu"]
    q = (Q0 + r) / (1.0 + r)

    # 2.3: CE force-length and inverted force-velocity
    f_isom = np.maximum(F_ISOM_MIN, 1.0 - ((l_rel - 1.0) / WIDTH) ** 2)
    a_star = np.where(l_rel <= 1.0, A_REL, A_REL * f_isom)
    vfact = np.minimum(1.0, q / Q_FULL_SPEED)
    b_star = B_REL * vfact
    fq = np.maximum(f_ce / F_MAX, 0.0) / q  # the kernel's one extension (module docstring)
    concentric = -(b_star * (f_isom + a_star) / (fq + a_star) - b_star)
    p2 = -FASYMPT * f_isom
    p1 = -(1.0 / SLOPFAC) * b_star * (f_isom + p2) ** 2 / (f_isom + a_star)
    p3 = -p1 / (f_isom + p2)
    hyperbola = p1 / (fq + p2) + p3
    tangent = vfact * SLOPLIN * (fq + p2) + p3 + 2.0 * np.sqrt(-p1 * vfact * SLOPLIN)
    linear = fq > -np.sqrt(-p1 / (vfact * SLOPLIN)) - p2
    v_rel = np.where(fq <= f_isom, concentric, np.where(linear, tangent, hyperbola))

    return {
        "l_oi": l_oi,
        "v_oi": v_oi,
        "f_se": f_se,
        "f_pe": f_pe,
        "f_ce": f_ce,
        "q": q,
        "v_ce": v_rel * L_OPT,
        "dgamma": dgamma,
        "l_se": l_se,
        "f_isom": f_isom,
        "torque": -(f_se[:, None] * dl_dx).sum(axis=0),  # tau_j = -F_SE dl_OI/dx_j
        # what the comparison's tolerances are relative to (see RTOL)
        "scale_v_oi": np.abs(dl_dx) @ np.abs(velocities),
        "scale_torque": ((f_se + F_MAX)[:, None] * np.abs(dl_dx)).sum(axis=0),
        "branch": np.where(fq <= f_isom, "concentric", np.where(linear, "linear", "hyperbola")),
        "vfact": vfact,
    }


RTOL = 1e-9
"""Relative: the same equations in a different order of operations (Horner's rule, numpy
array arithmetic against the kernel's scalar loop), so the two differ by rounding: a few
ulps (1e-16) times the conditioning of the formulas at physiological states, which is
below 1e5 (the worst: F_isom near its floor 1e-5, where it is a difference of numbers
near 1). Each quantity is compared relative to its own size plus a scale it may cancel
against: F_max for the forces (F_CE = F_SE - F_PE, F_SE from l_OI - l_CE - slack),
b_rel l_opt for the CE velocity (zero at isometric), m c for dgamma/dt (m (c STIM -
gamma)), the sum of the terms' sizes for v_OI, and for the joint moments the sum over
the MTCs of (F_SE + F_max) times the moment arm (F_SE carries the rounding of F_max's
scale: a tendon at slack may get 1e-27 N on one side and 0 on the other). A wrong constant or
term is off by far more (the mutations below: 1 % and more)."""

COMPARED = ("l_oi", "v_oi", "f_se", "f_pe", "f_ce", "q", "v_ce", "dgamma", "l_se", "f_isom")


def scales(reference) -> dict:
    ones = np.ones(6)
    return {
        "l_oi": 0.0 * ones,
        "v_oi": reference["scale_v_oi"],
        "f_se": F_MAX,
        "f_pe": F_MAX,
        "f_ce": F_MAX,
        "q": 0.0 * ones,
        "v_ce": B_REL * L_OPT,
        "dgamma": HATZE_M * HATZE_C * ones,
        "l_se": 0.0 * ones,
        "f_isom": 0.0 * ones,
        "torque": reference["scale_torque"],
    }


def disagreements(ours: dict, reference: dict) -> list[str]:
    """The quantities (``name[MTC or joint]``) where ``ours`` is off ``reference`` by more
    than RTOL of the quantity's size plus its scale."""
    off = []
    scale = scales(reference)
    for name in (*COMPARED, "torque"):
        a, b = np.asarray(ours[name]), reference[name]
        bad = np.abs(a - b) > RTOL * (np.abs(b) + scale[name])
        labels = MUSCLES if name != "torque" else ("ankle", "knee", "hip")
        off += [f"{name}[{labels[i]}]: {a[i]!r} vs {b[i]!r}" for i in np.flatnonzero(bad)]
    return off


# ---------------------------------------------------------------- the kernel's entries


def internals():
    """The package's entry points to the muscle kernel, this file's only imports of
    internal modules: ``(physics, kernel, diagram_rhs, compiled_rhs)``: the kernel's
    module (its ``pack`` and the names of the packed columns), and three functions of
    ``(table, const, angles, velocities, gamma, l_ce, stim)`` returning a dict of the
    quantities of :func:`model_md` they give."""
    from drake_jump.fast import integrator
    from drake_jump.model import physics
    from drake_jump.sim import systems

    columns = {
        "l_oi": physics.OUT_L_OI,
        "v_oi": physics.OUT_V_OI,
        "f_se": physics.OUT_F_SE,
        "f_pe": physics.OUT_F_PE,
        "f_ce": physics.OUT_F_CE,
        "q": physics.OUT_Q,
        "v_ce": physics.OUT_V_CE,
        "dgamma": physics.OUT_DGAMMA,
        "l_se": physics.OUT_L_SE,
        "f_isom": physics.OUT_F_ISOM,
    }

    def kernel(table, const, angles, velocities, gamma, l_ce, stim):
        out = np.full((6, physics.N_OUTPUTS), np.nan)
        torque = np.full(3, np.nan)
        physics.evaluate_mtcs(angles, velocities, gamma, l_ce, stim, table, const, out, torque)
        return {name: out[:, k].copy() for name, k in columns.items()} | {"torque": torque}

    def diagram_rhs(table, const, angles, velocities, gamma, l_ce, stim):
        """The MuscleTendonSystem's derivatives (scaled states: gamma / c, l_CE / l_opt)."""
        c, lopt = float(const[physics.HATZE_C]), table[:, physics.LCE_OPT].copy()
        qv = np.concatenate([[0.3], angles, [-1.0], velocities])  # toe angle and speed: any
        x = np.concatenate([gamma / c, l_ce / lopt, np.zeros(12)])
        out, torque = np.empty((6, physics.N_OUTPUTS)), np.empty(3)
        tau, xdot = np.full(4, np.nan), np.full(24, np.nan)
        systems.evaluate_muscle_system(
            qv, x, stim, 4, table, const, c, lopt, out, torque, tau, xdot
        )
        return unscaled(xdot[:6], xdot[6:12], xdot[12:18], xdot[18:24], tau, c, lopt)

    def compiled_rhs(table, const, angles, velocities, gamma, l_ce, stim):
        """The compiled path's derivatives, with a unit mass matrix and no other force
        (so that its generalized accelerations are the muscles' moments)."""
        c, lopt = float(const[physics.HATZE_C]), table[:, physics.LCE_OPT].copy()
        s = integrator.State
        q, v = np.concatenate([[0.3], angles]), np.concatenate([[-1.0], velocities])
        y = np.zeros(s.SIZE)
        y[s.Q : s.Q + 4], y[s.V : s.V + 4] = q, v
        y[s.GAMMA : s.GAMMA + 6], y[s.LCE : s.LCE + 6] = gamma / c, l_ce / lopt
        dydt = np.full(s.SIZE, np.nan)
        integrator._muscles_and_dynamics(
            q, v, y, stim, np.eye(4), np.zeros(4), np.zeros((2, 4)), np.zeros(2),
            table, const, 1.0, 0.0, dydt,
        )  # fmt: skip
        assert np.array_equal(dydt[s.Q : s.Q + 4], v)
        return unscaled(
            dydt[s.GAMMA : s.GAMMA + 6],
            dydt[s.LCE : s.LCE + 6],
            dydt[s.WMTC : s.WMTC + 6],
            dydt[s.WCE : s.WCE + 6],
            dydt[s.V : s.V + 4],
            c,
            lopt,
        )

    return physics, kernel, diagram_rhs, compiled_rhs


def unscaled(dgamma_scaled, dlce_scaled, mtc_power, ce_power, generalized_force, c, lopt):
    """The engines' derivatives as MODEL.md's quantities: dgamma/dt, v_CE, the joint
    moments (the toe's must be zero: the toe hinge has no muscle)."""
    assert generalized_force[0] == 0.0
    return {
        "dgamma": dgamma_scaled * c,
        "v_ce": dlce_scaled * lopt,
        "torque": generalized_force[1:4],
        "mtc_power": mtc_power,
        "ce_power": ce_power,
    }


PHYSICS, KERNEL, DIAGRAM_RHS, COMPILED_RHS = internals()
PACKED = {name: PHYSICS.pack(drake_jump.load_parameters(name)) for name in SETS}


# ---------------------------------------------------------------- the states


ANGLE_RANGES = ((-2.0, -0.4), (0.0, 2.0), (-2.0, 0.2))
"""rad, geometry angles (ankle, knee, hip): anatomical ankle 65-157 deg, knee 180-65 deg,
hip 65-191 deg, around the squat (-1.70, 1.71, -1.79) to the extension at take-off."""
VELOCITY_RANGE = (-25.0, 25.0)  # rad/s: beyond the push-off's joint speeds (< 20 rad/s)
STRAIN_RANGE = (-0.01, 0.05)
"""SE strain (l_SE / slack - 1): slack, to 1.6 F_max (4 % strain at F_max); with the
angles it sets l_CE = l_OI - l_SE."""
L_REL_RANGE = (0.3, 1.9)
"""l_CE / l_opt kept: the force-length range (0.44-1.56) with margins, the PE's range
(above 1.4 or 1.5) and well below Hatze's pole at k = 2.9."""


def ce_lengths(angles, strain):
    """m: l_CE from the angles and the SE strains, None when one leaves L_REL_RANGE."""
    a0, a1, a2 = (L_OI_COEFFICIENTS[:, :, p] for p in range(3))
    l_oi = np.sum(a0 + a1 * angles + a2 * np.square(angles), axis=1)
    l_ce = l_oi - L_SLACK * (1.0 + np.asarray(strain))
    l_rel = l_ce / L_OPT
    if np.any(l_rel < L_REL_RANGE[0]) or np.any(l_rel > L_REL_RANGE[1]):
        return None
    return l_ce


def check_state(set_name, angles, velocities, gamma, l_ce, stim) -> list[str]:
    """All disagreements of the kernel and of both engines' right-hand sides with
    :func:`model_md` at one state."""
    table, const = PACKED[set_name]
    args = [np.ascontiguousarray(a, dtype=float) for a in (angles, velocities, gamma, l_ce, stim)]
    reference = model_md(set_name, *args)
    ours = KERNEL(table, const, *args)
    off = disagreements(ours, reference)
    power = {  # MODEL.md 4: MTC work = int F_SE d(-l_OI), CE work = int F_CE d(-l_CE)
        "mtc_power": -reference["f_se"] * reference["v_oi"],
        "ce_power": -reference["f_ce"] * reference["v_ce"],
    }
    power_scale = {
        "mtc_power": (reference["f_se"] + F_MAX) * reference["scale_v_oi"],
        "ce_power": np.abs(reference["f_ce"]) * B_REL * L_OPT + F_MAX * RTOL,
    }
    scale = scales(reference)
    for engine, rhs in (("diagram", DIAGRAM_RHS), ("compiled", COMPILED_RHS)):
        got = rhs(table, const, *args)
        for name in ("dgamma", "v_ce", "torque"):
            b = reference[name]
            bad = np.abs(got[name] - b) > RTOL * (np.abs(b) + scale[name])
            off += [
                f"{engine} {name}[{i}]: {got[name][i]!r} vs {b[i]!r}" for i in np.flatnonzero(bad)
            ]
        for name, b in power.items():
            bad = np.abs(got[name] - b) > RTOL * (np.abs(b) + power_scale[name])
            off += [
                f"{engine} {name}[{i}]: {got[name][i]!r} vs {b[i]!r}" for i in np.flatnonzero(bad)
            ]
    return off


def uniform_states(n: int, seed: int = 20240611):
    """``n`` states of the hypothesis test's ranges, uniformly drawn (numpy, seeded)."""
    rng = np.random.default_rng(seed)
    states = []
    while len(states) < n:
        angles = np.array([rng.uniform(lo, hi) for lo, hi in ANGLE_RANGES])
        l_ce = ce_lengths(angles, rng.uniform(*STRAIN_RANGE, 6))
        if l_ce is None:
            continue
        velocities = rng.uniform(*VELOCITY_RANGE, 3)
        gamma = HATZE_C * rng.uniform(0.0, 1.0, 6)
        states.append((angles, velocities, gamma, l_ce, rng.uniform(0.0, 1.0, 6)))
    return states


STATES = uniform_states(400)

# ---------------------------------------------------------------- the tests


def test_the_geometry_convention_gives_model_md_lengths_at_the_squat():
    """MODEL.md 2.1's check of the convention: l_OI at the squat, to its 4 decimals
    (0.05 mm), from the reference's geometry and from the kernel's."""
    angles = geometry_angles(SQUAT)
    l_ce, zeros = 0.5 * SQUAT_L_OI, np.zeros(3)
    reference = model_md("revised", angles, zeros, np.zeros(6), l_ce, np.zeros(6))
    np.testing.assert_allclose(reference["l_oi"], SQUAT_L_OI, atol=5e-5)
    table, const = PACKED["revised"]
    ours = KERNEL(table, const, angles, zeros, np.zeros(6), l_ce, np.zeros(6))
    np.testing.assert_allclose(ours["l_oi"], SQUAT_L_OI, atol=5e-5)


@settings(
    max_examples=150,
    deadline=None,  # the first example compiles the engines' right-hand sides (numba)
    derandomize=True,
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)
@given(
    set_name=st.sampled_from(sorted(SETS)),
    angles=st.tuples(*(st.floats(lo, hi) for lo, hi in ANGLE_RANGES)),
    velocities=st.tuples(*[st.floats(*VELOCITY_RANGE)] * 3),
    strain=st.tuples(*[st.floats(*STRAIN_RANGE)] * 6),
    calcium=st.tuples(*[st.floats(0.0, 1.0)] * 6),  # gamma / c: STIM's range
    stim=st.tuples(*[st.floats(0.0, 1.0)] * 6),
)
def test_the_kernel_computes_model_md(set_name, angles, velocities, strain, calcium, stim):
    l_ce = ce_lengths(np.array(angles), strain)
    assume(l_ce is not None)
    gamma = HATZE_C * np.array(calcium)
    assert check_state(set_name, angles, velocities, gamma, l_ce, stim) == []


@pytest.mark.parametrize("set_name", sorted(SETS))
def test_the_kernel_computes_model_md_on_a_uniform_sample(set_name):
    """The same comparison on 400 seeded uniform states, the sample that the coverage
    and mutation tests below are about."""
    off = [hit for state in STATES for hit in check_state(set_name, *state)]
    assert off == []


REACH_THE_EXTREMES = np.array([m not in ("VAS", "GLU") for m in MUSCLES])
"""The MTCs whose l_CE reaches the force-length floor (below 0.44 or above 1.56 l_opt)
and the PE (above 1.4 or 1.5) at the angles drawn: VAS's and GLU's geometry keeps
theirs within 0.5-1.5 l_opt."""


def test_the_uniform_sample_reaches_every_branch():
    """The 400 states reach, for every MTC and set, each branch of the force-velocity
    relation (concentric, eccentric hyperbola, its linear tangent), the reduced maximal
    speed (q < 0.3), l_CE both sides of the optimum and a slack SE; and the force-length
    floor and a stretched PE for the MTCs whose geometry reaches them: so a comparison
    on them tests every term."""
    for set_name in SETS:
        seen = {key: np.zeros(6, dtype=bool) for key in ("concentric", "hyperbola", "linear")}
        seen |= {key: np.zeros(6, dtype=bool) for key in ("vfact", "short", "long", "slack")}
        extremes = {key: np.zeros(6, dtype=bool) for key in ("floor", "pe")}
        for state in STATES:
            r = model_md(set_name, *state)
            for key in ("concentric", "hyperbola", "linear"):
                seen[key] |= r["branch"] == key
            l_rel = state[3] / L_OPT
            seen["vfact"] |= r["vfact"] < 1.0
            seen["short"] |= l_rel < 1.0
            seen["long"] |= l_rel > 1.0
            seen["slack"] |= r["f_se"] == 0.0
            extremes["floor"] |= r["f_isom"] == F_ISOM_MIN
            extremes["pe"] |= r["f_pe"] > 0.0
        missing = [f"{set_name} {k}" for k, v in seen.items() if not v.all()]
        missing += [
            f"{set_name} {k}" for k, v in extremes.items() if not v[REACH_THE_EXTREMES].all()
        ]
        assert missing == [], missing


# a constant of MODEL.md changed in the packed parameters the kernel reads: the
# comparison above must find each (here on the uniform sample, revised set)
MUTATIONS = [
    # (what, packed array, row (None: the constants vector), column name, factor, quantity)
    ("dgamma/dt x 1.3 (Hatze m)", "const", None, "HATZE_M", 1.3, "dgamma"),
    ("calcium c x 1.01", "const", None, "HATZE_C", 1.01, "dgamma"),
    ("eta x 1.01", "const", None, "ETA", 1.01, "q"),
    ("nu 2 -> 2.02", "const", None, "NU", 1.01, "q"),
    ("Hatze k x 1.01", "const", None, "HATZE_K", 1.01, "q"),
    ("q0 x 1.5", "const", None, "Q0", 1.5, "q"),
    ("a_rel x 1.01", "const", None, "A_REL", 1.01, "v_ce"),
    ("b_rel x 1.01", "const", None, "B_REL", 1.01, "v_ce"),
    ("slopfac x 1.01", "const", None, "SLOPFAC", 1.01, "v_ce"),
    ("fasympt x 1.01", "const", None, "FASYMPT", 1.01, "v_ce"),
    ("sloplin x 1.01", "const", None, "SLOPLIN", 1.01, "v_ce"),
    ("q of full speed x 1.01", "const", None, "Q_FULL", 1.01, "v_ce"),
    ("F_isom floor x 10", "const", None, "FISOM_MIN", 10.0, "f_isom"),
    ("r_PE x 1.01", "const", None, "R_PE", 1.01, "f_pe"),
    ("SOL k_SE x 1.01", "table", 0, "KSE", 1.01, "f_se"),
    ("GAS k_PE x 1.01", "table", 1, "KPE", 1.01, "f_pe"),
    ("GLU slack x 1.001", "table", 4, "LSE_SLACK", 1.001, "f_se"),
    ("HAM width x 1.01", "table", 5, "WIDTH", 1.01, "f_isom"),
    ("RF F_max x 1.01 (in f = F_CE / F_max)", "table", 3, "FMAX", 1.01, "v_ce"),
    ("GAS knee a2 x 1.01", "table", 1, "COEF+5", 1.01, "l_oi"),
    ("RF hip a1 x 1.01", "table", 3, "COEF+7", 1.01, "torque"),
]


@pytest.mark.parametrize(
    ("what", "array", "row", "column", "factor", "quantity"),
    MUTATIONS,
    ids=[m[0] for m in MUTATIONS],
)
def test_the_comparison_finds_a_wrong_constant(what, array, row, column, factor, quantity):
    table, const = (a.copy() for a in PACKED["revised"])
    base, _, offset = column.partition("+")
    k = getattr(PHYSICS, base) + int(offset or 0)
    if array == "const":
        const[k] *= factor
    else:
        table[row, k] *= factor
    off = []
    for state in STATES[:100]:
        args = [np.ascontiguousarray(a, dtype=float) for a in state]
        off += disagreements(KERNEL(table, const, *args), model_md("revised", *args))
    assert any(hit.startswith(f"{quantity}[") for hit in off), (what, off[:5])
