"""``python -m formctl``: the command line (the application layer lives in sims)."""

import sys

# The one import from sims inside formctl: this is the application's entry
# point, not library code, so the library's one-way imports are unaffected.
from sims.cli import main

sys.exit(main())
