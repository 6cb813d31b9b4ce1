"""What the compiled right-hand side and integrator of the fast path share (numba).

The state layout is :class:`State` (33 entries, the same scaling as the Diagram's);
everything else a right-hand side reads is one :class:`RhsArgs` record; the
Dormand-Prince 5(4) tableau, the outcome codes, and the muscles' part of the
right-hand side (:func:`_muscles_and_dynamics`, :func:`solve_spd`).

The right-hand side and the integrator themselves (error control, steps that end
exactly at the control's breakpoints, take-off located within a step) are in
:mod:`drake_jump.fast.integrator_template`: :mod:`drake_jump.fast.codegen` copies them
into one generated module per skeleton and stimulation kernel, beside the skeleton's
terms generated from the MultibodyPlant, so that numba caches them on disk.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from drake_jump.model import physics
from drake_jump.model.physics import jit

NQ = 4
N_MUSCLES = physics.N_MUSCLES


class State:
    """Offsets of the compiled path's state vector (33 entries)."""

    Q = 0
    """Joint angles (toe, ankle, knee, hip), rad (4)."""
    V = 4
    """Joint angular velocities, rad/s (4)."""
    GAMMA = 8
    """Free calcium over its maximum, gamma / c (6)."""
    LCE = 14
    """CE length over its optimum, l_CE / l_CE,opt (6)."""
    WMTC = 20
    """Cumulative MTC work, J (6)."""
    WCE = 26
    """Cumulative CE work, J (6)."""
    WHEEL = 32
    """Cumulative work of the heel contact, J (1; zero without the contact)."""
    SIZE = 33


Q, V, GAMMA, LCE, WMTC, WCE, WHEEL = (
    State.Q,
    State.V,
    State.GAMMA,
    State.LCE,
    State.WMTC,
    State.WCE,
    State.WHEEL,
)
N_STATES = State.SIZE

STATE_SCALE = np.concatenate([np.ones(20), np.full(13, 100.0)])
"""Absolute-tolerance scale per state: work integrals (J) are ~100 times larger."""


class RhsArgs(NamedTuple):
    """What the right-hand side reads besides time and state (one record, by name)."""

    stim_parameters: np.ndarray
    """The control's kernel parameters (:meth:`~drake_jump.control.base.Control.parameters`)."""
    phase: np.ndarray
    """(6,) the kernel's phase for the current smooth segment (set by the integrator)."""
    table: np.ndarray
    """Per-MTC parameters, :func:`drake_jump.model.physics.pack`."""
    const: np.ndarray
    """Common muscle constants, :func:`drake_jump.model.physics.pack`."""
    mass: float
    """kg, whole body."""
    gravity: float
    """m/s^2."""
    heel_point: np.ndarray
    """(2,) heel point (x, z) in the foot frame, m."""
    heel_stiffness: float
    heel_dissipation: float
    heel_on: bool
    """Whether the heel contact acts (else its force and work are zero)."""
    cm_height: np.ndarray
    """(1,) scratch: the CM height at the last right-hand-side evaluation, m."""
    lowest_cm: np.ndarray
    """(1,) the lowest CM height over the accepted steps so far, m (written by the
    integrator)."""
    peak_pe_force: np.ndarray
    """(1,) the largest parallel elastic force over the accepted steps so far, N (written
    by the integrator, :func:`drake_jump.model.physics.largest_pe_force`)."""


class StepTrace(NamedTuple):
    """The accepted steps of one compiled jump (:func:`integrate`'s ``trace``), for a
    replay on the same steps (:mod:`drake_jump.fast.gradient`); rows ``0 .. count[0]-1``,
    the last one the step that ends at take-off."""

    t: np.ndarray
    """(rows,) s: each step's start."""
    h: np.ndarray
    """(rows,) s: each step's size."""
    starts: np.ndarray
    """(rows,) bool: whether the step starts a smooth segment of STIM."""
    lowest_cm: np.ndarray
    """(rows,) m: the lowest CM height of the steps before it."""
    peak_pe_force: np.ndarray
    """(rows,) N: the largest PE force of the steps before it."""
    y: np.ndarray
    """(rows, 33) the state at each step's start."""
    count: np.ndarray
    """(1,) int: the number of steps (more than the rows: too many to keep)."""

    @classmethod
    def empty(cls, rows: int = 0, n: int = 33) -> StepTrace:
        """A trace of ``rows`` rows (zero: none is kept)."""
        return cls(
            np.zeros(rows),
            np.zeros(rows),
            np.zeros(rows, dtype=np.bool_),
            np.zeros(rows),
            np.zeros(rows),
            np.zeros((rows, n)),
            np.zeros(1, dtype=np.int64),
        )


