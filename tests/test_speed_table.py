"""The speed tables of README.md and docs/speed.md are the one the benchmark wrote.

``make bench`` (benchmarks/bench_simulate.py) writes docs/speed_table.md and refreshes
its copies in README.md ("## Speed") and docs/speed.md (section 1) between two markers;
a table edited by hand, or a copy left behind by a new measurement, fails here.
"""

from __future__ import annotations

from .conftest import DATA

ROOT = DATA.parents[1]
BEGIN = "<!-- speed table: written by benchmarks/bench_simulate.py (make bench) -->"
END = "<!-- end of speed table -->"


def _block(text: str) -> str:
    start, end = text.find(BEGIN), text.find(END)
    assert 0 <= start < end, "no speed table between the markers"
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    return text[start : end + len(END)]


def test_the_generated_table_is_one_block_with_the_diagram_rows():
    text = (ROOT / "docs" / "speed_table.md").read_text(encoding="utf-8")
    block = _block(text)
    assert text.strip() == block
    for row in ("| Diagram, RK3 accuracy 1e-3, no loggers |", "| `simulate()`: Diagram"):
        assert row in block
    assert "Measured 20" in block  # the date of the measurement


def test_readme_and_design_notes_show_the_generated_table():
    generated = _block((ROOT / "docs" / "speed_table.md").read_text(encoding="utf-8"))
    for name in ("README.md", "docs/speed.md"):
        text = (ROOT / name).read_text(encoding="utf-8")
        assert _block(text) == generated, name
        assert "make bench" in text.replace(generated, ""), name  # and says who writes it


COMMANDS_BEGIN = "<!-- commands table: written by benchmarks/bench_commands.py -->"
COMMANDS_END = "<!-- end of commands table -->"


def test_readme_shows_the_generated_commands_table():
    """benchmarks/bench_commands.py writes docs/commands_table.md (whole commands timed
    from outside) and refreshes its copy in README.md."""
    text = (ROOT / "docs" / "commands_table.md").read_text(encoding="utf-8")
    start, end = text.find(COMMANDS_BEGIN), text.find(COMMANDS_END)
    assert 0 <= start < end and text.strip() == text[start : end + len(COMMANDS_END)]
    block = text[start : end + len(COMMANDS_END)]
    for row in ("| `drake-jump optimize`, new process, caches warm |", "| main job `study"):
        assert row in block
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert readme.count(COMMANDS_BEGIN) == 1 and block in readme
