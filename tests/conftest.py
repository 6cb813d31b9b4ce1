"""Shared fixtures: the revised model, the published runs, run A simulated once."""

from __future__ import annotations

import os
import subprocess
import time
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


# ----------------------------------------------------------------------------- xdist workers
#
# `make test` runs the suite on one pytest-xdist worker per core with `--dist loadgroup`
# (pyproject). Two rules keep the workers busy with distinct work:
# - the tests of a module that share a module- or class-scoped fixture of that module
#   form one group, so the fixture (often a whole study or optimisation) is computed on
#   one worker, once, instead of on every worker that receives one of its tests;
# - on a worker, the groups and tests marked ``heavy`` (several seconds of CPU each) come
#   first, so that the two workers finish together instead of one waiting for a long test
#   started last. The order does not matter to any test: each group stays in one piece.

SHARED_SCOPES = ("module", "class")


def _groups(items: list[pytest.Item]) -> dict[str, str]:
    """Item node id -> group name, for the items that share a module-scoped fixture."""
    parent = {item.nodeid: item.nodeid for item in items}

    def root(node: str) -> str:
        while parent[node] != node:
            parent[node] = parent[parent[node]]
            node = parent[node]
        return node

    owner: dict[tuple[str, str], str] = {}
    for item in items:
        module = item.nodeid.split("::", 1)[0]
        for name, definitions in item._fixtureinfo.name2fixturedefs.items():
            if definitions[-1].scope not in SHARED_SCOPES:
                continue
            first = owner.setdefault((module, name), item.nodeid)
            parent[root(item.nodeid)] = root(first)
    members: dict[str, list[str]] = {}
    for item in items:
        members.setdefault(root(item.nodeid), []).append(item.nodeid)
    return {
        node: f"{nodes[0].split('::', 1)[0]}::{nodes[0].split('::', 1)[1].split('[')[0]}"
        for nodes in members.values()
        if len(nodes) > 1
        for node in nodes
    }


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    groups = _groups(items)
    for item in items:
        if item.nodeid in groups:
            item.add_marker(pytest.mark.xdist_group(groups[item.nodeid]))
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return  # one process: the collection's order
    units: dict[str, list[pytest.Item]] = {}
    for item in items:
        units.setdefault(groups.get(item.nodeid, item.nodeid), []).append(item)
    heavy = [u for u in units.values() if any(i.get_closest_marker("heavy") for i in u)]
    light = [u for u in units.values() if not any(i.get_closest_marker("heavy") for i in u)]
    items[:] = [item for unit in heavy + light for item in unit]


def wait_for_generations(proc: subprocess.Popen, checkpoint: Path, generations: int) -> None:
    """Until the run ``proc`` (still running) has a checkpoint holding ``generations``
    finished generations; fails after 180 s or when the run ends first."""
    from drake_jump.ocp.checkpoint import read_checkpoint

    deadline = time.monotonic() + 180
    while True:
        assert proc.poll() is None, proc.stderr and proc.communicate(timeout=10)[1]
        assert time.monotonic() < deadline, "no checkpoint within 180 s"
        if checkpoint.exists():
            try:
                if read_checkpoint(checkpoint).state.generations >= generations:
                    return
            except Exception:  # replaced while being read: try again
                pass
        time.sleep(0.005)


def scheduler_address(file: Path, scheduler: subprocess.Popen, log: Path, timeout_s: float) -> str:
    """The address a ``dask scheduler --scheduler-file file`` (still running) writes: the
    file appears before its text is written, so it is read until it parses; fails with
    the scheduler's ``log`` when it ends first, or after ``timeout_s``."""
    import json

    deadline = time.monotonic() + timeout_s
    while True:
        assert scheduler.poll() is None, log.read_text()
        assert time.monotonic() < deadline, f"no scheduler within {timeout_s:g} s"
        try:
            return json.loads(file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            time.sleep(0.05)
