"""Template of the explorer's recording integrator (not imported as it is).

:func:`drake_jump.explorer.engine._recorder` copies it into one generated module per
compiled jump module of :mod:`drake_jump.fast.codegen`, replacing its block of bindings
(between the markers below) by an import of that module's ``rhs``, ``dopri_step``,
``segment`` and ``stimulation``, so that numba caches the recorder on disk as it does
the jump (once per machine, not about 5 s in every process).

``integrate`` is the jump module's ``integrate`` (the same steps, the same take-off)
that also records, at every accepted step and at take-off, t, the state, STIM, the MTC
outputs (:func:`drake_jump.model.physics.evaluate_mtcs`) and the vertical ground force
into the arrays it is given; returns (code, t, y, number recorded, evaluations).
"""

import math

import numpy as np

from drake_jump.fast.integrator import (
    GAMMA,
    LCE,
    N_MUSCLES,
    NQ,
    STEP_FAILURE,
    TIME_LIMIT,
    TOOK_OFF,
    WORK_LIMIT,
    track_extremes,
)
from drake_jump.model import physics
from drake_jump.model.physics import jit

# <bindings>


def rhs(t, y, args, dydt):
    """Replaced by the jump module's."""
    raise NotImplementedError


def dopri_step(t, y, k1, h, args, y_new, err, k):
    """Replaced by the jump module's."""
    raise NotImplementedError


def segment(t, parameters, phase):
    """Replaced by the jump module's."""
    raise NotImplementedError


def stimulation(t, parameters, phase, out):
    """Replaced by the jump module's."""
    raise NotImplementedError


# </bindings>


@jit
def store(j, t, y, fz, args, ts, ys, stims, outs, fzs):
    ts[j] = t
    for i in range(y.shape[0]):
        ys[j, i] = y[i]
    st = np.empty(N_MUSCLES)
    stimulation(t, args.stim_parameters, args.phase, st)
    for i in range(N_MUSCLES):
        stims[j, i] = min(1.0, max(0.0, st[i]))
    gamma = np.empty(N_MUSCLES)
    lce = np.empty(N_MUSCLES)
    for i in range(N_MUSCLES):
        gamma[i] = y[GAMMA + i] * args.const[physics.HATZE_C]
        lce[i] = y[LCE + i] * args.table[i, physics.LCE_OPT]
    out = np.empty((N_MUSCLES, physics.N_OUTPUTS))
    torque = np.empty(3)
    physics.evaluate_mtcs(
        y[1:NQ], y[NQ + 1 : 2 * NQ], gamma, lce, st, args.table, args.const, out, torque
    )
    for i in range(N_MUSCLES):
        for c in range(physics.N_OUTPUTS):
            outs[j, i, c] = out[i, c]
    fzs[j] = fz


@jit
def integrate(
    y0,
    args,
    breakpoints,
    max_time,
    rtol,
    atol,
    scale,
    max_evaluations,
    ts,
    ys,
    stims,
    outs,
    fzs,
):
    n = y0.shape[0]
    cap = ts.shape[0]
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
    nb = breakpoints.shape[0]
    j = 0
    while True:
        while ib < nb and breakpoints[ib] <= t:
            ib += 1
        segment(t, args.stim_parameters, args.phase)
        t_end = breakpoints[ib] if ib < nb else max_time
        if t_end > max_time:
            t_end = max_time
        fz = rhs(t, y, args, k1)
        evals += 1
        if j < cap:
            store(j, t, y, fz, args, ts, ys, stims, outs, fzs)
            j += 1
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
                    if j >= cap:
                        j = cap - 1
                    store(j, t + hi, y_new, max(fz_hi, 0.0), args, ts, ys, stims, outs, fzs)
                    j += 1
                    return TOOK_OFF, t + hi, y_new.copy(), j, evals
                t = t_end if last else t + h
                for i in range(n):
                    y[i] = y_new[i]
                    k1[i] = k[6, i]
                track_extremes(y, args)
                fz = fz_new
                if j < cap:
                    store(j, t, y, fz, args, ts, ys, stims, outs, fzs)
                    j += 1
                factor = 0.9 * max(enorm, 1e-10) ** -0.2
            else:
                factor = max(0.2, 0.9 * enorm**-0.2)
            h = h * min(5.0, max(0.2, factor))
            if h < 1e-12:
                return STEP_FAILURE, t, y, j, evals
            if evals > max_evaluations:
                return WORK_LIMIT, t, y, j, evals
        if t >= max_time:
            return TIME_LIMIT, t, y, j, evals
