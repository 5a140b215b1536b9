"""Arms behind one small protocol: the xArm through its SDK, and the simulated cell's arm.

Poses are `T_world_gripper` (4, 4), metres, world = the robot base frame; the gripper frame is the TCP
at the suction cup's face with z pointing out of the tool (world down when picking from above).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from pickgrid.worker.arm.poses import pose_down, pose_from_xarm, xarm_from_pose


@dataclass(frozen=True)
class ArmStatus:
    """The controller's error and warning codes (0 = none) and whether the arm is stopped."""

    error: int = 0
    warning: int = 0
    stopped: bool = False

    @property
    def ok(self) -> bool:
        return self.error == 0 and not self.stopped


@runtime_checkable
class Arm(Protocol):
    """What the worker needs from an arm. Every method returns within its driver's timeouts."""

    def move_to(self, T_world_gripper: np.ndarray, speed: float | None = None) -> None:
        """Move the TCP in a straight line to the pose (4, 4); speed in m/s. Raises ArmError."""
        ...

    def vacuum(self, on: bool) -> bool:
        """Switch the suction; returns True when the cup reports a seal (always False when off)."""
        ...

    def pose(self) -> np.ndarray:
        """The TCP pose T_world_gripper (4, 4)."""
        ...

    def status(self) -> ArmStatus:
        """The controller's error state, read fresh."""
        ...

    def clear_error(self) -> None:
        """Clear the controller error and re-enable motion. Raises ArmError when it will not clear."""
        ...

    def stop(self) -> None:
        """Stop all motion now."""
        ...

    def close(self) -> None: ...


__all__ = ["Arm", "ArmStatus", "pose_down", "pose_from_xarm", "xarm_from_pose"]