# Integration outcome codes.
TOOK_OFF, TIME_LIMIT, STEP_FAILURE, WORK_LIMIT = 0, 1, 2, 3

MAX_RHS_EVALUATIONS = 2_000_000
"""The most right-hand-side evaluations one compiled jump may take (about 2.5 s here):
a jump of the default squat optimisation takes about 1000, its stiffest candidates up
to 75,000; more means a model too stiff for the explicit integrator, and the jump ends
with WORK_LIMIT (not taken off) instead of running for hours at its smallest step."""

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Norsett & Wanner, Table 5.2).
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.array(
    [
        [0, 0, 0, 0, 0, 0],
        [1 / 5, 0, 0, 0, 0, 0],
        [3 / 40, 9 / 40, 0, 0, 0, 0],
        [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
        [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
    ]
)
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
_E = np.array(
    [
        71 / 57600,
        0,
        -71 / 16695,
        71 / 1920,
        -17253 / 339200,
        22 / 525,
        -1 / 40,
    ]
)  # b - b_hat: the embedded error estimate


@jit
def solve_spd(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """Solve a x = b for a small symmetric positive-definite ``a`` (Cholesky)."""
    n = b.shape[0]
    lower = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= lower[i, k] * lower[j, k]
            if i == j:
                lower[i, i] = math.sqrt(s)
            else:
                lower[i, j] = s / lower[j, j]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= lower[i, k] * y[k]
        y[i] = s / lower[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= lower[k, i] * x[k]
        x[i] = s / lower[i, i]


@jit
def track_extremes(y, args):
    """After an accepted step to ``y`` (whose right-hand side was evaluated last, so
    ``args.cm_height`` is its CM height): update the lowest CM height and the largest PE
    force of the jump."""
    args.lowest_cm[0] = min(args.lowest_cm[0], args.cm_height[0])
    pe = physics.largest_pe_force(y[LCE : LCE + N_MUSCLES], args.table, args.const)
    if pe > args.peak_pe_force[0]:
        args.peak_pe_force[0] = pe


@jit
def _muscles_and_dynamics(
    q, v, y, stim, mass_matrix, h, jac, bias, table, const, mass, gravity, dydt
):
    """Add the muscles' moments to ``h`` (the other generalized forces), solve
    M vdot = h and write the derivatives of the first 32 states into ``dydt``; returns
    the total vertical ground reaction force (N), mass (a_z + g)."""
    lopt = table[:, physics.LCE_OPT]
    c_max = const[physics.HATZE_C]
    gamma = y[GAMMA : GAMMA + N_MUSCLES] * c_max
    lce = y[LCE : LCE + N_MUSCLES] * lopt
    out = np.empty((N_MUSCLES, physics.N_OUTPUTS))
    torque = np.empty(3)
    physics.evaluate_mtcs(q[1:NQ], v[1:NQ], gamma, lce, stim, table, const, out, torque)
    for j in range(3):
        h[j + 1] += torque[j]
    vdot = np.empty(NQ)
    solve_spd(mass_matrix, h, vdot)
    for i in range(NQ):
        dydt[Q + i] = v[i]
        dydt[V + i] = vdot[i]
    for i in range(N_MUSCLES):
        dydt[GAMMA + i] = out[i, physics.OUT_DGAMMA] / c_max
        dydt[LCE + i] = out[i, physics.OUT_V_CE] / lopt[i]
        dydt[WMTC + i] = -out[i, physics.OUT_F_SE] * out[i, physics.OUT_V_OI]
        dydt[WCE + i] = -out[i, physics.OUT_F_CE] * out[i, physics.OUT_V_CE]
    a_z = bias[1]
    for i in range(NQ):
        a_z += jac[1, i] * vdot[i]
    return mass * (a_z + gravity)
