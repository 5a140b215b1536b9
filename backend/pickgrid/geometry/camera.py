"""Pinhole camera with optional OpenCV distortion, depth scale and extrinsics.

Pixel (u, v) = (column, row); integer coordinates are pixel centres (OpenCV convention).
Camera optical frame: x right, y down, z forward. Distortion coefficients follow OpenCV's order
(k1, k2, p1, p2[, k3[, k4, k5, k6]]) and are honoured both when lifting pixels and projecting points.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from pickgrid.geometry.errors import GeometryError
from pickgrid.geometry.transforms import as_pose, invert_rigid, transform_points

VALID_DISTORTION_LENGTHS = (0, 4, 5, 8, 12, 14)
# OpenCV's default 5 iterations leave up to 0.2 px of round-trip error near the image edges
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)


def _as_intrinsics(K: object) -> np.ndarray:
    arr = np.asarray(K, dtype=float)
    if arr.shape != (3, 3):
        raise GeometryError(f"K: expected a 3x3 matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError("K: contains NaN or infinity")
    if arr[0, 0] <= 0 or arr[1, 1] <= 0:
        raise GeometryError(
            f"K: focal lengths must be positive, got fx={arr[0, 0]}, fy={arr[1, 1]}"
        )
    if not np.allclose(arr[2], [0.0, 0.0, 1.0]) or abs(arr[1, 0]) > 1e-9:
        raise GeometryError("K: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")
    return arr


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics, distortion, depth scale and pose of one camera.

    K : (3, 3) float, pixels.
    distortion : (D,) float, OpenCV order, D in {0, 4, 5, 8, 12, 14}.
    depth_scale : metres per unit of the 16-bit depth image.
    T_world_camera : (4, 4) float, the camera's pose in the world.
    """

    K: np.ndarray
    depth_scale: float = 0.001
    T_world_camera: np.ndarray = field(default_factory=lambda: np.eye(4))
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _as_intrinsics(self.K))
        object.__setattr__(self, "T_world_camera", as_pose(self.T_world_camera, "T_world_camera"))
        dist = np.asarray(
            self.distortion if self.distortion is not None else [], dtype=float
        ).reshape(-1)
        if dist.size not in VALID_DISTORTION_LENGTHS:
            raise GeometryError(
                f"distortion: expected 4, 5, 8, 12 or 14 coefficients, got {dist.size}"
            )
        if not np.all(np.isfinite(dist)):
            raise GeometryError("distortion: contains NaN or infinity")
        object.__setattr__(self, "distortion", dist)
        scale = float(self.depth_scale)
        if not np.isfinite(scale) or scale <= 0:
            raise GeometryError(f"depth_scale: expected a positive number, got {self.depth_scale}")
        object.__setattr__(self, "depth_scale", scale)

    # -- serialisation ---------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CameraModel:
        """Build from the contract's camera JSON: {"K", "depth_scale", "T_world_camera", "distortion"?}."""
        if not isinstance(data, dict):
            raise GeometryError("camera: expected an object with K, depth_scale, T_world_camera")
        if "K" not in data:
            raise GeometryError("camera: K is required")
        try:
            return cls(
                K=np.asarray(data["K"], dtype=float),
                depth_scale=float(data.get("depth_scale", 0.001)),
                T_world_camera=np.asarray(data.get("T_world_camera", np.eye(4)), dtype=float),
                distortion=np.asarray(data.get("distortion") or [], dtype=float),
            )
        except (TypeError, ValueError) as exc:
            if isinstance(exc, GeometryError):
                raise
            raise GeometryError(f"camera: {exc}") from exc

    def to_dict(self) -> dict[str, Any]:
        """The contract's camera JSON."""
        out: dict[str, Any] = {
            "K": self.K.tolist(),
            "depth_scale": self.depth_scale,
            "T_world_camera": self.T_world_camera.tolist(),
        }
        if self.distortion.size:
            out["distortion"] = self.distortion.tolist()
        return out

    @property
    def has_distortion(self) -> bool:
        return bool(self.distortion.size and np.any(self.distortion != 0))

    @property
    def T_camera_world(self) -> np.ndarray:
        return invert_rigid(self.T_world_camera)

    # -- pixels <-> rays -------------------------------------------------------------------------

    def normalized(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted normalised image coordinates (N, 2) (x/z, y/z) of pixels `uv` (N, 2)."""
        uv = _as_pixels(uv)
        if self.has_distortion:
            pts = cv2.undistortPoints(
                uv.reshape(-1, 1, 2),
                self.K,
                self.distortion,
                R=np.eye(3),
                P=np.eye(3),
                criteria=UNDISTORT_CRITERIA,
            )
            return pts.reshape(-1, 2)
        fx, fy, cx, cy, s = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2], self.K[0, 1]
        y = (uv[:, 1] - cy) / fy
        x = (uv[:, 0] - cx - s * y) / fx
        return np.stack([x, y], axis=1)

    def deproject(self, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Lift pixels `uv` (N, 2) with z-depths `depth_m` (N,) metres to points (N, 3), camera frame."""
        xy = self.normalized(uv)
        z = np.asarray(depth_m, dtype=float).reshape(-1)
        if z.shape[0] != xy.shape[0]:
            raise GeometryError(f"expected {xy.shape[0]} depths, got {z.shape[0]}")
        return np.column_stack([xy * z[:, None], z])

    def deproject_world(self, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Like `deproject` but in the world frame: points (N, 3)."""
        return transform_points(self.T_world_camera, self.deproject(uv, depth_m))

    def rays_world(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray origin (3,) and unit directions (N, 3) in the world frame through pixels `uv` (N, 2)."""
        xy = self.normalized(uv)
        d_cam = np.column_stack([xy, np.ones(len(xy))])
        d_world = d_cam @ self.T_world_camera[:3, :3].T
        d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
        return self.T_world_camera[:3, 3].copy(), d_world

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """Project points (N, 3), camera frame, to pixels (N, 2); points behind the camera give NaN."""
        pts = np.asarray(points_camera, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise GeometryError(f"expected (N, 3) points, got shape {pts.shape}")
        out = np.full((len(pts), 2), np.nan)
        front = pts[:, 2] > 1e-9
        if not np.any(front):
            return out
        if self.has_distortion:
            uv, _ = cv2.projectPoints(
                pts[front].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K, self.distortion
            )
            out[front] = uv.reshape(-1, 2)
        else:
            p = pts[front] @ self.K.T
            out[front] = p[:, :2] / p[:, 2:3]
        return out

    def project_world(self, points_world: np.ndarray) -> np.ndarray:
        """Project points (N, 3), world frame, to pixels (N, 2)."""
        return self.project(transform_points(self.T_camera_world, points_world))

    # -- whole depth images ----------------------------------------------------------------------

    def depth_metres(self, depth_raw: np.ndarray) -> np.ndarray:
        """(H, W) float metres from a raw 16-bit depth image; 0 (no depth) becomes NaN."""
        return depth_to_metres(depth_raw, self.depth_scale)

    def depth_to_points(
        self, depth_m: np.ndarray, mask: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame points (N, 3) and their pixels (N, 2) for valid depths (H, W metres, NaN = none)."""
        depth_m = np.asarray(depth_m, dtype=float)
        valid = np.isfinite(depth_m) & (depth_m > 0)
        if mask is not None:
            valid &= np.asarray(mask, dtype=bool)
        v, u = np.nonzero(valid)
        uv = np.column_stack([u, v]).astype(float)
        return self.deproject(uv, depth_m[v, u]), uv


def depth_to_metres(depth_raw: np.ndarray, depth_scale: float) -> np.ndarray:
    """(H, W) float metres = raw * depth_scale from a raw 16-bit depth image; 0 (no depth) becomes NaN."""
    depth = np.asarray(depth_raw, dtype=float) * depth_scale
    depth[np.asarray(depth_raw) == 0] = np.nan
    return depth


def _as_pixels(uv: object) -> np.ndarray:
    arr = np.asarray(uv, dtype=float)
    if arr.ndim == 1 and arr.size == 2:
        arr = arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise GeometryError(f"expected (N, 2) pixels, got shape {arr.shape}")
    return arr
