"""The package's layers: folders import only the folders below them, with no cycle.

The contracts live in pyproject.toml (``[tool.importlinter]``): the layers
cli > studies > analysis | ocp > fast > sim > control > model > util, and stimulation
families that know nothing of each other. import-linter checks them on the import
graph; a function-local import cannot hide a wrong arrow either, because the package
has none (checked here from the source). The source is also checked against the
contracts directly, by a second reading: every import, at module level or in a
function, absolute or relative (``from . import x``, ``from ..model import y``,
resolved against the module's package as Python does).
"""

from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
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


def _module_name(path: Path, root: Path) -> tuple[str, bool]:
    """The dotted name of the module at ``path`` under ``root``, and whether it is a
    package (an ``__init__.py``)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    if is_package:
        parts.pop()
    return ".".join(parts), is_package


def _imported_modules(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The absolute names an import statement of ``module`` imports, relative imports
    (``from . import x``, ``from ..model import y``) resolved against its package as
    Python does; [] for a node that is not an import."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level == 0:
        return [node.module or ""]
    package = module.split(".") if is_package else module.split(".")[:-1]
    if node.level - 1 >= len(package):
        return [f"<beyond the top package: {'.' * node.level}{node.module or ''}>"]
    base = ".".join(package[: len(package) - (node.level - 1)])
    if node.module:
        return [f"{base}.{node.module}"]
    return [f"{base}.{a.name}" for a in node.names]  # from . import x: x may be a module


def _package_imports(path: Path, root: Path = ROOT) -> list[tuple[int, str, bool]]:
    """(line, imported module, function-local) for each import of the package by the
    module at ``path`` (absolute or relative)."""
    module, is_package = _module_name(path, root)
    top = PACKAGE.name
    tree = ast.parse(path.read_text())
    local = {
        id(node)
        for fn in ast.walk(tree)
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
        for node in ast.walk(fn)
    }
    found = []
    for node in ast.walk(tree):
        for name in _imported_modules(node, module, is_package):
            if name == top or name.startswith(f"{top}.") or name.startswith("<beyond"):
                found.append((node.lineno, name, id(node) in local))
    return sorted(found)


def _local_package_imports(path: Path, root: Path = ROOT) -> list[str]:
    return [
        f"{path.relative_to(root)}:{line} {name}"
        for line, name, local in _package_imports(path, root)
        if local
    ]


LOCAL_IMPORTS_ALLOWED = {
    "drake_jump/cli/main.py": "the entry point installs its Ctrl-C and SIGTERM handlers "
    "before it imports any of the package (cli.common brings in pydrake), so its own "
    "imports of the package wait inside main()",
    "drake_jump/cli/explore.py": "the explorer's web library (dash) is imported only when "
    "the explorer starts: `drake-jump explore --help` and the other commands do not load it",
    "drake_jump/explorer/__init__.py": "`drake_jump.explore()` imports the web library only "
    "when it is called (`import drake_jump.explorer` does not load dash)",
}
"""Files whose function-local imports of the package are deliberate, with why."""


def test_no_function_local_imports_of_the_package():
    """Function-local imports are for optional dependencies, never for the package's
    own modules (they would hide a cycle or an upward arrow from the contracts), except
    in :data:`LOCAL_IMPORTS_ALLOWED` (import-linter reads those imports too)."""
    found = [
        hit
        for f in sorted(PACKAGE.rglob("*.py"))
        if str(f.relative_to(ROOT)) not in LOCAL_IMPORTS_ALLOWED
        for hit in _local_package_imports(f)
    ]
    assert found == []
    # the exception is used: the entry point does import the package inside main()
    main = PACKAGE / "cli" / "main.py"
    assert _local_package_imports(main), "cli/main.py no longer needs its exception"


def test_the_layer_test_can_fail(tmp_path):
    """The source check finds a function-local import when there is one."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from drake_jump.cli import main\n    return main\n")
    assert _local_package_imports(bad, tmp_path) == ["bad.py:2 drake_jump.cli"]


def _contracts(pyproject: Path = ROOT / "pyproject.toml") -> list[dict]:
    return tomllib.loads(pyproject.read_text())["tool"]["importlinter"]["contracts"]


def _within(name: str, module: str) -> bool:
    return name == module or name.startswith(f"{module}.")


