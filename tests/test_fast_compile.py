"""What keeps the fast path's first compilation short (about 2.5 s of it was numba
compiling the error message of an array slice assignment)."""

from __future__ import annotations

import ast
from pathlib import Path

import drake_jump.fast.integrator as integrator

SOURCES = [
    Path(integrator.__file__).with_name("integrator_template.py"),
    Path(integrator.__file__),
]


def _slice_assignments(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AugAssign):
            targets = [node.target]
        for t in targets:
            if isinstance(t, ast.Subscript) and any(
                isinstance(n, ast.Slice) for n in ast.walk(t.slice)
            ):
                found.append(f"{path.name}:{node.lineno}")
    return found


def test_the_compiled_integrator_assigns_no_array_slices():
    assert [hit for path in SOURCES for hit in _slice_assignments(path)] == []


def test_the_check_finds_a_slice_assignment(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f(y, z):\n    y[:] = z\n    y[1:3] += z[:2]\n")
    assert _slice_assignments(bad) == ["bad.py:2", "bad.py:3"]
