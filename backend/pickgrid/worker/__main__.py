"""`python -m pickgrid.worker ARGS` is `pickgrid worker ARGS`."""

from __future__ import annotations

import sys

from pickgrid.cli import main

if __name__ == "__main__":
    sys.exit(main(["worker", *sys.argv[1:]]))
