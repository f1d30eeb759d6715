"""``python -m batchstill.cli``: the command line (see :mod:`batchstill.__main__` for the entry
point that also notes signals arriving during the imports)."""

import sys

from . import main

sys.exit(main())
