"""`python -m pickgrid.worker`: the worker with every option, including the simulated cell's report.

`pickgrid worker` (the main command line) is the usual way in; this entry point adds the options
that only tests and demos need (`--cell-report`, `--heartbeat-interval`, `--sim-seconds-per-metre`).
"""

from __future__ import annotations

import argparse
import logging
import sys

from pickgrid.worker.main import CAMERAS, ROBOTS, run_worker


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pickgrid.worker", description=__doc__)
    parser.add_argument("--server", required=True)
    parser.add_argument("--token", required=True)
    parser.add_argument("--robot", choices=ROBOTS, default="sim")
    parser.add_argument("--camera", choices=CAMERAS, default="sim")
    parser.add_argument("--name", dest="worker_name")
    parser.add_argument("--cell")
    parser.add_argument("--arm-ip", dest="arm_ip")
    parser.add_argument("--poll-interval", dest="poll_interval", type=float)
    parser.add_argument("--lease-seconds", dest="lease_seconds", type=float)
    parser.add_argument("--heartbeat-interval", dest="heartbeat_interval", type=float)
    parser.add_argument("--demo-scans", dest="demo_scans", type=int)
    parser.add_argument(
        "--cell-report", dest="cell_report", help="write the simulated cell's truth here (JSON)"
    )
    parser.add_argument(
        "--sim-seconds-per-metre",
        dest="sim_seconds_per_metre",
        type=float,
        help="pace the simulated arm",
    )
    parser.add_argument("--once", action="store_true", default=None)
    parser.add_argument("--log-level", default="INFO")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=args.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    fixed = {"server", "token", "robot", "camera", "log_level"}
    options = {k: v for k, v in vars(args).items() if k not in fixed and v is not None}
    run_worker(args.server, args.token, args.robot, args.camera, **options)
    return 0


if __name__ == "__main__":
    sys.exit(main())
