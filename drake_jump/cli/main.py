"""The ``drake-jump`` command-line tool.

Each sub-command lives in :mod:`drake_jump.cli` as a module with
``register(subparsers)``; its handler returns the exit status. Every
:class:`~drake_jump.util.errors.DrakeJumpError`, and every malformed argument, becomes one
line on stderr and exit status 2.

A command line that names a sub-command imports that sub-command's module only (as
pip's command table does), so ``drake-jump optimize`` does not load matplotlib and the
figure code of ``study`` and ``report``; anything else (``--help``, ``--version``, an
unknown or missing command) builds the whole parser, so its help and its error list
every command.

Ctrl-C and SIGTERM are handled from the very start of :func:`main`, before the heavy
imports (:mod:`drake_jump.util.interrupts`; this module and the package's ``__init__``
import nothing heavy): at any moment they end the command with one line, ``drake-jump
COMMAND: interrupted``, and exit status 130 (SIGINT) or 143 (SIGTERM); a command that
has a best result so far writes it first, and further signals wait until it is written.
"""

from __future__ import annotations

import importlib
import sys

from drake_jump.util import interrupts

TYPE_CHECKING = False  # argparse and typing wait until Ctrl-C is handled
if TYPE_CHECKING:
    import argparse
    from collections.abc import Sequence
    from types import ModuleType

COMMANDS: dict[str, str] = {
    "simulate": "drake_jump.cli.simulate",
    "optimize": "drake_jump.cli.optimize",
    "study": "drake_jump.cli.study",
    "report": "drake_jump.cli.report",
    "countermovement": "drake_jump.cli.countermovement",
    "demo": "drake_jump.cli.demo",
    "export": "drake_jump.cli.export",
    "scale": "drake_jump.cli.scale",
    "forceplate": "drake_jump.cli.forceplate",
    "fit": "drake_jump.cli.fit",
    "cache": "drake_jump.cli.cache",
    "explore": "drake_jump.cli.explore",
}
"""Each sub-command's name and the module that registers it, in the order of --help."""


def command_modules(names: Sequence[str] | None = None) -> list[ModuleType]:
    """The modules of the sub-commands ``names`` (default: all), imported on demand."""
    return [importlib.import_module(COMMANDS[n]) for n in (names or COMMANDS)]


def _named_command(argv: Sequence[str]) -> str | None:
    """The sub-command an argument list names, if it is known and comes first (the
    top-level parser has no option that takes a value)."""
    for arg in argv:
        if arg == "--" or arg.startswith("-"):
            return None
        return arg if arg in COMMANDS else None
    return None


def build_parser(commands: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser with the sub-commands ``commands`` (default: all)."""
    from drake_jump.cli.common import OneLineParser
    from drake_jump.util.version import __version__

    parser = OneLineParser(
        prog="drake-jump",
        description="Simulate, optimise and analyse squat and countermovement jumps of a "
        "musculoskeletal model (Bobbert 2009) on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"drake_jump {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in command_modules(commands):
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); its exit status.

    Called with no ``argv`` (the ``drake-jump`` script, ``python -m drake_jump.cli``) it
    leaves its signal handlers in place when it returns, so that a late Ctrl-C is no
    traceback while the interpreter exits; otherwise it puts the previous ones back."""
    restore = interrupts.install()  # first: Ctrl-C during the imports is one line too
    entry = argv is None
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        named = _named_command(argv)
        try:
            status = _run(argv, named)
        except KeyboardInterrupt:
            status = _interrupted(named)
        except Exception:
            if interrupts.received() is None:
                raise
            # a library that turned the KeyboardInterrupt of its import into another
            # error (an ImportError of a half-imported module)
            status = _interrupted(named)
        if status == interrupts.EXIT_INTERRUPTED:
            status = interrupts.exit_status()  # 143 after SIGTERM
        return status
    finally:
        if entry:
            interrupts.finish()
        else:
            restore()


def _interrupted(command: str | None) -> int:
    print(f"drake-jump{' ' + command if command else ''}: interrupted", file=sys.stderr)
    return interrupts.EXIT_INTERRUPTED


def _run(argv: list[str], named: str | None) -> int:
    from drake_jump.cli.common import EXIT_USAGE
    from drake_jump.util.errors import DrakeJumpError

    parser = build_parser(None if named is None else [named])
    args = parser.parse_args(argv)
    try:
        status = int(args.handler(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return status
    except BrokenPipeError:
        return _reader_gone()
    except DrakeJumpError as err:
        print(f"drake-jump {args.command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return _interrupted(args.command)


def _reader_gone() -> int:
    """Standard output's reader has gone (``drake-jump ... | head -1``): stop without a
    word, as Unix tools do, with the status of a process ended by SIGPIPE (141)."""
    import os

    try:  # what is still buffered for the closed pipe goes nowhere
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 128 + 13


if __name__ == "__main__":
    sys.exit(main())
