"""Template of the right-hand side and the Dormand-Prince integrator of the fast path.

This file is not imported: :mod:`drake_jump.fast.codegen` copies it into one generated
module per (skeleton, stimulation kernel), replacing the block between the
``# <bindings>`` markers by the generated ``skeleton_terms`` and by imports of the
family's kernel functions under the names ``stimulation`` and ``segment``. Every
function is then a plain module-level numba function calling the others by name, so
numba caches the compiled integrator on disk (once per machine, not once per process).

Arrays are copied element by element, never by slice assignment (``y[:] = z``): numba
compiles a slice assignment's shape-mismatch error message, string formatting and all,
which took about 2.5 s of the first compilation.

``skeleton_terms(q, v, heel_point, M, h, cm, jac, bias, heel)`` fills the mass matrix M
(4, 4), the generalized forces other than the muscles' ``h = tau_gravity - C(q, v) v``
(4,), the CM position (x, z) (2,), the CM Jacobian rows (x, z) (2, 4), the CM bias
acceleration (x, z) (2,) and, for a point of the foot (``heel_point``), its height and
the vertical row of its Jacobian (``heel`` (5,)). The muscles are
:func:`drake_jump.model.physics.evaluate_mtcs` and STIM the control family's kernel
(:attr:`drake_jump.control.base.Control.kernel`): the functions the Drake systems call.
"""

import math

import numpy as np

from drake_jump.fast.integrator import (
    _A,
    _C,
    _E,
    GAMMA,
    LCE,
    N_MUSCLES,
    NQ,
    STEP_FAILURE,
    TIME_LIMIT,
    TOOK_OFF,
    WHEEL,
    WORK_LIMIT,
    Q,
    RhsArgs,
    V,
    _muscles_and_dynamics,
    track_extremes,
)
from drake_jump.model import physics
from drake_jump.model.physics import jit

# <bindings>


def skeleton_terms(q, v, heel_point, M, h, cm, jac, bias, heel):
    """Replaced by the generated skeleton terms."""
    raise NotImplementedError


def stimulation(t, parameters, phase, out):
    """Replaced by the family kernel's ``stimulation``."""
    raise NotImplementedError


def segment(t, parameters, phase):
    """Replaced by the family kernel's ``segment``."""
    raise NotImplementedError


# </bindings>


@jit
def rhs(t, y, args, dydt):
    """The right-hand side with STIM from the family kernel's ``stimulation``; returns
    the total vertical ground force (toe + heel, N), zero at take-off."""
    q = y[Q : Q + NQ]
    v = y[V : V + NQ]
    mass_matrix = np.empty((NQ, NQ))
    h = np.empty(NQ)
    cm = np.empty(2)
    jac = np.empty((2, NQ))
    bias = np.empty(2)
    heel = np.empty(NQ + 1)
    skeleton_terms(q, v, args.heel_point, mass_matrix, h, cm, jac, bias, heel)
    args.cm_height[0] = cm[1]
    force = 0.0
    v_z = 0.0
    if args.heel_on:
        for i in range(NQ):
            v_z += heel[1 + i] * v[i]
        force = physics.heel_normal_force(heel[0], v_z, args.heel_stiffness, args.heel_dissipation)
        for i in range(NQ):
            h[i] += heel[1 + i] * force
    stim = np.empty(N_MUSCLES)
    stimulation(t, args.stim_parameters, args.phase, stim)
    dydt[WHEEL] = force * v_z
    return _muscles_and_dynamics(
        q,
        v,
        y,
        stim,
        mass_matrix,
        h,
        jac,
        bias,
        args.table,
        args.const,
        args.mass,
        args.gravity,
        dydt,
    )


@jit
def dopri_step(t, y, k1, h, args, y_new, err, k):
    """One Dormand-Prince step of size h from (t, y) with k1 = rhs(t, y); stages into k
    (7, n); returns the vertical force at y_new, whose derivative is k[6] (FSAL)."""
    n = y.shape[0]
    for i in range(n):
        k[0, i] = k1[i]
    ytmp = np.empty(n)
    fz = 0.0
    for s in range(1, 7):
        for i in range(n):
            acc = 0.0
            for r in range(s):
                acc += _A[s, r] * k[r, i]
            ytmp[i] = y[i] + h * acc
        if s == 6:
            for i in range(n):
                y_new[i] = ytmp[i]
        fz = rhs(t + _C[s] * h, ytmp, args, k[s])
    for i in range(n):
        acc = 0.0
        for s in range(7):
            acc += _E[s] * k[s, i]
        err[i] = h * acc
    return fz


