"""drake_jump: the squat-jump model of Bobbert (2009) and van Soest & Bobbert (1993) on Drake.

>>> import drake_jump
>>> model = drake_jump.load_model("revised")
>>> result = drake_jump.simulate(model, switch_times=[0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
>>> result.summary["apex_height_m"]
>>> cmj = drake_jump.CountermovementControl.create(off_times=[0.0] * 6, on_times=[0.25] * 6)
>>> drake_jump.simulate(model.with_heel_contact(), cmj).summary["apex_height_m"]
"""

from drake_jump.control.base import Control
from drake_jump.control.countermovement import CountermovementControl
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import MUSCLE_NAMES, ModelParameters, load_parameters
from drake_jump.sim.model import Model, load_countermovement_model, load_model
from drake_jump.sim.simulation import SimulationResult, simulate, simulate_standing
from drake_jump.util.errors import (
    DrakeJumpError,
    EquilibriumError,
    InputError,
    NoTakeoffError,
    ParameterError,
)
from drake_jump.util.version import __version__

__all__ = [
    "MUSCLE_NAMES",
    "Control",
    "CountermovementControl",
    "DrakeJumpError",
    "EquilibriumError",
    "InitialState",
    "InputError",
    "Model",
    "ModelParameters",
    "NoTakeoffError",
    "ParameterError",
    "SimulationResult",
    "SwitchTimeControl",
    "__version__",
    "load_countermovement_model",
    "load_model",
    "load_parameters",
    "simulate",
    "simulate_standing",
]
