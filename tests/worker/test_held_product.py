"""An arm error while a product is in the gripper, on the fake xArm controller through the real SDK:
the product is put back where it was picked when the arm may move, else held (never dropped) and the
worker halts until an operator clears it through the API."""

from __future__ import annotations

import numpy as np
import pytest

from fakes.job_server import FakeJobServer
from fakes.xarm_controller import FakeXArmController
from pickgrid.worker.arm.xarm import XArm

from .conftest import make_worker, true_picks

pytestmark = pytest.mark.hardware


class FaultOnSeal:
    """The cell as the controller's world; the move after the first seal ends in `error_code`."""

    def __init__(self, cell, error_code: int) -> None:
        self.cell = cell
        self.error_code = error_code
        self.controller: FakeXArmController | None = None

    def suction(self, on: bool, T_world_gripper: np.ndarray) -> bool:
        sealed = self.cell.suction(on, T_world_gripper)
        if on and sealed and self.error_code and self.controller is not None:
            self.controller.fail_next_move(self.error_code)  # the lift stops with the product held
            self.error_code = 0
        return sealed


def _run(cell, error_code: int):
    world = FaultOnSeal(cell, error_code)
    server = FakeJobServer()
    picks = true_picks(cell)[:2]
    job = server.add_job(picks)
    fake = FakeXArmController(world=world, time_scale=0.02)
    world.controller = fake
    fake.start()
    arm = XArm(fake.host, call_timeout=3.0)
    worker = make_worker(cell, server, arm=arm, worker_name="xarm-1")
    return server, job, picks, fake, worker


def test_a_recoverable_error_while_holding_puts_the_product_back(cell) -> None:
    server, job, picks, fake, worker = _run(cell, 31)  # a collision on the lift
    try:
        assert worker.run() == 1
    finally:
        worker.robot.close()
        fake.stop()
    first = server.results[job][0]
    assert first["success"] is False and first["label_state"] == "returned"
    assert "put back at its pick point" in first["error"]
    assert cell.held is None and not worker.halted
    (placement,) = cell.placements
    assert not placement.on_conveyor
    assert np.linalg.norm(placement.position[:2] - np.asarray(picks[0]["position"])[:2]) < 0.01


def test_an_unrecoverable_error_while_holding_holds_and_halts_until_cleared(cell) -> None:
    server, job, _, fake, worker = _run(cell, 11)  # a servo error: the arm must not move
    second = server.add_job(true_picks(cell)[2:3])
    try:
        worker.run()
        assert cell.held is not None  # never dropped: the vacuum is still on
        assert server.status[job] == "failed" and server.failures[job]["retry"] is False
        assert server.failures[job]["halt"] is True
        assert (
            "label 1" in server.failures[job]["error"] and "held" in server.failures[job]["error"]
        )
        assert worker.halted and worker.run_once() is False
        assert server.status[second] == "queued"

        worker.robot.arm.clear_error()  # the operator clears the arm at the pendant...
        assert worker.run_once() is False  # ...but the halt on the server still stands
        assert cell.held is not None
        server.halted = None  # POST /api/workers/xarm-1/clear
        assert worker.run_once() is True
        assert not worker.halted and server.results[second][0]["success"] is True
    finally:
        worker.robot.close()
        fake.stop()
