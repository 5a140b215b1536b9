"""The cell as the worker sees it: an arm, its cameras, the scan pose and the default place pose."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from pickgrid.worker.arm import Arm
from pickgrid.worker.camera import Camera

logger = logging.getLogger(__name__)


@dataclass
class Robot:
    """The cell as the worker sees it: an arm, its cameras, where to scan and where to place.

    scan_pose : T_world_gripper (4, 4) where `inhand_camera` sees the held product (None = no orienting).
    place_position : (3,) metres, the default place point on the belt surface; place_yaw radians.
    """

    arm: Arm
    camera: Camera
    inhand_camera: Camera | None = None
    scan_pose: np.ndarray | None = None
    place_position: np.ndarray | None = None
    place_yaw: float = 0.0
    cell: str | None = None

    def close(self) -> None:
        closed: list[object] = []
        for device in (self.inhand_camera, self.camera, self.arm):
            if device is None or any(device is c for c in closed):
                continue
            closed.append(device)
            try:
                device.close()
            except Exception:  # closing is best effort: one broken device must not hide the others
                logger.exception("closing %s failed", type(device).__name__)