@jit
def _record(trace, count, t, h, y, starts, args):
    """Write an accepted step (start ``t``, size ``h``, state ``y`` at its start, whether
    it starts a smooth segment, the extremes so far) as row ``count`` of ``trace``."""
    if count >= trace.t.shape[0]:
        return count + 1  # more steps than rows: counted, not written (the trace is void)
    trace.t[count] = t
    trace.h[count] = h
    trace.starts[count] = starts
    trace.lowest_cm[count] = args.lowest_cm[0]
    trace.peak_pe_force[count] = args.peak_pe_force[0]
    for i in range(y.shape[0]):
        trace.y[count, i] = y[i]
    return count + 1


@jit
def integrate(y0, args, breakpoints, max_time, rtol, atol, scale, max_evaluations, trace):
    """Dormand-Prince with error control from t = 0 until the vertical ground force
    returned by ``rhs(t, y, args, dydt)`` falls to zero (located within the step by the
    Illinois method), or until ``max_time``.

    ``trace`` (:class:`~drake_jump.fast.integrator.StepTrace`) receives the accepted
    steps, the last one the step to take-off, when it has rows for them (zero rows: none
    is kept); ``trace.count[0]`` is then the number of steps.

    ``breakpoints`` (sorted) are the times where STIM is not smooth: steps end exactly
    there, and ``segment(t, parameters, phase)`` updates the phase in ``args`` for the
    smooth segment that starts at t. Stops with WORK_LIMIT once more than
    ``max_evaluations`` RHS evaluations were made (the evaluator's default:
    ``MAX_RHS_EVALUATIONS``). Returns (outcome code, t, y, vertical force, number of RHS
    evaluations); ``args.lowest_cm`` and ``args.peak_pe_force`` hold the lowest CM
    height and the largest PE force of the accepted steps.
    """
    n = y0.shape[0]
    y = y0.copy()
    t = 0.0
    k1 = np.empty(n)
    k = np.empty((7, n))
    y_new = np.empty(n)
    err = np.empty(n)
    fz = rhs(t, y, args, k1)
    track_extremes(y, args)
    evals = 1
    h = 1e-4
    ib = 0
    trace.count[0] = 0
    nb = breakpoints.shape[0]
    while True:
        # the segment [t, t_end]: STIM is smooth within it
        while ib < nb and breakpoints[ib] <= t:
            ib += 1
        segment(t, args.stim_parameters, args.phase)
        t_end = breakpoints[ib] if ib < nb else max_time
        if t_end > max_time:
            t_end = max_time
        # the derivative at the segment's start, with its STIM
        fz = rhs(t, y, args, k1)
        evals += 1
        first = True
        while t < t_end:
            last = False
            if t + h >= t_end:
                h = t_end - t
                last = True
            fz_new = dopri_step(t, y, k1, h, args, y_new, err, k)
            evals += 6
            enorm = 0.0
            for i in range(n):
                tol = atol * scale[i] + rtol * max(abs(y[i]), abs(y_new[i]))
                enorm = max(enorm, abs(err[i]) / tol)
            if not math.isfinite(enorm):
                enorm = 1e10
            if enorm <= 1.0:
                if fz > 0.0 and fz_new <= 0.0:
                    # take-off inside this step: find h* with Fz(step(h*)) = 0 (Illinois)
                    lo, hi, f_lo, f_hi = 0.0, h, fz, fz_new
                    side = 0
                    for _ in range(60):
                        hm = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
                        fm = dopri_step(t, y, k1, hm, args, y_new, err, k)
                        evals += 6
                        if fm > 0.0:
                            lo, f_lo = hm, fm
                            if side == -1:
                                f_hi *= 0.5
                            side = -1
                        else:
                            hi, f_hi = hm, fm
                            if side == 1:
                                f_lo *= 0.5
                            side = 1
                        if hi - lo < 1e-12 or abs(fm) < 1e-9:
                            break
                    fz_hi = dopri_step(t, y, k1, hi, args, y_new, err, k)
                    evals += 6
                    trace.count[0] = _record(trace, trace.count[0], t, hi, y, first, args)
                    return TOOK_OFF, t + hi, y_new.copy(), fz_hi, evals
                if trace.t.shape[0] > 0:
                    trace.count[0] = _record(trace, trace.count[0], t, h, y, first, args)
                first = False
                t = t_end if last else t + h
                for i in range(n):
                    y[i] = y_new[i]
                    k1[i] = k[6, i]
                # the last stage was evaluated at y_new (FSAL): its CM height
                track_extremes(y, args)
                fz = fz_new
                factor = 0.9 * max(enorm, 1e-10) ** -0.2
            else:
                factor = max(0.2, 0.9 * enorm**-0.2)
            h = h * min(5.0, max(0.2, factor))
            if h < 1e-12:
                return STEP_FAILURE, t, y, fz, evals
            if evals > max_evaluations:
                return WORK_LIMIT, t, y, fz, evals
        if t >= max_time:
            return TIME_LIMIT, t, y, fz, evals


