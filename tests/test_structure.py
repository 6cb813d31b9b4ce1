"""Structure of the Diagram: subsystem names, port names and sizes, state sizes."""

from __future__ import annotations

from drake_jump.sim.diagram import LOGGED_MUSCLE_PORTS


def _ports(system, kind):
    n = system.num_input_ports() if kind == "in" else system.num_output_ports()
    get = system.get_input_port if kind == "in" else system.get_output_port
    return [(get(i).get_name(), get(i).size()) for i in range(n)]


def test_subsystem_names(model):
    names = {s.get_name() for s in model.jumper.diagram.GetSystems()}
    expected = {
        "plant",
        "scene_graph",
        "muscles",
        "controller",
        "ground_reaction",
        "recorded_signals",  # a Multiplexer of every recorded signal
        "log",  # its one logger
    }
    assert expected <= names
    # the work integrals are muscle states, not Integrator systems
    assert not names & {"mtc_work", "ce_work"}


def test_muscle_ports_and_state(model):
    muscles = model.jumper.muscles
    assert _ports(muscles, "in") == [("stimulation", 6), ("multibody_state", 8)]
    assert _ports(muscles, "out") == [
        ("generalized_force", 4),
        ("tendon_force", 6),
        ("ce_force", 6),
        ("pe_force", 6),
        ("active_state", 6),
        ("ce_velocity", 6),
        ("mtc_length", 6),
        ("mtc_velocity", 6),
        ("calcium", 6),
        ("ce_length", 6),
        ("mtc_power", 6),
        ("ce_power", 6),
        ("mtc_work", 6),
        ("ce_work", 6),
        ("recorded", 60),
    ]
    context = muscles.CreateDefaultContext()
    assert context.num_continuous_states() == 24  # calcium, CE length, MTC and CE work
    assert context.num_discrete_state_groups() == 0


def test_controller_and_ground_reaction_ports(model):
    j = model.jumper
    assert _ports(j.controller, "in") == []
    assert _ports(j.controller, "out") == [("stimulation", 6)]
    # the control's parameter vector (STIM0, switch times, ramp rate) and the phase
    context = j.controller.CreateDefaultContext()
    assert context.num_numeric_parameter_groups() == 2
    assert context.get_numeric_parameter(0).size() == 13
    assert context.get_numeric_parameter(1).size() == 6
    assert _ports(j.ground_reaction, "in") == [
        ("multibody_state", 8),
        ("generalized_acceleration", 4),
    ]
    assert _ports(j.ground_reaction, "out") == [("ground_reaction_force", 2)]


def test_plant_and_diagram_state(model):
    plant = model.jumper.plant
    assert [plant.get_joint(i).name() for i in plant.GetJointIndices()] == [
        "toe",
        "ankle",
        "knee",
        "hip",
    ]
    assert plant.num_positions() == 4 and plant.num_velocities() == 4
    assert plant.num_actuators() == 0  # muscles act through the generalized-force port
    # 8 plant states + 12 muscle states + their 2 x 6 work integrals
    assert model.context.num_continuous_states() == 32


def test_loggers_cover_the_analysis_quantities(model):
    assert set(model.jumper.loggers) == {"recorded"}
    recorded = model.jumper.recorded
    assert set(recorded) == {
        "multibody_state",
        "stimulation",
        "ground_reaction_force",
        "mtc_work",
        "ce_work",
        *LOGGED_MUSCLE_PORTS,
    }
    # the rows of the one logger: each quantity its own, all of them
    rows = sorted((r.start, r.stop) for r in recorded.values())
    assert rows[0][0] == 0 and all(a[1] == b[0] for a, b in zip(rows, rows[1:], strict=False))
    assert rows[-1][1] == model.jumper.loggers["recorded"].get_input_port().size()
