"""The optimal control problem: maximise a jump's apex over a family's decision variables.

One problem for every stimulation family (docs/model.md section 4): the model (with the
heel contact a family's jumps need), the start, the decision variables of a family
(:class:`~drake_jump.control.base.DecisionVariables`: a vector <-> a control, with
initial value, scale and bounds), the evaluator engine, and an optional soft limit of
how low the CM may go. Its :meth:`OptimalControlProblem.objective` is the apex height
the optimisers maximise:

- a jump that took off scores its apex, less :data:`DEPTH_PENALTY` per metre the CM went
  below the limit;
- a jump that never left the floor scores its CM height at the time limit, less the
  family's ``no_takeoff_penalty_m`` (a countermovement jump starts standing, so
  staying on the floor must not beat a jump; a squat jump starts low and needs none).

>>> problem = OptimalControlProblem.create(load_model("revised"))        # squat jump
>>> problem = OptimalControlProblem.create(model, CountermovementVariables.create(drop_rate=5.0))
>>> problem.objective(evaluator(problem.control(x), problem.initial_state))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from drake_jump.control.base import Control, DecisionVariables
from drake_jump.control.switch_time import SwitchTimeVariables
from drake_jump.model.equilibrium import InitialState
from drake_jump.ocp.engines import check_engine
from drake_jump.ocp.parallel import EvaluationSpec
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.sim.model import Model
from drake_jump.util.checks import number
from drake_jump.util.errors import InputError
from drake_jump.util.files import to_jsonable

DEPTH_PENALTY = 10.0
"""m of apex per m: what the objective subtracts from the apex for every metre the CM
went below the problem's ``minimum_cm_height_m`` (a soft constraint on the depth of a
countermovement, steep enough that the optimum lies at or above the limit).

Why a limit: without one the optimal countermovement folds the model far beyond the
squat postures its muscles were described for (hip 5 deg, knee 32 deg, CM 0.38 m at
dSTIM/dt 10/s) and stores the fall in the parallel elastic elements (20 kN in VAS and
HAM), which docs/model.md 2.2 has only to prevent overextension."""

PE_PENALTY = 1e-4
"""m of apex per N: what the objective of a problem with a depth limit also subtracts for
the largest parallel elastic force of the jump (a soft constraint that the PE elements
stay slack, steep enough that an optimum leaves them at most a few newtons).

