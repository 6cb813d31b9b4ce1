"""The one function that builds the jumper's Diagram, and its named handles."""

from __future__ import annotations

from dataclasses import dataclass, field

from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, Integrator, Multiplexer, VectorLogSink

from drake_jump.control.base import StimulationKernel
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.model.params import ModelParameters
from drake_jump.model.skeleton import Skeleton, add_skeleton
from drake_jump.sim.systems import (
    RECORDED_MUSCLE_QUANTITIES,
    GroundReaction,
    HeelContact,
    MuscleTendonSystem,
    StimulationController,
)

LOGGED_MUSCLE_PORTS: tuple[str, ...] = (
    "tendon_force",
    "ce_force",
    "pe_force",
    "active_state",
    "calcium",
    "ce_length",
    "ce_velocity",
    "mtc_length",
)
"""MuscleTendonSystem outputs recorded at every integrator step (with its work integrals,
all through its ``recorded`` port)."""


@dataclass
class JumperDiagram:
    """A built jumper Diagram and handles to its named subsystems."""

    diagram: Diagram
    skeleton: Skeleton
    muscles: MuscleTendonSystem
    controller: StimulationController
    ground_reaction: GroundReaction
    loggers: dict[str, VectorLogSink]
    """The per-step logger (``recorded``; none without logging): one VectorLogSink of a
    Multiplexer of every recorded signal, so a step is logged by one event."""
    recorded: dict[str, slice] = field(default_factory=dict)
    """The rows of the ``recorded`` logger's data of each recorded quantity:
    ``multibody_state``, ``stimulation``, ``ground_reaction_force``, the muscle outputs of
    :data:`LOGGED_MUSCLE_PORTS`, ``mtc_work`` and ``ce_work``; with the heel contact also
    ``heel_force`` and ``heel_work``."""
    heel_contact: HeelContact | None = None
    """The heel contact (None when the parameter set has it off)."""
    heel_work: Integrator | None = None
    """Cumulative work of the heel contact on the body, J (None without heel contact)."""

    @property
    def plant(self):
        return self.skeleton.plant


