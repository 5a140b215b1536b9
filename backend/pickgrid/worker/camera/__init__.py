"""Cameras behind one small protocol: RealSense (pyrealsense2), OAK (depthai 3.x), the simulated cell.

A capture is a `Frame`: colour and depth aligned to the same pixels, and the `CameraModel` that
lifts them (intrinsics, depth scale, the camera's pose in the robot base frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from pickgrid.geometry import CameraModel
from pickgrid.worker.errors import CameraError

CAPTURE_TIMEOUT = 5.0  # seconds a capture may take before CameraError


@dataclass(frozen=True)
class Frame:
    """rgb : (H, W, 3) uint8 RGB. depth_raw : (H, W) uint16, metres = value * camera.depth_scale, 0 = none."""

    rgb: np.ndarray
    depth_raw: np.ndarray
    camera: CameraModel

    def __post_init__(self) -> None:
        rgb, depth = np.asarray(self.rgb), np.asarray(self.depth_raw)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise CameraError(f"rgb: expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        if depth.shape != rgb.shape[:2] or depth.dtype != np.uint16:
            raise CameraError(
                f"depth: expected {rgb.shape[:2]} uint16 aligned to colour, got {depth.shape} {depth.dtype}"
            )


@runtime_checkable
class Camera(Protocol):
    def capture(self, timeout: float = CAPTURE_TIMEOUT) -> Frame:
        """One aligned colour + depth frame; raises CameraError on failure or timeout."""
        ...

    def close(self) -> None: ...


__all__ = ["CAPTURE_TIMEOUT", "Camera", "Frame"]
