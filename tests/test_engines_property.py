"""Property: the Diagram and the compiled evaluator simulate the same squat jump.

Both engines call one muscle kernel (drake_jump.model.physics.evaluate_mtcs), so their
agreement says nothing of the kernel itself: tests/test_muscle_equations.py compares it,
and both engines' right-hand sides built on it, with an independent evaluation of
the model's equations (MODEL.md, docs/model.md).

Drawn (hypothesis): a parameter set (``revised``, ``original``), one manipulation
(none, ``strengthen:VAS,RF:1.2``, ``tendon-compliance:ALL:1.5``, ``monoarticular-gas``,
``posture:depth=0.9``, ``one-leg``), the heel contact off or on, six switch times in a
window around run A's (SOL and GAS 30 ms earlier to 10 ms later, the others 20 ms
either way) and the ramp rate of STIM (instant, or 3 to 20 /s). The jump starts from
the static equilibrium of the manipulated model's start posture and is simulated on
both engines (the Diagram at its default accuracy, the compiled path at a tighter
tolerance than its default: ``COMPILED_RTOL``). Checked: apex within 0.01 mm, take-off
time within 0.1 ms, each MTC's work within 0.05 J (reasons at the constants).

The domain: ``original`` with ``one-leg`` has no equilibrium in the squat posture
(STIM0 would exceed 1; checked below), so it is not drawn. Without the heel contact, a
jump whose heel passes below the floor is outside the model (the floor would stop it:
that is what the heel contact models) and is rejected (``assume``). Those jumps are
also where the engines' default accuracies do not reach 0.01 mm: with the plantar
flexors switched late the foot rotates heel-down by up to 20 cm, GAS and SOL are
stretched beyond their force-length range (l_CE > (1 + width) l_opt, the CE force at
its floor, the PE carrying up to 2 Fmax), the muscles' dynamics become stiff, both
explicit integrators take microsecond steps (1e5 right-hand sides) and their apexes
are off by up to 0.05 mm (compiled, rtol 1e-6) and 0.1 mm (Diagram, 1e-4). Before the
Diagram is run, a compiled jump that needed more than 20000 right-hand sides (at the
default tolerances; a normal push-off needs 800-2500) is rejected as such a jump: of
the draws examined with their heel's height, every one that needed more had sunk its
heel 11-20 cm, so this only spares the Diagram's run of up to a minute; it does not
change the domain.

Examples: by default ``DEFAULT_EXAMPLES`` (and three explicit ones for the skeletons a
draw may miss), the same on every run (derandomised): about 25 s on a 2-core machine,
with the code generation and numba compilation of each new skeleton (revised and
original, two-legged and one-legged, with and without the heel: a few seconds at its
first use). On demand more, drawn afresh:

    DRAKE_JUMP_PROPERTY_EXAMPLES=200 .venv/bin/pytest tests/test_engines_property.py

(about 0.3 s per example: 200 in about a minute; add ``--hypothesis-show-statistics``
for the conditions drawn and the rejections, ``--hypothesis-seed=N`` to repeat a run).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, note, settings
from hypothesis import strategies as st

import drake_jump
from drake_jump import MUSCLE_NAMES


def internals():
    """The internal entry points this file needs, its only imports of internal modules:
    ``(compiled_engine, apply_manipulations)``. ``compiled_engine(model, rtol=None)``
    returns ``takeoff(switch_times, initial_state, ramp_rate)`` of the compiled evaluator
    at its default tolerances or at ``rtol`` (a record with took_off, apex_height_m,
    time_s, mtc_work_J, evaluations);
    ``apply_manipulations(parameters, strings)`` has ``.parameters``, ``.manipulations``
    and ``.settings.posture_name``."""
    from drake_jump.model.manipulations import apply_manipulations

    try:  # the evaluator called with a control (the redesign)
        from drake_jump.fast.evaluator import CompiledEvaluator

        def compiled_engine(model, rtol=None):
            evaluator = CompiledEvaluator(model, **tolerances(rtol))

            def takeoff(switch_times, initial_state, ramp_rate):
                control = drake_jump.SwitchTimeControl.create(switch_times, ramp_rate)
                return evaluator.takeoff(control, initial_state)

            return takeoff

    except ImportError:  # the evaluator called with switch times (before it)
        from drake_jump.fast.compiled import CompiledEvaluator

        def compiled_engine(model, rtol=None):
            return CompiledEvaluator(model, **tolerances(rtol)).takeoff

    def tolerances(rtol):
        return {} if rtol is None else {"rtol": rtol, "atol": rtol * 1e-2}

    return compiled_engine, apply_manipulations


DEFAULT_EXAMPLES = 40
EXAMPLES = int(os.environ.get("DRAKE_JUMP_PROPERTY_EXAMPLES", DEFAULT_EXAMPLES))

COMPILED_RTOL = 1e-8
"""The compiled path at rtol 1e-8 (atol 1e-10), the Diagram at its default accuracy.
At its default rtol (1e-6) the compiled apex is off a converged one (rtol 1e-10) by up
to 0.005 mm on most draws but by 0.012 mm on some plausible jumps of the original set
(and by 0.05 mm when the heel goes through the floor): too close to the 0.01 mm to
test against; at 1e-8 it is within 0.001 mm, for a few ms more per jump. The default
tolerances still run first, to find the stiff jumps cheaply (``STIFF_EVALUATIONS``)."""
APEX_TOLERANCE_M = 1e-5
"""0.01 mm: the Diagram's default accuracy (1e-4) is documented to give the apex within
0.01 mm of a converged run, measured within 0.004 mm on this domain; the compiled path
at ``COMPILED_RTOL`` within 0.001 mm."""
TAKEOFF_TOLERANCE_S = 1e-4
"""0.1 ms: the take-off is where the vertical floor force crosses zero, located to the
integrators' accuracy; where the force falls slowly a small force error moves it more
(measured up to 0.03 ms between the compiled path at rtol 1e-6 and at 1e-10)."""
WORK_TOLERANCE_J = 0.05
"""J per MTC: the Diagram's default accuracy is documented to give each MTC's work
within 0.05 J; the work at take-off also moves by the MTC's power there times the
take-off time's error (~500 W x 0.03 ms = 0.015 J)."""
STIFF_EVALUATIONS = 20000
"""Right-hand sides of a compiled jump beyond which it is one whose heel sank through
the floor (module docstring): a normal push-off needs 800-2500."""

