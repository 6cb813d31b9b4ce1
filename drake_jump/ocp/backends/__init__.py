"""The optimiser's back ends, each behind :class:`~drake_jump.ocp.backends.base.Backend`,
and the methods made of them:

- ``cmaes`` (default): CMA-ES through pycma (:mod:`~drake_jump.ocp.backends.cmaes`);
- ``nlopt``: Drake's NloptSolver, derivative-free (:mod:`~drake_jump.ocp.backends.nlopt`);
- ``cmaes+nlopt``: CMA-ES, then NLopt polishing its result within a box of a few of
  CMA-ES's final standard deviations;
- ``ipopt``: Drake's IpoptSolver with finite-difference gradients
  (:mod:`~drake_jump.ocp.backends.ipopt`);
- ``gradient``: Drake's MathematicalProgram given the jump's own gradient, solved by
  SNOPT, IPOPT or L-BFGS (:mod:`~drake_jump.ocp.backends.gradient`);
- ``cmaes+gradient``: CMA-ES, then the gradient back end polishing its result.
"""

from __future__ import annotations

from drake_jump.ocp.backends import cmaes, gradient, ipopt, nlopt
from drake_jump.ocp.backends.base import Backend
from drake_jump.ocp.state import Phase

BACKENDS: dict[Phase, Backend] = {
    b.phase: b for b in (cmaes.BACKEND, nlopt.BACKEND, ipopt.BACKEND, gradient.BACKEND)
}
"""Every back end, by the phase it runs."""

PIPELINES: dict[str, tuple[Backend, ...]] = {
    "cmaes": (cmaes.BACKEND,),
    "nlopt": (nlopt.BACKEND,),
    "cmaes+nlopt": (cmaes.BACKEND, nlopt.BACKEND),
    "ipopt": (ipopt.BACKEND,),
    "gradient": (gradient.BACKEND,),
    "cmaes+gradient": (cmaes.BACKEND, gradient.BACKEND),
}
"""Each method's back ends, run one after the other (each :meth:`Backend.follow` the one
before it)."""

METHODS = tuple(PIPELINES)
"""Optimiser methods (module docstring)."""

__all__ = ["BACKENDS", "METHODS", "PIPELINES", "Backend", "Phase"]