def _contract_violations(package: Path, root: Path, contracts: list[dict]) -> list[str]:
    """The imports of the package's source (module level or not, absolute or relative)
    that break its import-linter contracts of type ``layers`` (a layer imports only the
    layers below it; the modules of one layer written ``a | b`` are independent) and
    ``independence``, as ``file:line importer -> imported (contract)``."""
    rules = []  # (importer's module, imported module): broken
    for contract in contracts:
        if contract["type"] == "layers":
            layers = [[m.strip() for m in layer.split("|")] for layer in contract["layers"]]
            for i, upper in enumerate(layers):
                for j, lower in enumerate(layers[i:], start=i):
                    for a in upper:
                        for b in lower:
                            if j > i:
                                rules.append((b, a, contract["name"]))  # upward
                            elif a != b:
                                rules.append((a, b, contract["name"]))  # sideways
        elif contract["type"] == "independence":
            for a in contract["modules"]:
                rules += [(a, b, contract["name"]) for b in contract["modules"] if a != b]
    broken = []
    for path in sorted(package.rglob("*.py")):
        importer, _ = _module_name(path, root)
        for line, imported, _ in _package_imports(path, root):
            if imported.startswith("<beyond"):
                broken.append(f"{path.relative_to(root)}:{line} {imported}")
            for a, b, name in rules:
                if _within(importer, a) and _within(imported, b):
                    broken.append(
                        f"{path.relative_to(root)}:{line} {importer} -> {imported} ({name})"
                    )
    return broken


def test_the_source_keeps_the_contracts():
    """The contracts on the source itself, with relative imports resolved: what
    import-linter checks on the import graph, by a second reading."""
    contracts = _contracts()
    assert {c["type"] for c in contracts} == {"layers", "independence"}  # all read here
    assert _contract_violations(PACKAGE, ROOT, contracts) == []


def _write_package(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


RELATIVE_IMPORTS = {  # a package of the real one's folders, with relative imports
    "drake_jump/__init__.py": "from .cli import main\n",
    "drake_jump/cli/__init__.py": "from ..studies import runner\nfrom . import common\n",
    "drake_jump/cli/common.py": "from ..util import errors\n",
    "drake_jump/studies/__init__.py": "",
    "drake_jump/studies/runner.py": "from ..model.params import load\nfrom .. import util\n",
    "drake_jump/model/__init__.py": "",
    "drake_jump/model/params.py": "from ..util.errors import InputError\n",
    "drake_jump/util/__init__.py": "",
    "drake_jump/util/errors.py": "",
    "drake_jump/control/__init__.py": "",
    "drake_jump/control/free.py": "from .base import Control\n",
    "drake_jump/control/base.py": "",
}


def test_relative_imports_are_resolved(tmp_path):
    _write_package(tmp_path, RELATIVE_IMPORTS)
    found = {
        str(f.relative_to(tmp_path)): [name for _, name, _ in _package_imports(f, tmp_path)]
        for f in sorted((tmp_path / "drake_jump").rglob("*.py"))
    }
    assert found["drake_jump/__init__.py"] == ["drake_jump.cli"]
    assert found["drake_jump/cli/__init__.py"] == ["drake_jump.studies", "drake_jump.cli.common"]
    assert found["drake_jump/studies/runner.py"] == ["drake_jump.model.params", "drake_jump.util"]
    assert found["drake_jump/control/free.py"] == ["drake_jump.control.base"]
    assert _contract_violations(tmp_path / "drake_jump", tmp_path, _contracts()) == []


@pytest.mark.parametrize(
    ("name", "text", "expected"),
    [
        (  # upward, at module level
            "drake_jump/model/bad.py",
            "from ..cli import main\n",
            "drake_jump/model/bad.py:1 drake_jump.model.bad -> drake_jump.cli (Layers",
        ),
        (  # upward, from a package's __init__, two levels
            "drake_jump/util/bad/__init__.py",
            "import math\nfrom ...sim import simulation\n",
            "drake_jump/util/bad/__init__.py:2 drake_jump.util.bad -> drake_jump.sim (Layers",
        ),
        (  # sideways between the independent folders of one layer
            "drake_jump/ocp/bad.py",
            "from ..analysis import report\n",
            "drake_jump/ocp/bad.py:1 drake_jump.ocp.bad -> drake_jump.analysis (Layers",
        ),
        (  # one stimulation family importing another: from . import x
            "drake_jump/control/countermovement.py",
            "from . import free\n",
            "drake_jump/control/countermovement.py:1 drake_jump.control.countermovement -> "
            "drake_jump.control.free (Stimulation families",
        ),
        (  # hidden in a function, and beyond the top package
            "drake_jump/model/deep.py",
            "def f():\n    from .... import x\n",
            "drake_jump/model/deep.py:2 <beyond the top package: ....>",
        ),
    ],
)
def test_the_contract_check_finds_a_relative_import_that_breaks_them(
    tmp_path, name, text, expected
):
    _write_package(tmp_path, RELATIVE_IMPORTS | {name: text})
    broken = _contract_violations(tmp_path / "drake_jump", tmp_path, _contracts())
    assert len(broken) == 1 and broken[0].startswith(expected), broken


def test_a_function_local_relative_import_is_found(tmp_path):
    _write_package(
        tmp_path,
        RELATIVE_IMPORTS
        | {
            "drake_jump/sim/__init__.py": "",
            "drake_jump/sim/x.py": "def f():\n    from . import y\n",
        },
    )
    assert _local_package_imports(tmp_path / "drake_jump/sim/x.py", tmp_path) == [
        "drake_jump/sim/x.py:2 drake_jump.sim.y"
    ]
