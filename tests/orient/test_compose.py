"""compose_place_yaw (thesis eq. 4.10) checked against the full frame chain with matrices."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pickgrid.geometry import rot_z, wrap_angle, yaw_of
from pickgrid.orient import OrientError, compose_place_yaw

angles = st.floats(-np.pi, np.pi, allow_nan=False)
DOWN = np.diag([1.0, -1.0, -1.0])  # gripper z pointing down at the place


@given(requested=angles, psi=angles, direction=angles)
def test_place_yaw_turns_the_requested_face_towards_the_place_direction(requested, psi, direction):
    g = compose_place_yaw(requested, psi, direction)
    R_world_gripper = rot_z(g) @ DOWN
    R_gripper_canonical = rot_z(psi)  # p_gripper = Rz(psi) p_canonical + t
    face_canonical = np.array([np.cos(requested), np.sin(requested), 0.0])
    face_world = R_world_gripper @ R_gripper_canonical @ face_canonical
    assert abs(face_world[2]) < 1e-9
    assert abs(wrap_angle(np.arctan2(face_world[1], face_world[0]) - direction)) < 1e-9


@given(requested=angles, psi=angles, direction=angles)
def test_place_yaw_is_wrapped_and_equals_the_commanded_gripper_yaw(requested, psi, direction):
    g = compose_place_yaw(requested, psi, direction)
    assert -np.pi < g <= np.pi
    assert abs(wrap_angle(yaw_of(rot_z(g) @ DOWN) - g)) < 1e-9


def test_no_in_hand_turn_and_no_request_places_with_the_place_direction():
    assert compose_place_yaw(0.0, 0.0, 0.5) == pytest.approx(0.5)


@pytest.mark.parametrize("bad", [None, float("nan"), float("inf"), "1.0"])
def test_place_yaw_rejects_missing_or_non_finite_angles(bad):
    with pytest.raises(OrientError):
        compose_place_yaw(0.1, bad, 0.0)
    with pytest.raises(OrientError):
        compose_place_yaw(bad, 0.1, 0.0)
