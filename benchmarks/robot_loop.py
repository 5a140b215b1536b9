"""The whole robot loop per simulated cell: real server and worker processes, a tray labelled over HTTP.

    .venv/bin/python benchmarks/robot_loop.py sim-cans sim-boxes sim-cans-halfturn sim-cans-plain

Prints picks that succeeded, orientations within 30 degrees, median and worst orientation error and
seconds per pick. The harness lives beside the end-to-end test that uses it (tests/e2e/robot_loop.py).
"""

import runpy
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    runpy.run_path(str(ROOT / "tests" / "e2e" / "robot_loop.py"), run_name="__main__")
