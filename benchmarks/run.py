"""Run the cgaplan benchmark: the same code as ``cgaplan bench`` (see benchmarks/README.md).

    python benchmarks/run.py [--quick] [--json FILE] [--threads N] [--out DIR]
"""

import sys

from cgaplan.apps.bench import main

if __name__ == "__main__":
    sys.exit(main())
