"""``python -m benchmarks.claims``: runs the command line in ``benchmarks.claims.main``."""

import sys

from benchmarks.claims import main

sys.exit(main())
