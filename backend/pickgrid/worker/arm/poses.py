"""Gripper poses: top-down picks and the xArm's [x, y, z, roll, pitch, yaw] convention.

The xArm reports its TCP as millimetres and roll/pitch/yaw with R = Rz(yaw) Ry(pitch) Rx(roll).
A top-down gripper (z pointing world down) with wrist yaw `yaw` is roll = pi, pitch = 0: its x axis
then has world yaw `yaw`, so `yaw_of(pose_down(p, yaw)[:3, :3]) == yaw`.
"""

from __future__ import annotations

import math

import numpy as np

from pickgrid.geometry import GeometryError, make_rigid, rot_z, wrap_angle
from pickgrid.geometry.transforms import as_pose

R_DOWN = np.diag([1.0, -1.0, -1.0])  # gripper z pointing world down, x along world x at yaw 0


def pose_down(position: np.ndarray, yaw: float) -> np.ndarray:
    """T_world_gripper (4, 4) with the TCP at `position` (3,) metres, z down, wrist yaw `yaw` radians."""
    p = np.asarray(position, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise GeometryError(f"position: expected 3 finite metres, got {position!r}")
    if not math.isfinite(float(yaw)):
        raise GeometryError(f"yaw: expected finite radians, got {yaw!r}")
    return make_rigid(rot_z(float(yaw)) @ R_DOWN, p)


def xarm_from_pose(T_world_gripper: np.ndarray) -> list[float]:
    """[x, y, z (mm), roll, pitch, yaw (radians, wrapped)] of a (4, 4) pose, R = Rz Ry Rx."""
    T = as_pose(T_world_gripper, "T_world_gripper")
    R = T[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put the whole turn into yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    x, y, z = (T[:3, 3] * 1000.0).tolist()
    return [x, y, z, float(wrap_angle(roll)), float(wrap_angle(pitch)), float(wrap_angle(yaw))]


def pose_from_xarm(pose: list[float] | np.ndarray) -> np.ndarray:
    """(4, 4) metres from [x, y, z (mm), roll, pitch, yaw (radians)]."""
    values = np.asarray(pose, dtype=float).reshape(-1)
    if values.shape != (6,) or not np.all(np.isfinite(values)):
        raise GeometryError(f"xArm pose: expected 6 finite numbers, got {pose!r}")
    x, y, z, roll, pitch, yaw = values
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return make_rigid(rot_z(yaw) @ Ry @ Rx, np.array([x, y, z]) / 1000.0)
