"""Typed exceptions of drake_jump.

Every error a user can cause (a bad file, a bad value, a jump that never takes off)
is a :class:`DrakeJumpError` with a one-line message naming what is wrong and where.
The command-line tool prints that line and exits with status 2.
"""

from __future__ import annotations


class DrakeJumpError(Exception):
    """Base class of all errors drake_jump raises for bad input or failed runs."""


class ParameterError(DrakeJumpError, ValueError):
    """A parameter file or value is missing, unknown, malformed or non-physical."""


class InputError(DrakeJumpError, ValueError):
    """An argument of the API or CLI (switch times, ramp rate, a file, ...) is invalid."""


class EquilibriumError(DrakeJumpError):
    """No static equilibrium of the muscles exists in the requested posture."""


class NoTakeoffError(DrakeJumpError):
    """The simulated push-off did not reach take-off before the time limit."""


class OutputError(DrakeJumpError):
    """An output could not be written at the end of a run (the message says where the
    result was put instead)."""


class WorkLimitError(DrakeJumpError):
    """A simulation needed more integrator work than one jump may take (the model is
    too stiff for its integrator, e.g. with a parameter far outside its physical range)."""
