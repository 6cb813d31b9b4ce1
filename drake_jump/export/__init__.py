"""Exports of the jumper to other tools: :func:`to_opensim` (an OpenSim 4.6 model) and
:func:`write_opensim_jump` (a simulated jump as OpenSim motion files)."""

from drake_jump.export.opensim import to_opensim, write_opensim_jump

__all__ = ["to_opensim", "write_opensim_jump"]
