"""The package's layers: folders import only the folders below them, with no cycle.

The contracts live in pyproject.toml (``[tool.importlinter]``): the layers
cli > studies > analysis | ocp > fast > sim > control > model > util, and stimulation
families that know nothing of each other. import-linter checks them on the import
graph; a function-local import cannot hide a wrong arrow either, because the package
has none (checked here from the source).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "drake_jump"


def test_import_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    if not lint.exists():
        pytest.fail("import-linter is not installed: install the test extra (make test)")
    proc = subprocess.run(
        [str(lint), "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


def _local_package_imports(path: Path, root: Path = ROOT) -> list[str]:
    tree = ast.parse(path.read_text())
    found = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("drake_jump"):
                found.append(f"{path.relative_to(root)}:{node.lineno} {node.module}")
            elif isinstance(node, ast.Import):
                found += [
                    f"{path.relative_to(root)}:{node.lineno} {a.name}"
                    for a in node.names
                    if a.name.startswith("drake_jump")
                ]
    return found


def test_no_function_local_imports_of_the_package():
    """Function-local imports are for optional dependencies, never for the package's
    own modules (they would hide a cycle or an upward arrow from the contracts)."""
    found = [hit for f in sorted(PACKAGE.rglob("*.py")) for hit in _local_package_imports(f)]
    assert found == []


def test_the_layer_test_can_fail(tmp_path):
    """The source check finds a function-local import when there is one."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from drake_jump.cli import main\n    return main\n")
    assert _local_package_imports(bad, tmp_path) == ["bad.py:2 drake_jump.cli"]
