"""Fitting the model to an athlete (drake_jump.ocp.fit, drake_jump.studies.athlete,
drake-jump fit): the generic fitter on analytic predictions, the recovery of a known
property from a trial of a known model, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drake_jump.analysis.forceplate import simulated_trial, write_trial
from drake_jump.cli.main import main
from drake_jump.control.switch_time import RUN_A_SWITCH_TIMES
from drake_jump.model.params import load_parameters
from drake_jump.model.scaling import Subject, scale_parameters, write_scaled
from drake_jump.ocp.fit import FitProperty, FitTarget, apply_factors, fit_properties
from drake_jump.sim.model import Model, load_model
from drake_jump.sim.simulation import simulate
from drake_jump.studies.athlete import PROPERTY_SETS
from drake_jump.util.errors import InputError

VAS = "muscles.VAS.max_isometric_force"
SOL = "muscles.SOL.optimal_ce_length"


def test_the_fitter_on_analytic_predictions():
    """Two properties, three consistent targets of known elasticities: the factors come
    back, the residuals vanish, the elasticities are the exponents."""
    base = load_parameters("revised")
    f0, l0 = base.muscle("VAS").max_isometric_force, base.muscle("SOL").optimal_ce_length

    def predict(p):
        f, length = p.muscle("VAS").max_isometric_force, p.muscle("SOL").optimal_ce_length
        return {"a": f / f0, "b": (f / f0) ** 2 * (length / l0), "c": (length / l0) ** -1}

    props = [FitProperty("vas", (VAS,)), FitProperty("sol", (SOL,), (0.6, 1.6))]
    truth = (1.3, 0.8)
    targets = [FitTarget(k, v) for k, v in predict(apply_factors(base, props, truth)).items()]
    fit = fit_properties(base, props, predict, targets)
    assert fit.success
    # xtol 1e-3 of the factors' change; the exact problem converges to 1e-6 or better
    assert fit.factors["vas"] == pytest.approx(1.3, rel=1e-4)
    assert fit.factors["sol"] == pytest.approx(0.8, rel=1e-4)
    assert max(abs(r) for r in fit.residuals.values()) < 1e-4
    # d ln b / d ln vas = 2, d ln c / d ln sol = -1 (forward differences of 1 %: 1e-2)
    assert fit.elasticities["b"]["vas"] == pytest.approx(2.0, abs=2e-2)
    assert fit.elasticities["c"]["sol"] == pytest.approx(-1.0, abs=2e-2)
    assert fit.parameters.muscle("VAS").max_isometric_force == pytest.approx(1.3 * f0, rel=1e-4)
    # a factor pinned at its bound when the target asks for more
    low = fit_properties(base, props[:1], predict, [FitTarget("a", 5.0)])
    assert low.factors["vas"] == pytest.approx(2.0)
    with pytest.raises(InputError, match="bounds must be"):
        FitProperty("x", (VAS,), (2.0, 1.0))
    with pytest.raises(InputError, match="the prediction has no d"):
        fit_properties(base, props, predict, [FitTarget("d", 1.0)])


def test_fit_recovers_a_known_knee_extensor_strength(tmp_path, capsys):
    """The issue's check, with a fixed control: a trial made from a subject's scaled set
    with VAS and RF F_max x 1.15 (run A's switch times) gives back 1.15 within 2 %.

    A fixed control, not a re-optimised one: each candidate is then one simulation
    (about 1 s), so the fit takes some 15 jumps; a re-optimisation per candidate (the
    command's default, 160 jumps each with the fast settings) would take minutes, and
    its optimum is not smooth in the factor at the scale of a finite difference."""
    reference = load_parameters("revised")
    scaled = scale_parameters(reference, Subject(75.0, 1.75))
    base = write_scaled(scaled, tmp_path / "base.yaml")
    truth = apply_factors(base, PROPERTY_SETS["knee"], [1.15])
    trial = tmp_path / "trial.csv"
    write_trial(simulated_trial(simulate(Model(truth), list(RUN_A_SWITCH_TIMES))).trial, trial)
    out, record = tmp_path / "subject.yaml", tmp_path / "fit.json"
    argv = ["fit", str(trial), "--height", "1.75", "--properties", "knee", "--control", "fixed"]
    assert main([*argv, "--out", str(out), "--json", str(record)]) == 0
    printed = capsys.readouterr().out
    assert "knee_fmax" in printed and "residual" in printed
    fit = json.loads(record.read_text())
    assert fit["jump"] == "sj"
    assert fit["factors"]["knee_fmax"] == pytest.approx(1.15, rel=0.02)
    assert abs(fit["residuals"]["jump_height_impulse_m"]) < 1e-3  # 0.1 % of the height
    assert np.isfinite(fit["elasticities"]["jump_height_impulse_m"]["knee_fmax"])
    # the fitted set loads like any other, its knee extensors the scaled ones x the factor
    fitted = load_model(out)
    for muscle in ("VAS", "RF"):
        expected = base.muscle(muscle).max_isometric_force * fit["factors"]["knee_fmax"]
        assert fitted.parameters.muscle(muscle).max_isometric_force == pytest.approx(
            expected, rel=1e-9
        )
    assert fitted.parameters.muscle("SOL").max_isometric_force == pytest.approx(
        base.muscle("SOL").max_isometric_force, rel=1e-12
    )
    assert out.with_suffix(".sdf").is_file()


@pytest.mark.parametrize(
    ("extra", "subject"),
    [
        (["--match", "height,speed"], "--match: choose from height"),
        (["--budget", "0"], "--budget: must lie in 1-"),
        (["--body-mass", "5"], "--body-mass: must lie in"),
    ],
)
def test_bad_fit_options_are_one_line_errors(extra, subject, tmp_path, capsys):
    trial = tmp_path / "t.csv"
    trial.write_text("time,fz\n0,1\n")
    assert main(["fit", str(trial), "--out", str(tmp_path / "s.yaml"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and subject in err
    assert not (tmp_path / "s.yaml").exists()


def test_a_bad_trial_is_one_line_and_writes_nothing(tmp_path, capsys):
    t = np.arange(0.0, 2.0, 0.001)
    trial = tmp_path / "wobbly.csv"
    rows = "".join(f"{a},{800 + 100 * np.sin(40 * a)}\n" for a in t)
    trial.write_text("time,fz\n" + rows)
    out = tmp_path / "s.yaml"
    assert main(["fit", str(trial), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no quiet standing" in err and str(trial) in err
    assert not out.exists() and not list(tmp_path.glob("*.sdf"))


def test_a_bad_c3d_trial_is_one_line(tmp_path, capsys):
    trial = tmp_path / "t.c3d"
    trial.write_bytes(b"time,fz\n0,1\n" * 100)
    assert main(["fit", str(trial), "--out", str(tmp_path / "s.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{trial}: not a C3D file" in err