@jit
def replay(trace, start, t0, h, stim_parameters, args):
    """The state after the recorded steps ``start`` .. ``trace.count[0] - 1`` of
    ``trace``, started from the recorded state of step ``start``, with the steps' starts
    ``t0`` and sizes ``h`` (each (n_steps,); the recorded ones, or those of a perturbed
    control) and the kernel parameters ``stim_parameters``; no error control, no event
    location: the same arithmetic as the recorded run where nothing differs. A step that
    starts a segment sets the kernel's phase and evaluates its first stage afresh, as
    :func:`integrate` does; ``args.lowest_cm`` and ``args.peak_pe_force`` start from the
    recorded extremes at ``start`` and are tracked over the replayed steps."""
    n = trace.y.shape[1]
    y = np.empty(n)
    for i in range(n):
        y[i] = trace.y[start, i]
    args.lowest_cm[0] = trace.lowest_cm[start]
    args.peak_pe_force[0] = trace.peak_pe_force[start]
    k1 = np.empty(n)
    k = np.empty((7, n))
    y_new = np.empty(n)
    err = np.empty(n)
    own = RhsArgs(
        stim_parameters,
        args.phase,
        args.table,
        args.const,
        args.mass,
        args.gravity,
        args.heel_point,
        args.heel_stiffness,
        args.heel_dissipation,
        args.heel_on,
        args.cm_height,
        args.lowest_cm,
        args.peak_pe_force,
    )
    for j in range(start, trace.count[0]):
        if j == start or trace.starts[j]:
            segment(t0[j], stim_parameters, own.phase)
            rhs(t0[j], y, own, k1)
        dopri_step(t0[j], y, k1, h[j], own, y_new, err, k)
        for i in range(n):
            y[i] = y_new[i]
            k1[i] = k[6, i]
        if j < trace.count[0] - 1:  # the last step ends at take-off: not an accepted step
            track_extremes(y, own)
    return y


@jit
def first_change(trace, t0, h, parameters, changed):
    """The first recorded step whose start, size or STIM at any stage differs between
    the recorded run (its own parameters ``parameters``) and a perturbed one (steps
    ``t0``, ``h``, parameters ``changed``); ``trace.count[0]`` when none does."""
    phase_a = np.zeros(N_MUSCLES)
    phase_b = np.zeros(N_MUSCLES)
    out_a = np.empty(N_MUSCLES)
    out_b = np.empty(N_MUSCLES)
    for j in range(trace.count[0]):
        if t0[j] != trace.t[j] or h[j] != trace.h[j]:
            return j
        if j == 0 or trace.starts[j]:
            segment(trace.t[j], parameters, phase_a)
            segment(t0[j], changed, phase_b)
        for s in range(7):
            stimulation(trace.t[j] + _C[s] * trace.h[j], parameters, phase_a, out_a)
            stimulation(t0[j] + _C[s] * h[j], changed, phase_b, out_b)
            for i in range(N_MUSCLES):
                if out_a[i] != out_b[i]:
                    return j
    return trace.count[0]


@jit
def series(trace, y_end, t_end, args, ts, ys, stims, outs, fzs):
    """The time series of a traced jump (:func:`integrate` with a ``trace``): at the start
    of every recorded step and at its end ``t_end`` (state ``y_end``), the time, the
    state, STIM, the MTC outputs (:func:`drake_jump.model.physics.evaluate_mtcs`) and the
    vertical ground force, into rows ``0 .. trace.count[0]`` of the arrays given (as
    many rows as the steps and one). The same functions as the jump's right-hand side:
    nothing is integrated again."""
    n = trace.count[0]
    m = y_end.shape[0]
    y = np.empty(m)
    dydt = np.empty(m)
    st = np.empty(N_MUSCLES)
    gamma = np.empty(N_MUSCLES)
    lce = np.empty(N_MUSCLES)
    out = np.empty((N_MUSCLES, physics.N_OUTPUTS))
    torque = np.empty(3)
    c_max = args.const[physics.HATZE_C]
    for j in range(n + 1):
        t = trace.t[j] if j < n else t_end
        for i in range(m):
            y[i] = trace.y[j, i] if j < n else y_end[i]
        if j < n and (j == 0 or trace.starts[j]):
            segment(t, args.stim_parameters, args.phase)
        fzs[j] = rhs(t, y, args, dydt)
        stimulation(t, args.stim_parameters, args.phase, st)
        for i in range(N_MUSCLES):
            st[i] = min(1.0, max(0.0, st[i]))
            gamma[i] = y[GAMMA + i] * c_max
            lce[i] = y[LCE + i] * args.table[i, physics.LCE_OPT]
        physics.evaluate_mtcs(
            y[1:NQ], y[NQ + 1 : 2 * NQ], gamma, lce, st, args.table, args.const, out, torque
        )
        ts[j] = t
        for i in range(m):
            ys[j, i] = y[i]
        for i in range(N_MUSCLES):
            stims[j, i] = st[i]
            for c in range(physics.N_OUTPUTS):
                outs[j, i, c] = out[i, c]
