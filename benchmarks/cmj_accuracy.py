"""The accuracy of the countermovement metrics on our simulated countermovement jump
sampled like a force plate, per sampling rate and noise (docs/measured_data.md).

Run: .venv/bin/python benchmarks/cmj_accuracy.py [--seeds 20]

The jump is the countermovement model's default optimum (CountermovementVariables'
initial values, the study's optimum at dSTIM/dt inf); its trial
(drake_jump.analysis.forceplate.simulated_trial) is 1 s of quiet standing, the simulated
vertical GRF, flight and a landing, with Gaussian noise per plate. Each row prints the
largest error over the seeds of: jump height by impulse-momentum (mm), countermovement
depth (mm), peak negative velocity (m/s), braking and propulsive impulse (N s) and peak
power (%), against the simulation's own values (depth: the CM's fall from its initial
height; impulses: M |v_min| and M v_TO; power: max F v over the integrator's samples).
tests/test_cmj_metrics.py checks each row's bound on fewer seeds.
"""

from __future__ import annotations

import argparse

import numpy as np

ROWS = (
    (500, 0.0, 1),
    (1000, 0.0, 1),
    (2000, 0.0, 1),
    (500, 4.0, 2),
    (1000, 4.0, 2),
    (2000, 4.0, 2),
    (500, 8.0, 2),
    (1000, 8.0, 2),
    (2000, 8.0, 2),
)
"""(rate Hz, noise per plate N, plates)."""


def simulated_cmj():
    from drake_jump import load_countermovement_model, simulate
    from drake_jump.control.countermovement import CountermovementVariables
    from drake_jump.ocp.problem import OptimalControlProblem

    model = load_countermovement_model("revised")
    problem = OptimalControlProblem.create(model, CountermovementVariables.create())
    control = problem.control(problem.variables.initial)
    return simulate(model, control, initial_state=problem.initial_state)


def truth(result) -> np.ndarray:
    from drake_jump.analysis.forceplate import vertical_grf
    from drake_jump.model.skeleton import GRAVITY

    z, vz = result.cm_position[:, 1], result.cm_velocity[:, 1]
    mass = result.total_mass
    return np.array(
        [
            vz[-1] ** 2 / (2 * GRAVITY),
            z[0] - z.min(),
            vz.min(),
            mass * -vz.min(),
            mass * vz[-1],
            np.max(vertical_grf(result) * vz),
        ]
    )


def errors(result, rate: float, noise: float, plates: int, seed: int) -> np.ndarray:
    """|metric - truth| in the table's units (mm, mm, m/s, N s, N s, %)."""
    from drake_jump.analysis.cmj_metrics import countermovement_metrics
    from drake_jump.analysis.forceplate import simulated_trial

    trial = simulated_trial(
        result, rate_hz=rate, noise_n=noise, both_legs=plates == 2, seed=seed
    ).trial
    m = countermovement_metrics(trial, "cmj")
    got = np.array(
        [
            m.jump_height_impulse_m,
            m.countermovement_depth_m,
            m.peak_negative_velocity_m_s,
            m.braking_impulse_ns,
            m.propulsive_impulse_ns,
            m.peak_power_w,
        ]
    )
    t = truth(result)
    out = np.abs(got - t)
    out[:2] *= 1000.0
    out[5] *= 100.0 / t[5]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    result = simulated_cmj()
    print(
        "| rate (Hz) | noise per plate (N) | plates | height, impulse (mm) | depth (mm) | "
        "peak negative velocity (m/s) | braking impulse (N s) | propulsive impulse (N s) | "
        "peak power (%) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for rate, noise, plates in ROWS:
        seeds = range(args.seeds) if noise else range(1)
        worst = np.max([errors(result, rate, noise, plates, s) for s in seeds], axis=0)
        cells = " | ".join(
            f"{v:.2f}" if i in (0, 1, 3, 4, 5) else f"{v:.4f}" for i, v in enumerate(worst)
        )
        print(f"| {rate} | {noise:g} | {plates} | {cells} |")


if __name__ == "__main__":
    main()
