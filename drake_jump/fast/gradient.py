"""The gradient of a jump's objective with respect to a family's decision variables, on
the compiled path: internal numerical differentiation on the jump's own steps.

The jump is integrated once with error control, keeping its accepted steps
(:class:`~drake_jump.fast.integrator.StepTrace`). Each variable is then perturbed by a
small step, and the jump is integrated again on the *same* steps without error control
(:func:`replay` of the generated module, the right-hand side and Dormand-Prince stages
of the integrator itself): the difference quotient is then the derivative of the
discrete jump the objective was computed from, free of the noise that a change of the
adaptive step sequence puts into a plain finite difference (Bock 1981, "internal
numerical differentiation"; Hairer, Norsett & Wanner, II.6). Nothing of the model is
differentiated by hand: the replay calls the generated skeleton terms, the muscles'
kernel and the family's STIM kernel, as every jump does.

How the steps follow a perturbation:

- STIM is smooth between the control's breakpoints (switches, ends of ramps, nodes). A
  perturbed control's breakpoints move: every step of the segment that starts at a
  moved breakpoint moves with it, and the last step before each breakpoint stretches or
  shrinks to meet it. The last step ends at the recorded take-off time.
- Take-off: the objective is read at the recorded take-off time, not at the perturbed
  jump's own. That is exact to first order for the apex: along the push-off,
  d/dt (z + vz^2 / 2g) = vz Fz / (m g), which is zero where the ground force Fz is.
- Each replay starts at the first step whose STIM (at any stage) or whose start or size
  differs (:func:`first_change`): a switch at 0.1 s of a 0.35 s push-off replays
  about three quarters of the jump.
- A perturbation that adds breakpoints (a level that was its neighbour's, in the
  free-form family; two switches at one time split apart) splits the steps there, and
  both controls are replayed on the split steps.
- A stiff jump (its steps limited by stability, :data:`STIFF_REJECTIONS`) and a jump
  that does not take off are differentiated by central differences of whole jumps.
- Where a perturbation changes the breakpoints otherwise (a ramp's end crossing
  take-off), the step is taken the other way (the
  derivative is then one-sided, :attr:`ObjectiveGradient.one_sided`); where both ways
  do, the variable is differentiated by central differences of whole jumps
  (:attr:`ObjectiveGradient.whole_jumps`).

Accuracy: docs/gradients.md (against central differences of whole jumps at tight
tolerances).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from drake_jump.control.base import Control, DecisionVariables
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.fast.integrator import StepTrace
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.skeleton import apex_height
from drake_jump.sim.evaluator import JumpOutcome

RELATIVE_STEP = 1e-6
"""The perturbation of each variable, in units of its scale (about 0.02-0.05 ms of a
switch time): small enough that the quotient's truncation error (first order) is about
1e-6 of the derivative, large enough that rounding (about 1e-16 of the apex over the
step) stays below it (docs/gradients.md)."""

WHOLE_JUMP_STEP = 1e-2
"""The step of the central differences of whole jumps (units of each variable's scale:
0.2 ms of a switch time), where the steps cannot follow a perturbation or are stiff."""

STIFF_REJECTIONS = 1.0
"""Rejected steps per accepted step above which a jump's steps are limited by the
explicit integrator's stability, not its accuracy (a jump that loads its PE elements
with kilonewtons: 2-2.5 rejected per accepted step and 3000 steps, against 0.3-0.4 and
about 110 for the jumps near an optimum). On such steps a replay's quotient is the
derivative of a scheme at its stability limit, not of the jump (1159 against 0.24 m/s
at rtol 1e-6; equal only at rtol 1e-12): the gradient is then taken by central
differences of whole jumps."""

STIFF_PE_FORCE_N = 1000.0
"""N: a jump whose parallel elastic elements carry more than this is stiff too, at any
tolerance (those elements only keep the joints from overextending, steeply: such a jump
takes 170,000-290,000 steps of 10 ns at rtol 1e-10, and its replayed quotient still
differs from central differences by a factor of two there). Near an optimum they carry
nothing."""

Objective = Callable[[JumpOutcome], float]


def apex_of(outcome: JumpOutcome) -> float:
    """The plain objective: the apex height (m)."""
    return outcome.apex_height_m


@dataclass(frozen=True)
class ObjectiveGradient:
    """An objective's value and gradient at one decision vector."""

    value: float
    """The objective (m) of the jump at ``x``."""
    gradient: np.ndarray
    """(n,) d objective / d x_i (m per unit of each variable; m/s for times); NaN for a
    jump that ended on the engine's work limit (too stiff to integrate)."""
    outcome: JumpOutcome
    one_sided: tuple[str, ...] = ()
    """Variables whose derivative is one-sided here (a perturbation one way changes the
    order or number of breakpoints): the side whose steps follow it is used."""
    whole_jumps: tuple[str, ...] = ()
    """Variables differentiated by central differences of whole jumps (neither side's
    steps follow a perturbation)."""
    replayed_fraction: float = 0.0
    """The replayed steps over the jump's steps, summed over the variables."""

    @property
    def norm(self) -> float:
        return float(np.linalg.norm(self.gradient))


