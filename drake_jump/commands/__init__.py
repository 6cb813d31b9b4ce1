"""Sub-commands of the ``drake-jump`` tool (see :mod:`drake_jump.cli`)."""
