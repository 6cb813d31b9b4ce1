"""One simulated jump: its recorded time series, its control, start and summary."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drake_jump.control.base import Control
from drake_jump.model.equilibrium import InitialState
from drake_jump.util.records import provenance


@dataclass
class SimulationResult:
    """One simulated push-off, from t = 0 to take-off, sampled at every integrator step.

    Arrays have one row per sample; per-MTC arrays have six columns (SOL..HAM).
    """

    model: str
    time: np.ndarray
    """s, (n,)."""
    q: np.ndarray
    """Drake joint coordinates (toe, ankle, knee, hip), rad, (n, 4)."""
    v: np.ndarray
    """Joint angular velocities, rad/s, (n, 4)."""
    segment_angles: np.ndarray
    """Absolute angles phi1..phi4 of foot, shank, thigh, HAT, rad, (n, 4)."""
    segment_angular_velocities: np.ndarray
    """rad/s, (n, 4)."""
    joint_angles: np.ndarray
    """Anatomical ankle, knee, hip angles, rad (pi = extended), (n, 3)."""
    cm_position: np.ndarray
    """Whole-body CM (x, z), m, (n, 2)."""
    cm_velocity: np.ndarray
    """Whole-body CM velocity (x, z), m/s, (n, 2)."""
    ground_reaction_force: np.ndarray
    """Force of the floor on the toe (x, z), N, (n, 2); applied at the toe."""
    stim: np.ndarray
    gamma: np.ndarray
    """Free calcium, mol/l."""
    active_state: np.ndarray
    ce_length: np.ndarray
    """m."""
    ce_velocity: np.ndarray
    """m/s, positive when lengthening."""
    ce_force: np.ndarray
    """N."""
    se_force: np.ndarray
    """F_SE = MTC force, N."""
    pe_force: np.ndarray
    mtc_length: np.ndarray
    """l_OI, m."""
    mtc_work: np.ndarray
    """Cumulative MTC work, integral of F_SE d(-l_OI), J."""
    ce_work: np.ndarray
    """Cumulative CE work, integral of F_CE d(-l_CE), J."""
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray
    """J; relative to the floor (z = 0)."""
    control: Control
    """The stimulation (any family)."""
    initial_state: InitialState
    total_mass: float
    parameters: dict[str, Any] = field(repr=False, default_factory=dict)
    manipulations: tuple[str, ...] = ()
    summary: dict[str, Any] = field(default_factory=dict)
    heel_force: np.ndarray | None = None
    """Force of the floor on the heel (x, z), N, (n, 2); None without heel contact."""
    heel_work: np.ndarray | None = None
    """Cumulative work of the heel contact on the body, J, (n,); None without heel contact."""
    took_off: bool = True
    """False for a run that reached its time limit on the floor (:func:`simulate_standing`)."""
    derivative_evaluations: int = 0
    """Right-hand-side evaluations the integrator took for the run."""

    @property
    def switch_times(self) -> np.ndarray:
        """s (6,): when each MTC's STIM starts its rise to maximal."""
        return self.control.switch_on_times

    @property
    def ramp_rate(self) -> float:
        """1/s: dSTIM/dt of the rise to maximal (inf: instant)."""
        return self.control.rise_rate

    @property
    def se_work(self) -> np.ndarray:
        """Cumulative SE work (energy returned by the tendon), J: MTC work - CE work."""
        return self.mtc_work - self.ce_work

    @property
    def total_energy(self) -> np.ndarray:
        return self.kinetic_energy + self.potential_energy

    @property
    def external_work(self) -> np.ndarray:
        """Cumulative work on the segments, J, (n,): total MTC work plus the heel
        contact's (the toe hinge does none). The change of total energy equals it."""
        work = self.mtc_work.sum(axis=1)
        return work if self.heel_work is None else work + self.heel_work

    def record(self, command: str | None = None) -> dict[str, Any]:
        """The result as a JSON-ready mapping: the summary keys at the top level, plus
        ``parameters`` (the full parameter set, so the run can be repeated) and
        ``provenance`` (package version, parameter set, manipulations, command)."""
        out = dict(self.summary)
        out["parameters"] = self.parameters
        out["provenance"] = provenance(self.model, self.manipulations, command)
        return out
