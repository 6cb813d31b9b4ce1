"""drake_jump: the squat-jump model of Bobbert (2009) and van Soest & Bobbert (1993) on Drake.

>>> import drake_jump
>>> model = drake_jump.load_model("revised")
>>> result = drake_jump.simulate(model, switch_times=[0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
>>> result.summary["apex_height_m"]
>>> cmj = drake_jump.CountermovementControl.create(off_times=[0.0] * 6, on_times=[0.25] * 6)
>>> drake_jump.simulate(model.with_heel_contact(), cmj).summary["apex_height_m"]
"""

import importlib

_EXPORTS = {
    "Control": "drake_jump.control.base",
    "CountermovementControl": "drake_jump.control.countermovement",
    "SwitchTimeControl": "drake_jump.control.switch_time",
    "InitialState": "drake_jump.model.equilibrium",
    "MUSCLE_NAMES": "drake_jump.model.params",
    "ModelParameters": "drake_jump.model.params",
    "load_parameters": "drake_jump.model.params",
    "Model": "drake_jump.sim.model",
    "load_countermovement_model": "drake_jump.sim.model",
    "load_model": "drake_jump.sim.model",
    "SimulationResult": "drake_jump.sim.simulation",
    "simulate": "drake_jump.sim.simulation",
    "simulate_standing": "drake_jump.sim.simulation",
    "DrakeJumpError": "drake_jump.util.errors",
    "EquilibriumError": "drake_jump.util.errors",
    "InputError": "drake_jump.util.errors",
    "explore": "drake_jump.explorer",
    "NoTakeoffError": "drake_jump.util.errors",
    "ParameterError": "drake_jump.util.errors",
    "__version__": "drake_jump.util.version",
}
"""Each name of the package and the module it comes from, imported on first use: the
command line imports this package before it can handle Ctrl-C, and pydrake, numba and
the model take seconds to import (``import drake_jump`` alone imports nothing of them)."""

TYPE_CHECKING = False
if TYPE_CHECKING:  # the same names for type checkers and editors, which do not run this
    from drake_jump.control.base import Control
    from drake_jump.control.countermovement import CountermovementControl
    from drake_jump.control.switch_time import SwitchTimeControl
    from drake_jump.explorer import explore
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

_SUBPACKAGES = (
    "analysis", "cli", "control", "demo", "explorer", "export", "fast", "model", "ocp", "sim",
    "studies", "util",
)  # fmt: skip


def __getattr__(name: str) -> object:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:  # ``import drake_jump; drake_jump.sim.model``, as before
        return importlib.import_module(f"drake_jump.{name}")
    raise AttributeError(f"module 'drake_jump' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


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
    "explore",
    "load_countermovement_model",
    "load_model",
    "load_parameters",
    "simulate",
    "simulate_standing",
]
