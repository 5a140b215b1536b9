"""The simulated cell's ground truth: seals, landings, orientation judgement, scans of what is left."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pickgrid.geometry import wrap_angle
from pickgrid.sim.cell import CellError, CellSpec, SimCell, cell_spec
from pickgrid.worker.arm.poses import pose_down

from .conftest import SMALL_TRAY


def test_suction_seals_only_within_the_tolerance_of_the_true_centre(cell):
    centre = cell.centres_base()[0]
    assert not cell.suction(True, pose_down(centre + [0.025, 0.0, 0.0], 0.0))  # 2.5 cm off: no seal
    assert cell.failed_seals == 1
    assert cell.suction(True, pose_down(centre + [0.0, 0.018, 0.0], 0.0))  # 1.8 cm off: sealed
    assert cell.held is not None and len(cell.products) == 3


def test_suction_needs_the_cup_on_the_top_face(cell):
    centre = cell.centres_base()[0]
    assert not cell.suction(True, pose_down(centre + [0.0, 0.0, 0.03], 0.0))


def test_a_released_product_lands_with_the_yaw_the_wrist_gave_it(cell):
    theta = cell.products[0].yaw
    centre = cell.centres_base()[0]
    g_pick, g_place = 0.4, -1.1
    cell.suction(True, pose_down(centre, g_pick))
    belt, _ = cell.place_pose()
    cell.suction(False, pose_down(belt + [0.0, 0.0, 0.12], g_place))
    placement = cell.placements[0]
    assert placement.on_conveyor
    assert math.isclose(placement.yaw, wrap_angle(g_place - (g_pick - theta)), abs_tol=1e-9)


def test_a_product_dropped_off_the_belt_is_not_on_the_conveyor(cell):
    cell.suction(True, pose_down(cell.centres_base()[0], 0.0))
    cell.suction(False, pose_down(np.array([0.4, 0.3, 0.2]), 0.0))
    assert not cell.placements[0].on_conveyor


def test_orientation_is_judged_on_the_canonical_frame_against_the_requested_rotation():
    requested = 0.8
    cell = SimCell(
        replace(CellSpec(), tray=SMALL_TRAY, model_views=2, requested_rotation=requested)
    )
    cell.suction(True, pose_down(cell.centres_base()[1], 0.3))
    psi = cell.held_object_yaw()
    belt, belt_yaw = cell.place_pose()
    # the wrist yaw that turns the held canonical frame to belt_yaw + requested
    cell.suction(False, pose_down(belt + [0.0, 0.0, 0.12], belt_yaw + requested + psi))
    judged = cell.report()["placements"][0]
    assert judged["orientation_error"] < 1e-9 and judged["accurate"]
    assert math.isclose(judged["canonical_yaw"], wrap_angle(belt_yaw + requested), abs_tol=1e-9)


def test_the_scan_shows_the_tray_without_the_picked_product(cell):
    before = cell.scan()
    centre = cell.centres_base()[0]
    u, v = np.round(before.camera.project_world(centre[None])[0]).astype(int)
    cell.suction(True, pose_down(centre, 0.0))
    after = cell.scan()
    depth_before = before.camera.depth_metres(before.depth_raw)[v, u]
    depth_after = after.camera.depth_metres(after.depth_raw)[v, u]
    camera_height = before.camera.T_world_camera[2, 3]
    assert_allclose(depth_before, camera_height - centre[2], atol=0.01)  # the can's top
    assert_allclose(depth_after, camera_height, atol=0.01)  # the tray floor (z = 0)


def test_the_inhand_view_needs_a_held_product_at_the_scan_station(cell):
    with pytest.raises(CellError, match="holds nothing"):
        cell.inhand_view(cell.scan_pose(0.0))
    cell.suction(True, pose_down(cell.centres_base()[0], 0.0))
    with pytest.raises(CellError, match="not at the scan station"):
        cell.inhand_view(pose_down(np.array([0.3, 0.0, 0.3]), 0.0))


def test_refill_restores_a_full_tray_with_a_new_layout(cell):
    first = cell.centres_base()
    cell.suction(True, pose_down(first[0], 0.0))
    cell.refill()
    assert len(cell.products) == 4 and cell.tray_number == 2
    assert not np.allclose(cell.centres_base(), first)


def test_cells_are_chosen_by_name_and_other_names_get_the_default_layout():
    assert cell_spec(None).name == "sim-cans"
    assert cell_spec("sim-boxes").tray.shape == "box"
    demo = cell_spec("demo-cell")
    assert demo.name == "demo-cell" and demo.tray == cell_spec("sim-cans").tray
    with pytest.raises(CellError, match="expected a name"):
        cell_spec("  ")