def build_jumper_diagram(
    params: ModelParameters,
    log: bool = True,
    kernel: StimulationKernel = SwitchTimeControl.kernel,
) -> JumperDiagram:
    """Plant (from the SDF) + muscles + controller + ground reaction.

    ``controller.stimulation -> muscles.stimulation``; ``plant.state ->
    muscles.multibody_state``; ``muscles.generalized_force -> plant.applied_generalized_force``;
    ``plant.generalized_acceleration -> ground_reaction``. The cumulative MTC and CE work
    (J) are states of the muscles (their ``mtc_work`` and ``ce_work`` outputs). With
    ``log`` the quantities an analysis needs are recorded at every step. ``kernel`` is
    the stimulation family's (:attr:`~drake_jump.control.base.Control.kernel`) that the
    controller computes STIM with.

    With ``params.heel_contact.enabled`` a :class:`HeelContact` joins: its
    ``generalized_force`` and the muscles' are summed (an Adder,
    ``applied_generalized_force``) into the plant's input, its ``heel_force`` goes to
    the ground reaction (which then reports the toe's share) and its ``heel_power`` to
    a third integrator, ``heel_work`` (1, J). Without it the Diagram is exactly the
    reference model's.
    """
    builder = DiagramBuilder()
    skeleton = add_skeleton(builder, params)
    plant = skeleton.plant
    muscles = builder.AddSystem(MuscleTendonSystem(params, plant.num_positions()))
    controller = builder.AddSystem(StimulationController(kernel))
    with_heel = params.heel_contact.enabled
    ground = builder.AddSystem(GroundReaction(plant, heel=with_heel))

    builder.Connect(controller.get_output_port(), muscles.GetInputPort("stimulation"))
    builder.Connect(plant.get_state_output_port(), muscles.GetInputPort("multibody_state"))
    heel = heel_work = None
    if with_heel:
        heel = builder.AddSystem(HeelContact(plant, params.heel_contact))
        total = builder.AddSystem(Adder(2, plant.num_velocities()))
        total.set_name("applied_generalized_force")
        heel_work = builder.AddSystem(Integrator(1))
        heel_work.set_name("heel_work")
        builder.Connect(plant.get_state_output_port(), heel.GetInputPort("multibody_state"))
        builder.Connect(muscles.GetOutputPort("generalized_force"), total.get_input_port(0))
        builder.Connect(heel.GetOutputPort("generalized_force"), total.get_input_port(1))
        builder.Connect(total.get_output_port(), plant.get_applied_generalized_force_input_port())
        builder.Connect(heel.GetOutputPort("heel_force"), ground.GetInputPort("heel_force"))
        builder.Connect(heel.GetOutputPort("heel_power"), heel_work.get_input_port())
    else:
        builder.Connect(
            muscles.GetOutputPort("generalized_force"),
            plant.get_applied_generalized_force_input_port(),
        )
    builder.Connect(plant.get_state_output_port(), ground.GetInputPort("multibody_state"))
    builder.Connect(
        plant.get_generalized_acceleration_output_port(),
        ground.GetInputPort("generalized_acceleration"),
    )

    loggers: dict[str, VectorLogSink] = {}
    recorded: dict[str, slice] = {}
    if log:
        sources = [
            (("multibody_state",), plant.get_state_output_port()),
            (("stimulation",), controller.get_output_port()),
            (("ground_reaction_force",), ground.GetOutputPort("ground_reaction_force")),
            (RECORDED_MUSCLE_QUANTITIES, muscles.GetOutputPort("recorded")),
        ]
        if heel is not None:
            sources.append((("heel_force",), heel.GetOutputPort("heel_force")))
            sources.append((("heel_work",), heel_work.get_output_port()))
        mux = builder.AddSystem(Multiplexer([port.size() for _, port in sources]))
        mux.set_name("recorded_signals")
        row = 0
        for i, (names, port) in enumerate(sources):
            builder.Connect(port, mux.get_input_port(i))
            width = port.size() // len(names)
            for name in names:
                recorded[name] = slice(row, row + width)
                row += width
        logger = builder.AddSystem(VectorLogSink(row))
        logger.set_name("log")
        builder.Connect(mux.get_output_port(), logger.get_input_port())
        loggers["recorded"] = logger
    diagram = builder.Build()
    diagram.set_name("jumper")
    return JumperDiagram(
        diagram,
        skeleton,
        muscles,
        controller,
        ground,
        loggers,
        recorded,
        heel,
        heel_work,
    )


@dataclass
class ReplayDiagram:
    """A Diagram that shows recorded states: the skeleton, its SceneGraph and a visualizer."""

    diagram: Diagram
    skeleton: Skeleton
    visualizer: MeshcatVisualizer

    @property
    def plant(self):
        return self.skeleton.plant


def build_replay_diagram(
    params: ModelParameters, meshcat: Meshcat, publish_period: float = 1.0 / 64.0
) -> ReplayDiagram:
    """The skeleton of ``params`` (from the SDF, with its visual geometry) and a
    MeshcatVisualizer of its illustration geometry on ``meshcat``.

    No muscles and no dynamics: a replay sets the plant's positions from a recorded
    result and publishes (see :func:`drake_jump.analysis.figures.write_replay`). The plant's
    applied-force input is left unconnected (the plant has no actuators).
    """
    builder = DiagramBuilder()
    skeleton = add_skeleton(builder, params)
    vis_params = MeshcatVisualizerParams()
    vis_params.role = Role.kIllustration
    vis_params.publish_period = publish_period
    visualizer = MeshcatVisualizer.AddToBuilder(builder, skeleton.scene_graph, meshcat, vis_params)
    visualizer.set_name("meshcat_visualizer")
    diagram = builder.Build()
    diagram.set_name("jumper_replay")
    return ReplayDiagram(diagram, skeleton, visualizer)
