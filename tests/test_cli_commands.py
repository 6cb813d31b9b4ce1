"""The command table of ``drake-jump``: a named sub-command loads its own module only,
and the table and the modules agree."""

from __future__ import annotations

import subprocess
import sys

import pytest

from drake_jump.cli.main import COMMANDS, build_parser, main


def test_every_module_registers_the_command_it_is_listed_under():
    for name in COMMANDS:
        parser = build_parser([name])
        sub = next(a for a in parser._actions if a.dest == "command")
        assert list(sub.choices) == [name]


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert f"    {name} " in out


def test_optimize_and_simulate_do_not_load_the_figure_code():
    """matplotlib (about 0.3 s of start-up) belongs to the figures of study and report."""
    code = (
        "import sys; from drake_jump.cli.main import main\n"
        "for c in ('optimize', 'simulate'):\n"
        "    try:\n"
        "        main([c, '--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip().splitlines()[-1] == "[]"
