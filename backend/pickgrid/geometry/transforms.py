"""Rigid transforms as 4x4 homogeneous matrices.

`T_a_b` maps coordinates in frame b to frame a: ``p_a = T_a_b @ p_b``.
"""

from __future__ import annotations

from typing import overload

import numpy as np

from pickgrid.geometry.errors import GeometryError

RIGID_TOLERANCE = 1e-4  # max |R^T R - I| entry and |det R - 1| accepted as rigid


def as_pose(T: object, name: str = "pose") -> np.ndarray:
    """Return `T` as a (4, 4) float array, raising GeometryError unless it is a finite rigid transform."""
    arr = np.asarray(T, dtype=float)
    if arr.shape != (4, 4):
        raise GeometryError(f"{name}: expected a 4x4 matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name}: contains NaN or infinity")
    if not is_rigid(arr):
        raise GeometryError(
            f"{name}: not a rigid transform (rotation must be orthonormal with det +1, last row 0 0 0 1)"
        )
    return arr


def is_rigid(T: np.ndarray, tol: float = RIGID_TOLERANCE) -> bool:
    """True when `T` (4, 4) has an orthonormal rotation block with det +1 and last row [0, 0, 0, 1]."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    orthonormal = np.max(np.abs(R.T @ R - np.eye(3))) <= tol
    proper = abs(np.linalg.det(R) - 1.0) <= tol
    bottom = np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=tol)
    return bool(orthonormal and proper and bottom)


def make_rigid(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Build a (4, 4) transform from rotation `R` (3, 3) and translation `t` (3,)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=float)
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def invert_rigid(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid (4, 4) transform without a general matrix inverse: T_b_a from T_a_b."""
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    return make_rigid(R.T, -R.T @ T[:3, 3])


def transform_points(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Map points (N, 3) in frame b to frame a with the (4, 4) transform `T_a_b`."""
    points_b = np.asarray(points_b, dtype=float)
    if points_b.ndim != 2 or points_b.shape[1] != 3:
        raise GeometryError(f"expected (N, 3) points, got shape {points_b.shape}")
    T_a_b = np.asarray(T_a_b, dtype=float)
    return points_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def rot_z(angle: float) -> np.ndarray:
    """Right-handed rotation (3, 3) by `angle` radians about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_of(R: np.ndarray) -> float:
    """Rotation about z (radians, wrapped to (-pi, pi]) of the x axis of `R` (3, 3) projected on xy."""
    R = np.asarray(R, dtype=float)
    return wrap_angle(float(np.arctan2(R[1, 0], R[0, 0])))


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: np.ndarray) -> np.ndarray: ...


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Wrap radians to (-pi, pi]: a float for a scalar, an array of the same shape for an array."""
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)
    if np.ndim(wrapped) == 0:
        return float(wrapped)
    return wrapped