RUN_A = np.array([0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
WINDOW = (
    np.array([-0.030, -0.030, -0.020, -0.020, -0.020, -0.020]),
    np.array([0.010, 0.010, 0.020, 0.020, 0.020, 0.020]),
)
"""s, around run A's switch times (SOL, GAS, VAS, RF, GLU, HAM)."""
MANIPULATIONS = (
    None,
    "strengthen:VAS,RF:1.2",
    "tendon-compliance:ALL:1.5",
    "monoarticular-gas",
    "posture:depth=0.9",
    "one-leg",
)
CONDITIONS = [
    (parameter_set, manipulation, heel)
    for parameter_set in ("revised", "original")
    for manipulation in MANIPULATIONS
    for heel in (False, True)
    if (parameter_set, manipulation) != ("original", "one-leg")
]


class Condition:
    """A manipulated model, its start, its compiled engine and its heel's height along
    a jump (built once per condition)."""

    def __init__(self, parameter_set: str, manipulation: str | None, heel: bool) -> None:
        parameters = drake_jump.load_parameters(parameter_set)
        if heel:
            parameters = parameters.with_heel_contact()
        compiled_engine, apply_manipulations = internals()
        applied = apply_manipulations(parameters, [manipulation] if manipulation else [])
        parameters = applied.parameters
        self.heel = heel
        self.model = drake_jump.Model(parameters, manipulations=applied.manipulations)
        self.initial_state = self.model.equilibrium(applied.settings.posture_name)
        self.probe = compiled_engine(self.model)
        self.takeoff = compiled_engine(self.model, rtol=COMPILED_RTOL)
        plant = self.model.jumper.plant
        self._plant, self._context = plant, plant.CreateDefaultContext()
        self._foot = plant.GetBodyByName("foot").body_frame()
        x, z = parameters.heel_contact.heel_in_foot
        self._heel_point = np.array([x, 0.0, z])

    def lowest_heel_height(self, result) -> float:
        """m: the heel's lowest height above the floor over the logged samples."""
        plant, context = self._plant, self._context
        heights = []
        for q in result.q:
            plant.SetPositions(context, q)
            p = plant.CalcPointsPositions(
                context, self._foot, self._heel_point, plant.world_frame()
            )
            heights.append(p[2, 0])
        return float(min(heights))


_CONDITIONS: dict[tuple, Condition] = {}


def condition_for(key) -> Condition:
    if key not in _CONDITIONS:
        _CONDITIONS[key] = Condition(*key)
    return _CONDITIONS[key]


switch_times = st.tuples(
    *(
        st.floats(float(t + lo), float(t + hi), allow_nan=False)
        for t, lo, hi in zip(RUN_A, *WINDOW, strict=True)
    )
)
ramp_rates = st.one_of(st.just(math.inf), st.floats(3.0, 20.0, allow_nan=False))


def test_original_one_leg_has_no_squat_equilibrium():
    """Why (original, one-leg) is not drawn: half the muscles' Fmax cannot hold the
    original set's squat."""
    with pytest.raises(drake_jump.EquilibriumError, match="STIM0 would exceed 1"):
        condition_for(("original", "one-leg", False))


@pytest.mark.heavy
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize="DRAKE_JUMP_PROPERTY_EXAMPLES" not in os.environ,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(key=st.sampled_from(CONDITIONS), times=switch_times, ramp_rate=ramp_rates)
# the skeletons a draw may miss: one-legged, and the original set's with the heel
@example(key=("revised", "one-leg", False), times=tuple(RUN_A), ramp_rate=math.inf)
@example(key=("revised", "one-leg", True), times=tuple(RUN_A), ramp_rate=8.0)
@example(key=("original", None, True), times=tuple(RUN_A - 0.01), ramp_rate=math.inf)
def test_diagram_and_compiled_evaluator_agree(key, times, ramp_rate):
    condition = condition_for(key)
    event(f"{key[0]} {key[1] or 'unmanipulated'} heel {'on' if key[2] else 'off'}")
    probe = condition.probe(list(times), condition.initial_state, ramp_rate)
    note(f"compiled: {probe.evaluations} right-hand sides at the default tolerances")
    if not condition.heel and probe.evaluations > STIFF_EVALUATIONS:
        event("rejected: stiff, heel through the floor")
        assume(False)
    fast = condition.takeoff(list(times), condition.initial_state, ramp_rate)
    note(f"compiled: apex {fast.apex_height_m!r} m, take-off {fast.time_s!r} s")
    try:
        diagram = drake_jump.simulate(
            condition.model, list(times), initial_state=condition.initial_state, ramp_rate=ramp_rate
        )
    except drake_jump.NoTakeoffError:
        assert not fast.took_off
        return
    if not condition.heel:
        lowest = condition.lowest_heel_height(diagram)
        note(f"lowest heel height {lowest!r} m")
        if lowest < 0.0:
            event("rejected: heel below the floor")
        assume(lowest >= 0.0)
    s = diagram.summary
    assert fast.took_off
    assert fast.apex_height_m == pytest.approx(s["apex_height_m"], abs=APEX_TOLERANCE_M)
    assert fast.time_s == pytest.approx(s["takeoff_time_s"], abs=TAKEOFF_TOLERANCE_S)
    work = [s["mtc_work_J"][m] for m in MUSCLE_NAMES]
    np.testing.assert_allclose(fast.mtc_work_J, work, atol=WORK_TOLERANCE_J)
