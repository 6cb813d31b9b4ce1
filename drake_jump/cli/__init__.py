"""The ``drake-jump`` command line: one sub-command per module of this package."""

from drake_jump.cli.main import main

__all__ = ["main"]
