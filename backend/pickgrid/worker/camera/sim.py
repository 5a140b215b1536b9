"""Cameras of the simulated cell: the tray camera and the in-hand camera at the scan station."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pickgrid.sim.cell import CellError, SimCell
from pickgrid.worker.camera import CAPTURE_TIMEOUT, Frame
from pickgrid.worker.errors import CameraError


class SimTrayCamera:
    """Renders what is left in the cell's tray."""

    def __init__(self, cell: SimCell) -> None:
        self.cell = cell

    def capture(self, timeout: float = CAPTURE_TIMEOUT) -> Frame:
        view = self.cell.scan()
        return Frame(view.rgb, view.depth_raw, view.camera)

    def close(self) -> None:
        pass


class SimInhandCamera:
    """Renders the held product as the scan-station camera sees it; `arm_pose` gives the TCP pose."""

    def __init__(self, cell: SimCell, arm_pose: Callable[[], np.ndarray]) -> None:
        self.cell = cell
        self.arm_pose = arm_pose

    def capture(self, timeout: float = CAPTURE_TIMEOUT) -> Frame:
        try:
            view = self.cell.inhand_view(self.arm_pose())
        except CellError as exc:
            raise CameraError(str(exc)) from exc
        return Frame(view.rgb, view.depth_raw, view.camera)

    def close(self) -> None:
        pass
