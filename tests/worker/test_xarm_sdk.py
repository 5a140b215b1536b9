"""The xArm driver and the worker through the real `xarm-python-sdk`, against the fake controller.

Nothing here mocks the SDK: `XArmAPI` opens real TCP sockets to the fake on loopback (502 control,
30002 reports), encodes its frames and parses the pushed reports as it would with an arm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fakes.job_server import FakeJobServer
from fakes.xarm_controller import FakeXArmController
from pickgrid.worker.arm.poses import pose_down
from pickgrid.worker.arm.xarm import XArm
from pickgrid.worker.errors import ArmError

from .conftest import make_worker, true_picks

pytestmark = pytest.mark.hardware


@pytest.fixture
def controller():
    with FakeXArmController(time_scale=0.05) as fake:
        yield fake


@pytest.fixture
def arm(controller):
    driver = XArm(controller.host, call_timeout=3.0, motion_timeout=10.0)
    yield driver
    driver.close()


def test_connect_enables_motion_and_reads_the_firmware_version(controller, arm):
    assert controller.s.enabled and controller.s.mode == 0
    assert {1, 11, 12, 19} <= controller.registers_seen()  # version, enable, state, mode
    assert arm.status().ok


def test_move_to_arrives_at_the_commanded_pose_in_metres_and_radians(controller, arm):
    target = pose_down(np.array([0.35, -0.12, 0.25]), 0.7)
    arm.move_to(target, speed=0.5)
    assert_allclose(controller.moves[-1][:3], [350.0, -120.0, 250.0], atol=1e-3)
    assert_allclose(controller.moves[-1][5], 0.7, atol=1e-5)
    assert_allclose(arm.pose(), target, atol=1e-4)


def test_move_to_waits_for_the_motion_to_finish(controller, arm):
    arm.move_to(pose_down(np.array([0.30, 0.20, 0.30]), -1.0), speed=0.1)
    assert controller.s.state == 2  # idle again: set_position(wait=True) returned after the move
    assert_allclose(controller.s.pose[:3], [300.0, 200.0, 300.0], atol=1e-3)


def test_vacuum_seals_only_where_the_world_offers_a_product(cell):
    with FakeXArmController(world=cell, time_scale=0.05) as fake:
        arm = XArm(fake.host, call_timeout=3.0)
        try:
            centre = cell.centres_base()[0]
            arm.move_to(pose_down(centre + [0.0, 0.0, 0.05], 0.0))
            assert arm.vacuum(True) is False  # 5 cm above the can: no seal, the SDK's wait runs out
            arm.vacuum(False)
            arm.move_to(pose_down(centre, 0.0))
            assert arm.vacuum(True) is True
            assert cell.held is not None
        finally:
            arm.close()


def test_a_controller_error_becomes_an_arm_error_and_clears(controller, arm):
    controller.fail_next_move(31)
    with pytest.raises(ArmError) as caught:
        arm.move_to(pose_down(np.array([0.3, 0.0, 0.2]), 0.0))
    assert caught.value.controller_error == 31
    assert "31 (Collision Caused Abnormal Current)" in str(caught.value)
    assert arm.status().error == 31 and arm.status().stopped
    arm.clear_error()
    assert arm.status().ok
    arm.move_to(pose_down(np.array([0.3, 0.0, 0.2]), 0.0))
    assert_allclose(controller.s.pose[2], 200.0, atol=1e-3)


def test_emergency_stop_leaves_the_arm_stopped(controller, arm):
    arm.stop()
    assert arm.status().stopped
    assert controller.s.state == 4


def test_a_controller_that_stops_answering_is_an_arm_error_not_a_hang(controller):
    arm = XArm(controller.host, call_timeout=1.0, motion_timeout=1.0)
    try:
        controller.muted.set()
        with pytest.raises(ArmError, match="did not return"):
            arm.move_to(pose_down(np.array([0.3, 0.1, 0.2]), 0.0))
    finally:
        controller.muted.clear()
        arm.close()


def test_worker_drives_the_fake_controller_through_the_real_sdk(cell):
    """A whole job: claim, four picks through XArmAPI, each product sealed and placed on the belt."""
    server = FakeJobServer()
    picks = true_picks(cell)
    job_id = server.add_job(picks)
    with FakeXArmController(world=cell, time_scale=0.02) as fake:
        arm = XArm(fake.host, call_timeout=3.0)
        worker = make_worker(cell, server, arm=arm, worker_name="xarm-1")
        try:
            assert worker.run() == 1
        finally:
            worker.robot.close()
    results = server.results[job_id]
    assert [r["success"] for r in results] == [True] * len(picks)
    assert len(cell.placements) == len(picks) and all(p.on_conveyor for p in cell.placements)
    # every pick went straight down on its label at the label's yaw
    for pick in picks:
        hits = [
            m
            for m in fake.moves
            if np.allclose(m[:3], np.asarray(pick["position"]) * 1000.0, atol=1e-2)
        ]
        assert hits and math.isclose(
            math.remainder(hits[0][5] - pick["yaw"], 2 * math.pi), 0.0, abs_tol=1e-5
        )
    assert {21, 127, 128} <= fake.registers_seen()  # linear moves, tool GPIO write and read
    assert cell.report()["left_in_tray"] == 0
