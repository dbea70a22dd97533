"""``python -m redres``: the same command line as ``redres`` (see :mod:`redres.cli`)."""

import sys

from .cli import main

sys.exit(main())
