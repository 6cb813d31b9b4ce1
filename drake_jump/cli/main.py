"""The ``drake-jump`` command-line tool.

Each sub-command lives in :mod:`drake_jump.cli` as a module with
``register(subparsers)``; its handler returns the exit status. Every
:class:`~drake_jump.util.errors.DrakeJumpError`, and every malformed argument, becomes one
line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from drake_jump.cli import (
    countermovement,
    demo,
    export,
    forceplate,
    optimize,
    report,
    scale,
    simulate,
    study,
)
from drake_jump.cli.common import EXIT_INTERRUPTED, EXIT_USAGE, OneLineParser
from drake_jump.util.errors import DrakeJumpError
from drake_jump.util.version import __version__

COMMANDS = (simulate, optimize, study, report, countermovement, demo, export, scale, forceplate)
"""Modules of drake_jump.cli, in the order shown by --help."""


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="drake-jump",
        description="Simulate, optimise and analyse squat and countermovement jumps of a "
        "musculoskeletal model (Bobbert 2009) on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"drake_jump {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except DrakeJumpError as err:
        print(f"drake-jump {args.command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"drake-jump {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
