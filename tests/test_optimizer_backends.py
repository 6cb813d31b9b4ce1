"""The optimiser's back ends behind one protocol (drake_jump.ocp.backends).

Every back end of the registry has its own settings dataclass that rejects a bad value
of each of its settings with an InputError naming it, a field of OptimizerSettings and of
RunState, and a phase; every method is a sequence of registered back ends. A checkpoint
written before IPOPT had a record of its own (its record under ``nlopt``, its classes
named at their old module paths) still resumes to the uninterrupted result.
"""

from __future__ import annotations

import dataclasses
import io
import pickle

import numpy as np
import pytest

from drake_jump.control.free import FreeStimulationVariables
from drake_jump.ocp import safe_pickle
from drake_jump.ocp.backends import BACKENDS, METHODS, PIPELINES
from drake_jump.ocp.backends.base import Backend
from drake_jump.ocp.backends.cmaes import Randn
from drake_jump.ocp.backends.ipopt import IpoptRecord
from drake_jump.ocp.backends.nlopt import NloptRecord
from drake_jump.ocp.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, read_checkpoint
from drake_jump.ocp.optimizer import OptimizerSettings, optimize
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.ocp.state import Phase, RunState
from drake_jump.util.errors import InputError

SETTINGS = [
    (backend.name, f.name)
    for backend in BACKENDS.values()
    for f in dataclasses.fields(backend.settings_type)
]


def test_registry_is_complete():
    assert set(BACKENDS) == set(Phase) - {Phase.DONE}
    assert METHODS == ("cmaes", "nlopt", "cmaes+nlopt", "ipopt", "gradient", "cmaes+gradient")
    state_fields = {f.name for f in dataclasses.fields(RunState)}
    settings_fields = {f.name: f for f in dataclasses.fields(OptimizerSettings)}
    for phase, backend in BACKENDS.items():
        assert isinstance(backend, Backend) and backend.phase is phase
        assert backend.record_field in state_fields
        assert settings_fields[backend.settings_field].default_factory is backend.settings_type
    for backends in PIPELINES.values():
        assert backends and all(b in BACKENDS.values() for b in backends)


@pytest.mark.parametrize("backend_name, setting", SETTINGS)
def test_each_setting_is_checked_by_its_back_end(backend_name, setting):
    """A negative value of any setting is an InputError naming it, raised by the back
    end's own settings type (before any OptimizerSettings exists)."""
    settings_type = BACKENDS[Phase(backend_name)].settings_type
    settings_type()  # the defaults are valid
    named = "algorithm" if setting == "algorithm" else setting
    with pytest.raises(InputError, match=named):
        settings_type(**{setting: -1})


def test_budget_check_is_the_back_end_s():
    with pytest.raises(InputError, match="less than one CMA-ES generation"):
        OptimizerSettings(method="cmaes+nlopt", max_evaluations=5)
    assert OptimizerSettings(method="nlopt", max_evaluations=5)  # no generation to fill


def test_old_module_paths_are_read_as_the_moved_classes():
    renamed = {
        ("drake_jump.ocp.checkpoint", "RunState"): RunState,
        ("drake_jump.ocp.checkpoint", "Randn"): Randn,
        ("drake_jump.ocp.checkpoint", "NloptPhase"): NloptRecord,
    }
    reader = safe_pickle.CheckpointUnpickler(io.BytesIO())
    for (module, name), cls in renamed.items():
        assert reader.find_class(module, name) is cls
    with pytest.raises(safe_pickle.RefusedError, match="drake_jump.ocp.checkpoint.Checkpoint"):
        reader.find_class("drake_jump.ocp.checkpoint", "Checkpoint")


def _as_written_before(state: RunState) -> RunState:
    """``state`` as the code before IPOPT had its own record kept it: the record under
    ``nlopt`` and no ``ipopt`` attribute."""
    old = dataclasses.replace(state, nlopt=state.ipopt)
    del old.__dict__["ipopt"]
    return old


def _old_pickle(data: dict) -> bytes:
    """``data`` pickled with the module paths of the classes before they moved (protocol
    3 names a class by a GLOBAL opcode, ``c<module>\\n<name>\\n``)."""
    content = pickle.dumps(data, protocol=3)
    before = b"drake_jump.ocp.checkpoint\n"
    for new, old in (
        (b"drake_jump.ocp.state\nRunState\n", before + b"RunState\n"),
        (b"drake_jump.ocp.backends.ipopt\nIpoptRecord\n", before + b"NloptPhase\n"),
    ):
        assert content.count(b"c" + new) == 1
        content = content.replace(b"c" + new, b"c" + old)
    return content


@pytest.mark.heavy
def test_an_ipopt_checkpoint_of_the_old_layout_resumes(model, tmp_path):
    problem = OptimalControlProblem.create(
        model, FreeStimulationVariables.create(nodes=1, max_rate=8.0)
    )
    settings = OptimizerSettings(method="ipopt", max_evaluations=60)
    whole = optimize(problem, settings)
    path = tmp_path / "run.ckpt"

    def interrupt(entry):
        if entry["generation"] == 2:
            raise KeyboardInterrupt

    cut = optimize(problem, settings, checkpoint=path, callback=interrupt)
    assert cut.status == "interrupted" and cut.evaluations < whole.evaluations
    written = read_checkpoint(path)
    assert written.state.nlopt is None and type(written.state.ipopt) is IpoptRecord
    recorded = dict(written.state.ipopt.cache)
    path.write_bytes(
        _old_pickle(
            {
                "format": CHECKPOINT_FORMAT,
                "version": CHECKPOINT_VERSION,
                "fingerprint": written.fingerprint,
                "problem": written.problem,
                "settings": written.settings,
                "state": _as_written_before(written.state),
            }
        )
    )
    old = read_checkpoint(path)  # read as the new layout
    assert old.state.nlopt is None and type(old.state.ipopt) is IpoptRecord
    assert old.state.ipopt.cache == recorded
    resumed = optimize(problem, settings, checkpoint=path, resume=True)
    assert resumed.resumed and resumed.status == whole.status
    assert resumed.evaluations == whole.evaluations
    assert resumed.apex_height_m == whole.apex_height_m
    np.testing.assert_array_equal(resumed.decision_vector_s, whole.decision_vector_s)
    assert [h["best_apex_m"] for h in resumed.history] == [h["best_apex_m"] for h in whole.history]
