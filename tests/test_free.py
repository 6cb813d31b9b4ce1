"""Free-form stimulation: the family's STIM and knots, the one-switch control inside it,
the two engines on free controls, its decision variables and its optimisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_jump.control.free import (
    DEFAULT_INITIAL_SWITCH_TIMES,
    MAX_NODES,
    FreeStimulationControl,
    FreeStimulationVariables,
    stimulation_knots,
)
from drake_jump.control.registry import control_from_dict
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.sim.evaluator import DiagramEvaluator
from drake_jump.util.errors import InputError

STIM0 = [0.05, 0.06, 0.07, 0.08, 0.09, 0.1]


@pytest.fixture(scope="module")
def start(model):
    return model.initial_state(None, None, FreeStimulationControl)


@pytest.fixture(scope="module")
def compiled(model):
    return CompiledEvaluator(model)


def pulse_control(max_rate: float = math.inf) -> FreeStimulationControl:
    """A control far from one switch: intermediate levels, a pulse and early switch-offs."""
    levels = np.ones((6, 8))
    levels[0, 5:] = 0.3  # SOL off early
    levels[3, 2] = 0.0  # RF pulse down
    levels[3, 3] = 0.6
    levels[5, 4:] = [0.8, 0.5, 0.2, 0.0]  # HAM ramps down
    return FreeStimulationControl.create(
        DEFAULT_INITIAL_SWITCH_TIMES, levels, nodes=8, max_rate=max_rate
    )


# ----------------------------------------------------------------------------- STIM


def test_instant_levels_hold_on_their_node_intervals():
    c = FreeStimulationControl.create([0.1] * 6, [[1.0, 0.4, 0.0]] * 6, [0.0, 0.05, 0.08])
    for t, expected in ((0.05, STIM0), (0.11, [1.0] * 6), (0.16, [0.4] * 6), (0.5, [0.0] * 6)):
        np.testing.assert_array_equal(c.stimulation(t, STIM0), expected)
    # a step: before it (no segment started there) the old level, from it the new one
    step = 0.1 + 0.05
    p = c.parameters(STIM0)
    out, phase = np.empty(6), np.zeros(6)
    c.kernel.segment(0.12, p, phase)
    c.kernel.stimulation(step, p, phase, out)
    assert out[0] == 1.0
    np.testing.assert_array_equal(c.stimulation(step, STIM0), [0.4] * 6)
    np.testing.assert_array_equal(c.breakpoints(STIM0), [0.0, 0.1, step, 0.1 + 0.08])


def test_rate_limited_stim_follows_its_levels_at_the_rate():
    rate = 5.0
    c = FreeStimulationControl.create([0.0] * 6, [[1.0, 0.5, 0.5, 1.0]] * 6,
                                      [0.0, 0.1, 0.2, 0.3], max_rate=rate)  # fmt: skip
    t = np.linspace(0.0, 0.6, 6001)
    stim = np.array([c.stimulation(x, STIM0) for x in t])
    slope = np.diff(stim, axis=0) / np.diff(t)[:, None]
    assert np.abs(slope).max() <= rate * (1 + 1e-9)
    assert stim.min() >= 0.0 and stim.max() <= 1.0
    # SOL rises from 0.05 at 5/s: 0.5 at 0.09 s, turns down at 0.1 s (level 0.55), holds
    # 0.5 from 0.11 s, rises at 0.3 s to 1 at 0.4 s
    assert c.stimulation(0.09, STIM0)[0] == pytest.approx(0.5, abs=1e-12)
    assert c.stimulation(0.1, STIM0)[0] == pytest.approx(0.55, abs=1e-12)
    assert c.stimulation(0.2, STIM0)[0] == pytest.approx(0.5, abs=1e-12)
    assert c.stimulation(0.35, STIM0)[0] == pytest.approx(0.75, abs=1e-12)
    assert c.stimulation(0.45, STIM0)[0] == 1.0
    # every kink is a breakpoint: between two of them STIM is linear
    times, values, slopes = stimulation_knots(0.05, 0.0, c.node_times, c.levels[0], rate)
    np.testing.assert_allclose(times, [0.0, 0.1, 0.11, 0.3, 0.4], atol=1e-12)
    assert set(np.round(times, 12)) <= set(np.round(c.breakpoints(STIM0), 12))
    assert slopes == [5.0, -5.0, 0.0, 5.0, 0.0]


@pytest.mark.parametrize("ramp_rate", [math.inf, 5.0])
def test_one_switch_control_is_inside_the_family_exactly(ramp_rate, model, start, compiled):
    """The switch-time control and the free control with every level 1: the same STIM
    and breakpoints, so the same jump to the last bit."""
    one = SwitchTimeControl.create(DEFAULT_INITIAL_SWITCH_TIMES, ramp_rate)
    free = FreeStimulationControl.from_control(one, nodes=20)
    np.testing.assert_array_equal(one.breakpoints(start.stim0), free.breakpoints(start.stim0))
    for t in np.linspace(0.0, 0.4, 97):
        np.testing.assert_array_equal(
            one.stimulation(t, start.stim0), free.stimulation(t, start.stim0)
        )
    a, b = compiled(one, start), compiled(free, start)
    assert a.took_off and b.took_off
    assert a.apex_height_m == b.apex_height_m


@pytest.mark.parametrize("max_rate", [math.inf, 8.0])
def test_diagram_and_compiled_path_agree_on_free_controls(max_rate, model, start, compiled):
    control = pulse_control(max_rate)
    assert len(control.breakpoints(start.stim0)) > 12
    a = compiled(control, start)
    b = DiagramEvaluator(model)(control, start)
    assert a.took_off and b.took_off
    assert abs(a.apex_height_m - b.apex_height_m) < 1e-5  # 0.01 mm
    one = compiled(FreeStimulationControl.one_switch(DEFAULT_INITIAL_SWITCH_TIMES, max_rate), start)
    assert abs(a.apex_height_m - one.apex_height_m) > 1e-3  # a different jump


def test_control_round_trips_through_its_mapping():
    c = pulse_control(7.0)
    back = control_from_dict(c.to_dict())
    assert back == c
    inf = control_from_dict(pulse_control().to_dict())
    assert math.isinf(inf.max_rate)


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"nodes": 0}, "nodes: must be >= 1"),
        ({"nodes": MAX_NODES + 1}, f"at most {MAX_NODES}"),
        ({"levels": 1.2}, "level 1 of SOL: must lie in [0, 1], got 1.2"),
        ({"levels": -0.1}, "must lie in [0, 1]"),
        ({"max_rate": 0.0}, "maximal rate dSTIM/dt: must be > 0"),
        ({"max_rate": -3}, "maximal rate dSTIM/dt: must be > 0"),
        ({"node_times": [0.0, 0.02, 0.02]}, "node times: must increase strictly"),
        ({"node_times": [0.0, 0.05, 0.03]}, "node times: must increase strictly"),
        ({"node_times": [0.01, 0.05]}, "the first is the switch"),
        ({"levels": [[1.0, 1.0]] * 5}, "expected 6 lists"),
    ],
)
def test_bad_free_controls_are_one_line_errors(kwargs, message):
    kwargs = {"levels": 1.0, "nodes": 3, **kwargs}
    if "node_times" in kwargs:
        kwargs.pop("nodes")
        kwargs["levels"] = 1.0 if kwargs["levels"] == 1.0 else kwargs["levels"]
    with pytest.raises(InputError) as err:
        FreeStimulationControl.create([0.0] * 6, **kwargs)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"nodes": 0}, "nodes: must be >= 1"),
        ({"max_rate": 0}, "must be > 0"),
        ({"initial_levels": 2.0}, "must lie in [0, 1]"),
        ({"minimum_stimulation": 1.5}, "minimum stimulation"),
        ({"node_times": [0.0, 0.1, 0.1]}, "must increase strictly"),
        ({"bounds": {"XYZ.u1": (0, 1)}}, "unknown variable"),
    ],
)
def test_bad_free_variables_are_one_line_errors(kwargs, message):
    with pytest.raises(InputError) as err:
        FreeStimulationVariables.create(**kwargs)
    assert message in str(err.value)


# ----------------------------------------------------------------------------- variables


def test_variables_map_vectors_to_controls_and_back():
    v = FreeStimulationVariables.create(nodes=4, max_rate=6.0)
    assert len(v.names) == 5 + 6 * 4
    assert v.names[:5] == ("SOL", "GAS", "VAS", "RF", "GLU") and v.names[5] == "SOL.u0"
    x = v.initial.copy()
    x[5 + 3 * 4 + 2] = 0.25  # RF.u2
    c = v.control(x)
    assert c.levels[3][2] == 0.25 and c.max_rate == 6.0
    assert min(c.switch_times) == 0.0
    np.testing.assert_allclose(v.decision_vector(c), x)
    one = SwitchTimeControl.create(DEFAULT_INITIAL_SWITCH_TIMES, 6.0)
    np.testing.assert_allclose(v.decision_vector(one), v.initial)
    around = FreeStimulationVariables.around(one, nodes=4)
    assert around.max_rate == 6.0 and np.all(around.initial[5:] == 1.0)