def _nodes(control: Control, stim0: Sequence[float], end: float) -> np.ndarray:
    """The breakpoints that start a segment before ``end`` (s), sorted, no repeats."""
    b = np.asarray(control.breakpoints(stim0), float)
    return np.unique(b[(b > 0.0) & (b < end)])


def _moved_steps(
    trace: StepTrace, segment: np.ndarray, nodes: np.ndarray, nodes2: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """The steps' starts and sizes when the segment starts ``nodes`` move to ``nodes2``
    (the first segment starts at 0 and the last step ends at take-off, neither moves):
    each step moves with its segment, a segment's first step starts exactly at its new
    start (a knot's STIM is read there), and the last of each ends exactly at the next
    one. None when a step would shrink to less than half its size."""
    n = int(trace.count[0])
    start = np.concatenate([[0.0], nodes])
    start2 = np.concatenate([[0.0], nodes2])
    end = float(trace.t[n - 1] + trace.h[n - 1])
    shift = start2 - start
    t0 = trace.t[:n].copy()
    h = trace.h[:n].copy()
    moved = shift[segment] != 0.0  # a step of an unmoved segment keeps its exact numbers
    t0[moved] += shift[segment[moved]]
    first = np.flatnonzero(trace.starts[:n])
    t0[first] = start2[segment[first]]
    last = np.flatnonzero(np.append(trace.starts[1:n], True))
    ends = np.append(start2[1:], end)[segment[last]]
    changed = moved[last] | (np.append(shift[1:], 0.0)[segment[last]] != 0.0)
    h[last[changed]] = ends[changed] - t0[last[changed]]
    if np.any(h < 0.5 * trace.h[:n]):
        return None
    return t0, h


def _with_nodes(trace: StepTrace, extra: np.ndarray) -> tuple[StepTrace, np.ndarray]:
    """``trace`` with each step that contains one of the times ``extra`` (s, sorted, new
    breakpoints) split there, the second part starting a segment; and, per new step,
    the row of ``trace`` it comes from (its state is known only where it is the same
    step: a replay starts at such a row)."""
    n = int(trace.count[0])
    t, h = trace.t[:n], trace.h[:n]
    rows, t0, h0, starts = [], [], [], []
    k = 0
    for j in range(n):
        a, b = t[j], t[j] + h[j]
        rows.append(j), t0.append(a), starts.append(bool(trace.starts[j]))
        while k < len(extra) and extra[k] <= a:
            k += 1
        cut = a
        while k < len(extra) and extra[k] < b:
            h0.append(extra[k] - cut)
            rows.append(-1), t0.append(extra[k]), starts.append(True)
            cut = extra[k]
            k += 1
        h0.append(b - cut if cut != a else h[j])
    m = len(rows)
    split = StepTrace.empty(m, trace.y.shape[1])
    source = np.array(rows)
    kept = source >= 0
    split.t[:] = t0
    split.h[:] = h0
    split.starts[:] = starts
    split.y[kept] = trace.y[source[kept]]
    split.y[~kept] = np.nan
    split.lowest_cm[kept] = trace.lowest_cm[source[kept]]
    split.peak_pe_force[kept] = trace.peak_pe_force[source[kept]]
    split.count[0] = m
    return split, source


class GradientEvaluator:
    """Objective values and gradients of one model's jumps on the compiled path."""

    def __init__(self, evaluator: CompiledEvaluator, relative_step: float = RELATIVE_STEP):
        if not isinstance(evaluator, CompiledEvaluator):
            raise TypeError("a GradientEvaluator needs the compiled engine's evaluator")
        self.evaluator = evaluator
        self.relative_step = float(relative_step)
        self._rows = 512

    def _traced(self, control: Control, init: InitialState):
        while True:
            trace = StepTrace.empty(self._rows)
            takeoff = self.evaluator.takeoff(control, init, trace)
            if int(trace.count[0]) <= self._rows:
                return takeoff, trace
            self._rows = int(trace.count[0]) + 64

    def _outcome(self, variables: DecisionVariables, x: np.ndarray, init: InitialState):
        return self.evaluator(variables.control(x), init)

    def __call__(
        self,
        variables: DecisionVariables,
        x: Sequence[float],
        initial_state: InitialState,
        objective: Objective = apex_of,
    ) -> ObjectiveGradient:
        """The objective and its gradient at ``x`` (within the variables' bounds)."""
        x = np.asarray(x, float)
        init = initial_state
        stim0 = np.asarray(init.stim0, float)
        control = variables.control(x)
        takeoff, trace = self._traced(control, init)
        outcome = JumpOutcome(
            takeoff.apex_height_m,
            takeoff.time_s,
            takeoff.took_off,
            takeoff.lowest_cm_height_m,
            takeoff.peak_pe_force_N,
        )
        value = objective(outcome)
        specs = variables.variables
        lower = np.array([v.lower for v in specs])
        upper = np.array([v.upper for v in specs])
        scale = np.array([v.scale for v in specs])
        names = [v.name for v in specs]
        gradient = np.zeros(len(x))
        n = int(trace.count[0])
        nodes = _nodes(control, stim0, takeoff.time_s) if takeoff.took_off else None
        steps_ok = (
            takeoff.took_off
            and n > 0
            and np.array_equal(nodes, trace.t[1:n][trace.starts[1:n]])
            and bool(trace.starts[0])
        )
        if takeoff.work_limit:  # too stiff to integrate: no gradient (a failed candidate)
            return ObjectiveGradient(value, np.full(len(x), np.nan), outcome, (), ())
        if steps_ok:
            segments = int(np.count_nonzero(trace.starts[:n]))
            rejected = (takeoff.evaluations - 1 - segments - 6 * n) / 6
            stiff = rejected > STIFF_REJECTIONS * n or takeoff.peak_pe_force_N > STIFF_PE_FORCE_N
            steps_ok = not stiff
        if not steps_ok:  # no take-off, stiff steps (or steps unlike the breakpoints)
            for i in range(len(x)):
                gradient[i] = self._central(variables, x, i, scale, lower, upper, init, objective)
            return ObjectiveGradient(value, gradient, outcome, (), tuple(names))
        compiled = self.evaluator.compiled(control.kernel)
        parameters = control.parameters(stim0)
        segment = np.cumsum(trace.starts[:n]) - 1
        one_sided: list[str] = []
        whole: list[str] = []
        replayed = 0
        for i in range(len(x)):
            step = self.relative_step * scale[i]
            sides = (step, -step) if x[i] + step <= upper[i] else (-step, step)
            found = self._perturbation(
                variables, x, i, sides, lower, upper, nodes, stim0, takeoff, trace, segment
            )
            if found is None:
                whole.append(names[i])
                gradient[i] = self._central(variables, x, i, scale, lower, upper, init, objective)
                continue
            delta, other, nodes2, kind, moved_steps = found
            if delta != sides[0]:
                one_sided.append(names[i])
            p2 = other.parameters(stim0)
            if kind == "moved":
                t0, h = moved_steps
                start = int(compiled.first_change(trace, t0, h, parameters, p2))
                if start >= n:
                    continue  # nothing changes before take-off
                replayed += n - start
                before = value
                after = objective(self._replayed(compiled, trace, start, t0, h, other, init))
            else:
                # both controls on the steps split at the new breakpoints, from the last
                # recorded state before the first difference
                split, source = _with_nodes(trace, nodes2[~np.isin(nodes2, nodes)])
                m = int(split.count[0])
                start = int(compiled.first_change(split, split.t, split.h, parameters, p2))
                if start >= m:
                    continue
                while source[start] < 0:
                    start -= 1
                replayed += 2 * (m - start) * n / m
                before = objective(
                    self._replayed(compiled, split, start, split.t, split.h, control, init)
                )
                after = objective(
                    self._replayed(compiled, split, start, split.t, split.h, other, init)
                )
            gradient[i] = (after - before) / delta
        return ObjectiveGradient(
            value,
            gradient,
            outcome,
            tuple(one_sided),
            tuple(whole),
            replayed / n,
        )

    @staticmethod
    def _perturbation(variables, x, i, sides, lower, upper, nodes, stim0, takeoff, trace, segment):
        """The first of the steps ``sides`` of variable ``i`` whose breakpoints the
        recorded steps can follow: (step, control, its breakpoints, ``moved`` or
        ``added``, the moved steps' starts and sizes), or None."""
        for delta in sides:
            if not lower[i] <= x[i] + delta <= upper[i]:
                continue
            moved = x.copy()
            moved[i] += delta
            other = variables.control(moved)
            nodes2 = _nodes(other, stim0, takeoff.time_s)
            if len(nodes2) == len(nodes):  # the breakpoints move (a switch, a ramp)
                steps = _moved_steps(trace, segment, nodes, nodes2)
                if steps is not None:
                    return delta, other, nodes2, "moved", steps
            elif len(nodes2) > len(nodes) and np.isin(nodes, nodes2).all():
                return delta, other, nodes2, "added", None  # a level, a tie split
        return None

    def _replayed(self, compiled, trace, start, t0, h, control, init) -> JumpOutcome:
        """The outcome of ``control`` replayed on ``trace``'s steps (moved to ``t0``,
        ``h``) from row ``start``, read at the end of the last step."""
        args = self.evaluator.args(control, init)
        y = compiled.replay(trace, start, t0, h, control.parameters(init.stim0), args)
        z, vz = self.evaluator._cm_height_velocity(compiled.skeleton_terms, y)
        end = float(trace.t[int(trace.count[0]) - 1] + trace.h[int(trace.count[0]) - 1])
        return JumpOutcome(
            apex_height(z, vz), end, True, float(args.lowest_cm[0]), float(args.peak_pe_force[0])
        )

    def _central(self, variables, x, i, scale, lower, upper, init, objective) -> float:
        """Central differences of whole jumps (one-sided at a bound)."""
        step = WHOLE_JUMP_STEP * scale[i]
        hi = min(x[i] + step, upper[i])
        lo = max(x[i] - step, lower[i])
        if hi <= lo:
            return 0.0
        a, b = x.copy(), x.copy()
        a[i], b[i] = lo, hi
        fa = objective(self._outcome(variables, a, init))
        fb = objective(self._outcome(variables, b, init))
        if not (math.isfinite(fa) and math.isfinite(fb)):
            return math.nan
        return (fb - fa) / (hi - lo)


__all__ = ["GradientEvaluator", "ObjectiveGradient", "RELATIVE_STEP", "apex_of"]
