"""The ``cgaplan`` console script: the command line, and Ctrl-C while it is still importing.

Importing the command line (numpy, numba, pydantic, typer, rich) takes a second or
more; a Ctrl-C then would print a KeyboardInterrupt traceback from deep inside an
import.  This module imports nothing heavy itself, so the ``try`` below covers the
whole start.
"""

from __future__ import annotations

import signal
import sys


def entry() -> None:
    """Run ``cgaplan`` with the arguments of this process and exit with its status."""
    try:
        from cgaplan.cli.app import main

        status = main()
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not interrupt the message
        sys.stderr.write("error: interrupted\n")
        sys.stderr.flush()
        status = 130
    sys.exit(status)
