"""``python -m sims.cli``: the ``formctl`` command line."""

import sys

from . import main

sys.exit(main())
