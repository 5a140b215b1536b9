"""Gripper poses and the xArm's [x, y, z, roll, pitch, yaw] convention."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from pickgrid.geometry import GeometryError, is_rigid, yaw_of
from pickgrid.worker.arm.poses import pose_down, pose_from_xarm, xarm_from_pose

metres = st.floats(-1.0, 1.0, allow_nan=False)
angles = st.floats(-math.pi + 1e-6, math.pi, allow_nan=False)


@given(metres, metres, metres, angles)
def test_pose_down_points_the_tool_down_with_the_wrist_at_yaw(x, y, z, yaw):
    T = pose_down(np.array([x, y, z]), yaw)
    assert is_rigid(T)
    assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    assert_allclose(T[:3, 3], [x, y, z])
    assert math.isclose(math.remainder(yaw_of(T[:3, :3]) - yaw, 2 * math.pi), 0.0, abs_tol=1e-9)


@given(metres, metres, metres, angles, st.floats(-1.5, 1.5), angles)
def test_xarm_pose_round_trips_through_the_matrix(x, y, z, roll, pitch, yaw):
    T = pose_from_xarm([1000 * x, 1000 * y, 1000 * z, roll, pitch, yaw])
    assert is_rigid(T)
    assert_allclose(pose_from_xarm(xarm_from_pose(T)), T, atol=1e-9)


@given(angles)
def test_a_top_down_gripper_is_roll_pi_pitch_zero_in_xarm_terms(yaw):
    x, y, z, roll, pitch, out_yaw = xarm_from_pose(pose_down(np.array([0.3, -0.1, 0.2]), yaw))
    assert_allclose([x, y, z], [300.0, -100.0, 200.0])
    assert math.isclose(abs(roll), math.pi, abs_tol=1e-9) and math.isclose(pitch, 0.0, abs_tol=1e-9)
    assert math.isclose(math.remainder(out_yaw - yaw, 2 * math.pi), 0.0, abs_tol=1e-9)


def test_bad_poses_are_refused_with_what_arrived():
    with pytest.raises(GeometryError, match="3 finite metres"):
        pose_down(np.array([0.0, np.nan, 0.0]), 0.0)
    with pytest.raises(GeometryError, match="6 finite numbers"):
        pose_from_xarm([1.0, 2.0, 3.0])
    with pytest.raises(GeometryError, match="not a rigid"):
        xarm_from_pose(np.diag([2.0, 1.0, 1.0, 1.0]))
