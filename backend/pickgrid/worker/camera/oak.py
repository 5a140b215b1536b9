"""Luxonis OAK through the real `depthai` 3.x: Camera + StereoDepth aligned to colour, synced.

On a device the pipeline is: colour camera (CAM_A) and the stereo pair (CAM_B, CAM_C) -> StereoDepth
with its depth aligned to CAM_A at the colour size -> Sync (colour + depth with matching timestamps)
-> one host queue. Intrinsics and distortion come from the device's calibration (EEPROM), scaled
to the colour size; depth is in millimetres (depth_scale 0.001).

`OakCamera.from_queue` accepts any queue of synced `MessageGroup`s ("rgb", "depth") and a
`CalibrationHandler` (e.g. loaded from JSON), so the frame handling and calibration path runs
host-side without a device (`dai.Pipeline(False)`, host nodes, Sync on the host).
"""

from __future__ import annotations

import datetime
import logging
from pathlib import Path
from typing import Any

import numpy as np

from pickgrid.geometry import CameraModel, GeometryError
from pickgrid.worker.camera import CAPTURE_TIMEOUT, Frame
from pickgrid.worker.errors import CameraError

logger = logging.getLogger(__name__)

DEPTH_SCALE = 0.001  # metres per unit: StereoDepth outputs millimetres
DEFAULT_SIZE = (1280, 720)  # (width, height) of colour and aligned depth
SYNC_THRESHOLD = datetime.timedelta(
    milliseconds=20
)  # colour and depth closer than this are one frame
QUEUE_SIZE = 4  # synced groups buffered on the host (non-blocking: old ones are dropped)


def load_calibration(source: Any) -> Any:
    """A `dai.CalibrationHandler` from a handler, a JSON file path, or parsed EEPROM JSON (dict)."""
    import depthai as dai

    if isinstance(source, dai.CalibrationHandler):
        return source
    try:
        if isinstance(source, str | Path):
            return dai.CalibrationHandler(Path(source))
        return dai.CalibrationHandler.fromJson(source)
    except RuntimeError as exc:
        raise CameraError(f"OAK calibration unreadable: {exc}") from exc


def camera_model(
    calibration: Any, socket: Any, size: tuple[int, int], T_world_camera: np.ndarray
) -> CameraModel:
    """The colour camera's model at `size` (width, height) from a `CalibrationHandler`."""
    import depthai as dai

    try:
        K = np.asarray(calibration.getCameraIntrinsics(socket, size[0], size[1]), dtype=float)
        distortion = np.asarray(calibration.getDistortionCoefficients(socket), dtype=float)
        model = calibration.getDistortionModel(socket)
    except RuntimeError as exc:
        raise CameraError(f"OAK calibration has no usable intrinsics for {socket}: {exc}") from exc
    if model != dai.CameraModel.Perspective:
        logger.warning("OAK %s uses the %s lens model; ignoring its distortion", socket, model)
        distortion = np.zeros(0)
    elif not np.any(distortion):
        distortion = np.zeros(0)
    try:
        return CameraModel(
            K=K, depth_scale=DEPTH_SCALE, T_world_camera=T_world_camera, distortion=distortion
        )
    except GeometryError as exc:
        raise CameraError(f"OAK calibration unusable: {exc}") from exc


def frame_from_group(
    group: Any, calibration: Any, socket: Any, T_world_camera: np.ndarray
) -> Frame:
    """A Frame from a synced `MessageGroup` with "rgb" and "depth" (aligned to colour)."""
    names = set(group.getMessageNames())
    if not {"rgb", "depth"} <= names:
        raise CameraError(f"OAK: expected a group with rgb and depth, got {sorted(names)}")
    bgr = group["rgb"].getCvFrame()
    depth = np.asarray(group["depth"].getFrame())
    if bgr.ndim != 3 or bgr.shape[2] != 3:
        raise CameraError(f"OAK: expected a 3-channel colour frame, got shape {bgr.shape}")
    if depth.dtype != np.uint16 or depth.shape != bgr.shape[:2]:
        raise CameraError(
            f"OAK: depth {depth.shape} {depth.dtype} is not aligned to colour {bgr.shape[:2]}"
        )
    rgb = np.ascontiguousarray(bgr[..., ::-1], dtype=np.uint8)
    model = camera_model(calibration, socket, (bgr.shape[1], bgr.shape[0]), T_world_camera)
    return Frame(rgb, np.array(depth, dtype=np.uint16, copy=True), model)


class OakCamera:
    """An OAK device (by `device_id`, or the first one found)."""

    _pipeline: Any
    _queue: Any

    def __init__(
        self,
        T_world_camera: np.ndarray | None = None,
        *,
        device_id: str | None = None,
        size: tuple[int, int] = DEFAULT_SIZE,
    ) -> None:
        import depthai as dai

        self.T_world_camera = (
            np.eye(4) if T_world_camera is None else np.asarray(T_world_camera, float)
        )
        self.socket = dai.CameraBoardSocket.CAM_A
        try:
            device = dai.Device(dai.DeviceInfo(device_id)) if device_id else dai.Device()
            self._pipeline = dai.Pipeline(device)
            self._queue = self._build(dai, size)
            self._pipeline.start()
            self.calibration = device.readCalibration()
        except RuntimeError as exc:
            raise CameraError(f"OAK: cannot start the device: {exc}") from exc
        logger.info("OAK started", extra={"device_id": device_id, "size": size})

    @classmethod
    def from_queue(
        cls,
        queue: Any,
        calibration: Any,
        T_world_camera: np.ndarray | None = None,
        pipeline: Any = None,
    ) -> OakCamera:
        """A camera over an existing queue of synced groups; `pipeline` is stopped on close."""
        import depthai as dai

        camera = cls.__new__(cls)
        camera.T_world_camera = (
            np.eye(4) if T_world_camera is None else np.asarray(T_world_camera, float)
        )
        camera.socket = dai.CameraBoardSocket.CAM_A
        camera.calibration = load_calibration(calibration)
        camera._queue, camera._pipeline = queue, pipeline
        return camera

    def _build(self, dai: Any, size: tuple[int, int]) -> Any:
        p = self._pipeline
        colour = p.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_A)
        left = p.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_B)
        right = p.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_C)
        stereo = p.create(dai.node.StereoDepth)
        left.requestFullResolutionOutput().link(stereo.left)
        right.requestFullResolutionOutput().link(stereo.right)
        stereo.setDepthAlign(dai.CameraBoardSocket.CAM_A)
        stereo.setOutputSize(*size)
        sync = p.create(dai.node.Sync)
        sync.setSyncThreshold(SYNC_THRESHOLD)
        colour.requestOutput(size, dai.ImgFrame.Type.BGR888i).link(sync.inputs["rgb"])
        stereo.depth.link(sync.inputs["depth"])
        return sync.out.createOutputQueue(maxSize=QUEUE_SIZE, blocking=False)

    def capture(self, timeout: float = CAPTURE_TIMEOUT) -> Frame:
        try:
            group = self._queue.get(datetime.timedelta(seconds=timeout))
        except RuntimeError as exc:
            raise CameraError(f"OAK: {exc}") from exc
        if group is None:
            raise CameraError(f"OAK: no synced frame within {timeout:.1f} s")
        return frame_from_group(group, self.calibration, self.socket, self.T_world_camera)

    def close(self) -> None:
        pipeline: Any = self._pipeline
        self._pipeline = self._queue = None
        if pipeline is None:
            return
        try:
            pipeline.stop()
            pipeline.wait()
        except RuntimeError as exc:
            logger.warning("OAK stop: %s", exc)
