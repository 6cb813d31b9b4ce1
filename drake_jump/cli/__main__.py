"""``python -m drake_jump.cli``: the ``drake-jump`` command."""

import sys

from drake_jump.cli.main import main

sys.exit(main())
