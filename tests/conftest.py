"""Shared fixtures: the revised model, the published runs, run A simulated once."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

import drake_jump
from drake_jump.model.equilibrium import InitialState

os.environ.setdefault("MPLBACKEND", "Agg")

DATA = Path(__file__).parent / "data"
SHARED_REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"


@pytest.fixture(scope="session")
def published_runs() -> dict:
    """The published runs (tests/data holds a copy of shared/reference)."""
    return yaml.safe_load((DATA / "published_runs.yaml").read_text())


@pytest.fixture(scope="session")
def model() -> drake_jump.Model:
    return drake_jump.load_model("revised")


@pytest.fixture(scope="session")
def run_a_initial_state(published_runs) -> InitialState:
    return InitialState.from_mapping(published_runs["stored_run_A"]["initial_state"])


@pytest.fixture(scope="session")
def run_a_switch_times(published_runs) -> list[float]:
    return published_runs["stored_run_A"]["switch_times"]


@pytest.fixture(scope="session")
def run_a(model, run_a_initial_state, run_a_switch_times) -> drake_jump.SimulationResult:
    """Published run A simulated on the Diagram at the default accuracy."""
    return drake_jump.simulate(model, run_a_switch_times, initial_state=run_a_initial_state)
