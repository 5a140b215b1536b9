"""The simulated cell's arm: moves are instant (or paced by `seconds_per_metre`), suction asks the cell."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from pickgrid.geometry import GeometryError
from pickgrid.geometry.transforms import as_pose
from pickgrid.sim.cell import SimCell
from pickgrid.worker.arm import ArmStatus
from pickgrid.worker.arm.poses import pose_down
from pickgrid.worker.errors import ArmError

logger = logging.getLogger(__name__)

REACH = 0.85  # metres from the base the TCP may go (an xArm 6 reaches about 0.7 m)
HOME = (0.30, 0.0, 0.40)  # metres, the TCP's start position


class SimArm:
    """An arm that is wherever it was told to be; faults can be injected with `fail_next_move`."""

    def __init__(self, cell: SimCell, seconds_per_metre: float = 0.0) -> None:
        self.cell = cell
        self.seconds_per_metre = seconds_per_metre
        self._pose = pose_down(np.array(HOME), 0.0)
        self._vacuum = False
        self._status = ArmStatus()
        self._fail_next: int | None = None
        self._lock = threading.Lock()
        self.moves: list[np.ndarray] = []

    def fail_next_move(self, error_code: int = 31) -> None:
        self._fail_next = error_code

    def move_to(self, T_world_gripper: np.ndarray, speed: float | None = None) -> None:
        try:
            T = as_pose(T_world_gripper, "T_world_gripper")
        except GeometryError as exc:
            raise ArmError(f"sim arm: {exc}") from exc
        with self._lock:
            if not self._status.ok:
                raise ArmError(
                    f"sim arm: not ready (error {self._status.error})",
                    code=1,
                    controller_error=self._status.error,
                )
            if self._fail_next is not None:
                self._status, self._fail_next = ArmStatus(error=self._fail_next, stopped=True), None
                raise ArmError(
                    f"sim arm: controller error {self._status.error}",
                    code=1,
                    controller_error=self._status.error,
                )
            if np.linalg.norm(T[:3, 3]) > REACH or T[2, 3] < 0.0:
                raise ArmError(f"sim arm: {T[:3, 3].round(3).tolist()} is out of reach", code=12)
            distance = float(np.linalg.norm(T[:3, 3] - self._pose[:3, 3]))
            self._pose = T.copy()
            self.moves.append(T.copy())
        if self.seconds_per_metre > 0:
            time.sleep(distance * self.seconds_per_metre)

    def vacuum(self, on: bool) -> bool:
        with self._lock:
            if not self._status.ok:
                raise ArmError("sim arm: not ready", code=1, controller_error=self._status.error)
            self._vacuum = bool(on)
            return self.cell.suction(self._vacuum, self._pose)

    def pose(self) -> np.ndarray:
        with self._lock:
            return self._pose.copy()

    def status(self) -> ArmStatus:
        return self._status

    def clear_error(self) -> None:
        self._status = ArmStatus()

    def stop(self) -> None:
        with self._lock:
            self._status = ArmStatus(
                error=self._status.error, warning=self._status.warning, stopped=True
            )

    def close(self) -> None:
        pass
