"""Shared pieces for the worker tests: a small simulated cell and its picks, the fakes on sys.path."""

from __future__ import annotations

import sys
import threading
from dataclasses import replace
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))

from pickgrid.sim.cell import CellSpec, SimCell  # noqa: E402
from pickgrid.worker.arm.sim import SimArm  # noqa: E402
from pickgrid.worker.client import JobClient  # noqa: E402
from pickgrid.worker.loop import Worker, WorkerConfig  # noqa: E402
from pickgrid.worker.main import sim_robot  # noqa: E402

SMALL_TRAY = replace(CellSpec().tray, rows=2, cols=2, width_px=320, height_px=180)


@pytest.fixture
def cell() -> SimCell:
    """A 2x2 tray of cans, rendered small so that scans are quick."""
    return SimCell(replace(CellSpec(), tray=SMALL_TRAY))


def true_picks(cell: SimCell, offset=(0.0, 0.0)) -> list[dict]:
    """One pick per product left in `cell`, at its true top-face centre (+ an xy offset, metres)."""
    picks = []
    for k, (centre, truth) in enumerate(zip(cell.centres_base(), cell.products, strict=True)):
        position = [centre[0] + offset[0], centre[1] + offset[1], centre[2]]
        picks.append(
            {
                "label_id": k + 1,
                "u": float(truth.pixel[0]),
                "v": float(truth.pixel[1]),
                "yaw": float(truth.yaw),
                "position": position,
            }
        )
    return picks


def make_worker(cell, server, arm=None, **config):
    """A worker on the simulated cell (or `arm`), talking to the fake job server, one job by default."""
    robot = sim_robot(cell, arm or SimArm(cell))
    client = JobClient("http://server", server.token, transport=server.transport)
    settings = {"worker_name": "sim-1", "once": True, **config}
    return Worker(client, robot, WorkerConfig(**settings), threading.Event())
