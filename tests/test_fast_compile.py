"""What keeps the first compilation of the numba kernels short: no array slice
assignment (``y[:] = z``) in a compiled function. numba compiles the shape-mismatch error
message of each such assignment, string formatting and all: about 2.5 s of the first
compilation of the fast path, and again of the Diagram's muscle system."""

from __future__ import annotations

import ast
from pathlib import Path

import drake_jump

PACKAGE = Path(drake_jump.__file__).parent
SOURCES = sorted(PACKAGE.rglob("*.py"))


def _is_jit(decorator: ast.expr) -> bool:
    target = decorator.func if isinstance(decorator, ast.Call) else decorator
    name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
    return name in ("jit", "njit")


def _slice_assignments(path: Path) -> list[str]:
    """``file:line`` of every slice assignment inside a numba-compiled function."""
    found = []
    for fn in ast.walk(ast.parse(path.read_text())):
        if not (isinstance(fn, ast.FunctionDef) and any(map(_is_jit, fn.decorator_list))):
            continue
        for node in ast.walk(fn):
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


def test_no_compiled_function_assigns_an_array_slice():
    assert len([p for p in SOURCES if "@jit" in p.read_text()]) >= 5  # the scan sees them
    assert [hit for path in SOURCES for hit in _slice_assignments(path)] == []


def test_the_check_finds_a_slice_assignment_in_a_compiled_function(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "@jit\ndef f(y, z):\n    y[:] = z\n    y[1:3] += z[:2]\n    y[0] = z[1:2].sum()\n\n"
        "def g(y, z):\n    y[:] = z\n"
    )
    assert _slice_assignments(bad) == ["bad.py:3", "bad.py:4"]
