"""The fast path's on-disk caches: compiled once per machine, not once per process.

The generated modules (skeleton terms, right-hand side and integrator per stimulation
kernel) and the solved equilibria live in ``$DRAKE_JUMP_CACHE``; these tests point it
at a fresh folder and check that a second process compiles nothing, that a change to
what a module compiles in gives a new module, that processes generating the same
module at once are safe, and that a damaged file is made again.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from drake_jump.control.base import StimulationKernel
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.fast import codegen
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.model import equilibrium
from drake_jump.util import cache

JUMP = textwrap.dedent(
    """
    import json, sys
    import drake_jump
    from drake_jump.fast.evaluator import CompiledEvaluator
    model = drake_jump.load_model("revised")
    init = model.equilibrium()
    control = drake_jump.SwitchTimeControl.create([0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
    evaluator = CompiledEvaluator(model)
    outcome = evaluator(control, init)
    module = evaluator.compiled(control.kernel)
    stats = {
        name: [sum(getattr(module, name).stats.cache_hits.values()),
               sum(getattr(module, name).stats.cache_misses.values())]
        for name in ("integrate", "rhs", "dopri_step", "skeleton_terms")
    }
    print(json.dumps({
        "apex": outcome.apex_height_m.hex(),
        "stats": stats,
        "sympy": "sympy" in sys.modules,
        "scipy.optimize": "scipy.optimize" in sys.modules,
        "module": module.__file__,
    }))
    """
)


def _run_jump(cache: Path) -> subprocess.Popen:
    env = dict(os.environ, DRAKE_JUMP_CACHE=str(cache))
    return subprocess.Popen(
        [sys.executable, "-c", JUMP], env=env, stdout=subprocess.PIPE, text=True
    )


def _result(process: subprocess.Popen) -> dict:
    out, _ = process.communicate(timeout=600)
    assert process.returncode == 0
    return json.loads(out)


@pytest.mark.heavy
def test_two_cold_processes_at_once_then_a_warm_one_that_compiles_nothing(
    tmp_path, model, run_a_switch_times
):
    cache = tmp_path / "cache"
    first = [_result(p) for p in [_run_jump(cache), _run_jump(cache)]]
    warm = _result(_run_jump(cache))
    # the same module, the same apex, bit for bit, as this process's own
    control = SwitchTimeControl.create([0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
    here = CompiledEvaluator(model)(control, model.equilibrium()).apex_height_m
    assert {r["apex"] for r in [*first, warm]} == {here.hex()}
    assert len({r["module"] for r in [*first, warm]}) == 1
    # the cold processes generated the skeleton (SymPy) and solved the equilibrium
    assert any(r["sympy"] for r in first)
    assert any(r["stats"]["integrate"][1] > 0 for r in first)
    # the warm process: nothing compiled (what it called came from numba's cache; the
    # right-hand side is linked into the integrator and not loaded by itself), no SymPy,
    # no solve
    for name, (_, misses) in warm["stats"].items():
        assert misses == 0, name
    assert warm["stats"]["integrate"][0] >= 1
    assert warm["stats"]["skeleton_terms"][0] >= 1
    assert not warm["sympy"]
    assert not warm["scipy.optimize"]
    compiled = cache / "compiled"
    assert len(list(compiled.glob("jump_*.py"))) == 1
    assert len(list(compiled.glob("skeleton_*.py"))) == 1
    assert not [p for p in compiled.iterdir() if p.name.endswith(".tmp")]


def test_a_changed_kernel_module_gives_a_new_module(tmp_path, monkeypatch, model):
    source = textwrap.dedent(
        """
        import numba

        @numba.njit(cache=True)
        def stimulation(t, p, phase, out):
            for i in range(6):
                out[i] = p[i]

        @numba.njit(cache=True)
        def segment(t, p, phase):
            phase[:] = 0.0
        """
    )
    package = tmp_path / "kernels"
    package.mkdir()
    (package / "family_under_test.py").write_text(source)
    monkeypatch.syspath_prepend(str(package))
    import family_under_test as family

    kernel = StimulationKernel(family.stimulation, family.segment, 6)
    skeleton, _ = codegen.skeleton_source(model.plant, heel=False)
    before = codegen.jump_source(skeleton, kernel)
    assert "from family_under_test import stimulation as stimulation" in before
    assert codegen.jump_source(skeleton, kernel) == before
    (package / "family_under_test.py").write_text(source + "# changed\n")
    assert codegen.jump_source(skeleton, kernel) != before


def test_the_module_records_every_source_it_compiles_in(model):
    kernel = SwitchTimeControl.create([0.1] * 6).kernel
    skeleton, _ = codegen.skeleton_source(model.plant, heel=True)
    text = codegen.jump_source(skeleton, kernel)
    assert f"# {cache.versions()}" in text
    # the kernel's and the integrator's modules, and what they import (physics through
    # ``from drake_jump.model import physics``; the parameters through physics)
    for name in (
        "drake_jump.control.switch_time",
        "drake_jump.control.base",
        "drake_jump.model.physics",
        "drake_jump.model.params",
        "drake_jump.model.numba_cache",
        "drake_jump.fast.integrator",
        "drake_jump.fast.codegen",
    ):
        path = Path(sys.modules[name].__file__)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        assert f"# {cache.source_label(path.resolve())} sha256 {digest}" in text, name
    digest = hashlib.sha256(codegen.TEMPLATE.read_bytes()).hexdigest()
    assert f"# drake_jump/fast/integrator_template.py sha256 {digest}" in text


def test_a_kernel_that_is_not_module_level_is_refused(model):
    import numba

    @numba.njit
    def stimulation(t, p, phase, out):
        out[:] = 0.0

    kernel = StimulationKernel(stimulation, SwitchTimeControl.create([0.1] * 6).kernel.segment, 6)
    skeleton, _ = codegen.skeleton_source(model.plant, heel=True)
    with pytest.raises(TypeError, match="module-level"):
        codegen.jump_source(skeleton, kernel)


def test_the_plant_fingerprint_keys_the_skeleton(model):
    with_heel = codegen.plant_fingerprint(model.plant, heel=True)
    assert codegen.plant_fingerprint(model.plant, heel=True) == with_heel
    assert codegen.plant_fingerprint(model.plant, heel=False) != with_heel
    other = model.with_heel_contact()  # the same skeleton: the same key
    assert codegen.plant_fingerprint(other.plant, heel=True) == with_heel


def test_a_corrupt_skeleton_file_is_generated_again(tmp_path, monkeypatch, model):
    monkeypatch.setenv("DRAKE_JUMP_CACHE", str(tmp_path))
    source, path = codegen.skeleton_source(model.plant, heel=False)
    assert source == codegen.generate_skeleton_source(model.plant, heel=False)
    good = path.read_text()
    for damaged in (good[: len(good) // 2], good.replace("q0", "q1", 1), ""):
        path.write_text(damaged)
        again, same_path = codegen.skeleton_source(model.plant, heel=False)
        assert same_path == path
        assert again == source
        assert path.read_text() == good


def _create_in_process(args):
    path, text = args
    codegen._create(Path(path), text)
    return Path(path).read_text() == text


def test_concurrent_creation_of_one_file_is_safe(tmp_path):
    path = tmp_path / "jump_x.py"
    text = "x = 1\n" * 10000
    with multiprocessing.get_context("spawn").Pool(4) as pool:
        assert all(pool.map(_create_in_process, [(str(path), text)] * 16))
    assert path.read_text() == text
    assert [p.name for p in tmp_path.iterdir()] == ["jump_x.py"]


def test_a_file_with_its_content_is_left_alone_and_a_corrupt_one_replaced(tmp_path):
    path = tmp_path / "jump_y.py"
    codegen._create(path, "y = 2\n")
    stamp = path.stat().st_mtime_ns
    os.utime(path, ns=(stamp - 10**9, stamp - 10**9))
    codegen._create(path, "y = 2\n")
    assert path.stat().st_mtime_ns == stamp - 10**9  # numba's cache key kept
    path.write_text("y = ")
    codegen._create(path, "y = 2\n")
    assert path.read_text() == "y = 2\n"


def test_the_cached_equilibrium_is_the_solved_one_bit_for_bit(tmp_path, monkeypatch, model):
    monkeypatch.setenv("DRAKE_JUMP_CACHE", str(tmp_path))
    phi = model.resolve_posture(None)[1]
    gravity = model.gravity_generalized_forces(phi)
    solved = equilibrium.solve_equilibrium(model.parameters, phi, gravity)
    files = list((tmp_path / "equilibrium").glob("*.json"))
    assert len(files) == 1
    cached = equilibrium.solve_equilibrium(model.parameters, phi, gravity)
    for name in ("posture_phi", "stim0", "lce_rel0", "gamma0", "tendon_force"):
        assert np.array_equal(getattr(cached, name), getattr(solved, name)), name
    assert cached.source == "equilibrium"
    # another posture, another file; a damaged file is solved again and rewritten
    other = tuple(v + 0.01 for v in phi)
    equilibrium.solve_equilibrium(model.parameters, other, model.gravity_generalized_forces(other))
    assert len(list((tmp_path / "equilibrium").glob("*.json"))) == 2
    files[0].write_text('{"stim0": [')
    again = equilibrium.solve_equilibrium(model.parameters, phi, gravity)
    assert again.stim0 == solved.stim0
    assert json.loads(files[0].read_text())["stim0"] == list(solved.stim0)


# ------------------------------------------------------- caches follow the sources they are made of

ENGINES = textwrap.dedent(
    """
    import json
    import drake_jump
    from drake_jump.fast.evaluator import CompiledEvaluator
    times = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]
    model = drake_jump.load_model("revised")
    init = model.equilibrium()
    control = drake_jump.SwitchTimeControl.create(times)
    evaluator = CompiledEvaluator(model)
    fast = evaluator(control, init).apex_height_m
    module = evaluator.compiled(control.kernel)
    diagram = drake_jump.simulate(model, times, initial_state=init).summary["apex_height_m"]
    print(json.dumps({
        "package": drake_jump.__file__,
        "fast": fast.hex(),
        "diagram": diagram.hex(),
        "fast_m": fast,
        "diagram_m": diagram,
        "compiled": sum(module.integrate.stats.cache_misses.values()),
    }))
    """
)


def _engines(source: Path, cache_dir: Path) -> subprocess.Popen:
    """Both engines' apex of published run A's switch times, in a new process that
    imports the package from ``source`` and keeps its caches in ``cache_dir``."""
    env = dict(os.environ, DRAKE_JUMP_CACHE=str(cache_dir), PYTHONPATH=str(source))
    return subprocess.Popen(
        [sys.executable, "-c", ENGINES], env=env, stdout=subprocess.PIPE, text=True, cwd=source
    )


@pytest.mark.heavy
def test_an_edited_physics_function_is_followed_by_both_engines_with_warm_caches(tmp_path):
    """A copy of the package (the source tree's ``drake_jump/`` and ``sdf/``) is run once,
    which fills its caches; then the calcium dynamics in ``model/physics.py`` is made 1.3
    times faster. With the same, warm caches both engines give the new physics at once:
    the same bits as a process with empty caches, and not the old apex."""
    import drake_jump

    root = Path(drake_jump.__file__).resolve().parents[1]
    source = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(root / "drake_jump", source / "drake_jump", ignore=ignore)
    shutil.copytree(root / "sdf", source / "sdf", ignore=ignore)
    warm = tmp_path / "warm"
    before = _result(_engines(source, warm))
    assert Path(before["package"]).resolve().is_relative_to(source.resolve())

    physics = source / "drake_jump" / "model" / "physics.py"
    text = physics.read_text()
    old = "    return m * (c * stim - gamma)\n"
    assert text.count(old) == 1  # calcium_derivative's body
    physics.write_text(text.replace(old, "    return 1.3 * m * (c * stim - gamma)\n"))
    edited = [_engines(source, warm), _engines(source, tmp_path / "empty")]
    after, fresh = (_result(p) for p in edited)

    for engine in ("fast", "diagram"):
        assert after[engine] == fresh[engine], engine  # nothing stale: the same bits
        # the edit matters: 1.3 times faster calcium dynamics move run A's apex by
        # about a millimetre (1.3 mm when measured), far above round-off
        assert abs(after[f"{engine}_m"] - before[f"{engine}_m"]) > 1e-4, engine
    assert after["compiled"] > 0  # the warm cache's integrator was compiled again
    # the engines agree on the new physics as they do on the old (0.01 mm)
    assert abs(after["fast_m"] - after["diagram_m"]) < 1e-5


def test_cache_info_and_clear_from_the_command_line(tmp_path, monkeypatch, capsys, model):
    from drake_jump.cli import main

    monkeypatch.setenv("DRAKE_JUMP_CACHE", str(tmp_path / "c"))
    phi = model.resolve_posture(None)[1]
    equilibrium.solve_equilibrium(model.parameters, phi, model.gravity_generalized_forces(phi))
    codegen.skeleton_source(model.plant, heel=False)
    (tmp_path / "c" / "mine.txt").write_text("not the cache's")  # a shared folder
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert f"cache folder: {tmp_path / 'c'}" in out
    rows = {line.split()[0]: int(line.split()[1]) for line in out.splitlines()[1:4]}
    assert rows["compiled"] == 1 and rows["equilibrium"] == 1
    assert cache.versions() in out
    assert main(["cache", "clear"]) == 0
    assert "removed 2 files" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["mine.txt"]
    assert main(["cache", "info"]) == 0
    assert "total             0 files" in capsys.readouterr().out


def test_a_source_closure_follows_imports_of_every_form(tmp_path):
    closure = {cache.source_label(p) for p in cache.source_closure(codegen.TEMPLATE)}
    # ``from drake_jump.fast.integrator import ...``, ``from drake_jump.model import
    # physics`` and, through physics, its parameters and errors
    assert {
        "drake_jump/fast/integrator_template.py",
        "drake_jump/fast/integrator.py",
        "drake_jump/model/physics.py",
        "drake_jump/model/params.py",
        "drake_jump/util/errors.py",
    } <= closure
    # a file outside the package: absolute imports only; relative ones inside it
    outside = tmp_path / "family.py"
    outside.write_text("import math\nimport drake_jump.control.base\n")
    names = {cache.source_label(p) for p in cache.source_closure(outside)}
    assert "drake_jump/control/base.py" in names and str(outside.resolve()) in names
    inside = {cache.source_label(p) for p in cache.source_closure(equilibrium.__file__)}
    assert "drake_jump/model/physics.py" in inside


def test_a_compiled_jump_ends_on_its_bound_of_work(model, run_a_switch_times):
    """A jump that needs more right-hand-side evaluations than the bound ends there, not
    taken off, and says so (a model too stiff for the explicit integrator would otherwise
    run for hours at the smallest step); the default bound leaves the reference alone."""
    control = SwitchTimeControl.create(run_a_switch_times)
    init = model.equilibrium()
    full = CompiledEvaluator(model).takeoff(control, init)
    assert full.took_off and not full.work_limit
    assert full.evaluations < 100_000  # about 1300: the default bound is far above it
    cut = CompiledEvaluator(model, max_evaluations=500).takeoff(control, init)
    assert cut.work_limit and not cut.took_off
    assert 500 < cut.evaluations <= 500 + 7  # stopped after the step that crossed it
    assert not CompiledEvaluator(model, max_evaluations=500)(control, init).took_off