Why: the CM height alone does not keep a countermovement within the model's postures.
With the CM at its limit, the trunk can still fold forward over the hip (GLU switched
off 0.2 s before SOL, hip 45 deg, the trunk horizontal) and store the fall in HAM's
parallel elastic element (15.5 kN): at dSTIM/dt inf that reached an apex of 1.469 m, 2.9
cm above the best countermovement that leaves every PE element slack, along a ridge
that CMA-ES climbs only slowly (benchmarks and README, *Countermovement jumps*)."""

DEFAULT = "default"
"""``minimum_cm_height`` of :meth:`OptimalControlProblem.create`: the family's default
(:attr:`~drake_jump.control.base.DecisionVariables.default_minimum_cm_height`)."""


def constrained_apex(
    apex: float, lowest_cm: float, minimum_cm_height: float | None, peak_pe_force: float = 0.0
) -> float:
    """The apex (m) under a depth limit ``minimum_cm_height`` (m; None: no limit): less
    :data:`DEPTH_PENALTY` times the depth (m) by which the lowest CM went below it, and
    less :data:`PE_PENALTY` times the largest parallel elastic force (N)."""
    if minimum_cm_height is None:
        return apex
    return (
        apex
        - DEPTH_PENALTY * max(0.0, minimum_cm_height - lowest_cm)
        - PE_PENALTY * max(0.0, peak_pe_force)
    )


def resolve_minimum_cm_height(
    model: Model, limit: float | str | None, default: str | None = None
) -> float | None:
    """The CM height limit (m) of ``limit``: a height in m (> 0), the name of a posture of
    the set (its CM height at rest), or None (no limit). A posture ``default`` (the
    family's default limit) that the set lacks gives no limit; any other unknown name is
    an InputError."""
    if limit is None:
        return None
    if isinstance(limit, str):
        postures = model.parameters.postures
        if limit not in postures:
            if limit == default:
                return None
            raise InputError(
                f"minimum CM height: unknown posture {limit!r} (the set has "
                f"{', '.join(sorted(postures))})"
            )
        return model.cm_height(model.parameters.posture(limit))
    value = number(limit, "minimum CM height")
    if value <= 0:
        raise InputError(f"minimum CM height: must be > 0 m, got {value:g}")
    return value


@dataclass(frozen=True)
class OptimalControlProblem:
    """Maximise the apex height of a model's jump over a family's decision variables."""

    model: Model
    """The model the jumps are simulated on (the heel contact on for a family whose
    jumps start flat-footed)."""
    initial_state: InitialState
    variables: DecisionVariables
    engine: str
    """Evaluator engine used by the optimiser (the optimal jump is re-simulated on the Diagram)."""
    minimum_cm_height_m: float | None = None
    """m: how low the CM may go (a soft constraint, :func:`constrained_apex`); None: no limit."""

    @classmethod
    def create(
        cls,
        model: Model,
        variables: DecisionVariables | None = None,
        initial_state: InitialState | Mapping | None = None,
        posture: str | Sequence[float] | None = None,
        engine: str | None = None,
        minimum_cm_height: float | str | None = DEFAULT,
    ) -> OptimalControlProblem:
        """The problem over ``variables`` (default: the switch times of a squat jump,
        :meth:`SwitchTimeVariables.create`).

        The model gets what the family needs (:meth:`Model.for_control`: the heel contact
        for countermovement jumps); the start is ``initial_state`` or, when None, the
        equilibrium of ``posture`` (default: the family's start posture).
        ``minimum_cm_height``: a height (m), the name of a posture whose CM height at rest
        is the limit, None (no limit), or ``"default"``: the family's default limit
        (a posture name, or none; a default posture the set lacks gives no limit).
        ``engine``: ``compiled`` (default) or ``diagram``. Raises InputError for bad
        values, EquilibriumError for a posture without equilibrium."""
        if variables is None:
            variables = SwitchTimeVariables.create()
        if not isinstance(variables, DecisionVariables):
            raise InputError(f"variables: expected DecisionVariables, got {variables!r}")
        family = variables.family
        model = model.for_control(family)
        engine = check_engine(engine)
        init = model.initial_state(initial_state, posture, family)
        default = variables.default_minimum_cm_height
        limit = default if minimum_cm_height == DEFAULT else minimum_cm_height
        return cls(
            model=model,
            initial_state=init,
            variables=variables,
            engine=engine,
            minimum_cm_height_m=resolve_minimum_cm_height(model, limit, default),
        )

    @property
    def family(self) -> type[Control]:
        """The stimulation family of the controls (:attr:`DecisionVariables.family`)."""
        return self.variables.family

    def control(self, x: Sequence[float]) -> Control:
        """The control a decision vector ``x`` is simulated with."""
        return self.variables.control(x)

    def objective(self, outcome: JumpOutcome) -> float:
        """The apex height the optimisers maximise (m), of one jump's outcome (module
        docstring); NaN for a failed simulation stays NaN."""
        if not outcome.took_off:
            return outcome.apex_height_m - self.family.no_takeoff_penalty_m
        return constrained_apex(
            outcome.apex_height_m,
            outcome.lowest_cm_height_m,
            self.minimum_cm_height_m,
            outcome.peak_pe_force_N,
        )

    def spec(self) -> EvaluationSpec:
        """What a worker needs to evaluate candidates (plain data)."""
        return EvaluationSpec.create(
            self.model,
            self.initial_state,
            self.variables,
            self.engine,
            minimum_cm_height_m=self.minimum_cm_height_m,
        )

    def describe(self) -> dict[str, Any]:
        """A JSON-ready description: what makes two problems the same."""
        init = self.initial_state.to_dict()
        if init.pop("source", None) == "equilibrium":
            # an equilibrium is named by what defines it (parameters and posture): its
            # solved values differ in the 8th digit with the BLAS threads of the process
            init = {"equilibrium_of_posture_phi": init["posture_phi"]}
        return to_jsonable(
            {
                "family": self.family.family,
                "parameters": self.model.parameters.to_dict(),
                "manipulations": list(self.model.manipulations),
                "initial_state": init,
                "variables": self.variables.to_dict(),
                "minimum_cm_height_m": self.minimum_cm_height_m,
                "engine": self.engine,
            }
        )
