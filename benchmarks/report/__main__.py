"""``python -m benchmarks.report``: runs the command line in ``benchmarks.report.main``."""

import sys

from benchmarks.report import main

sys.exit(main())
