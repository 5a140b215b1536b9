"""Intel RealSense through the real `pyrealsense2`: aligned colour + depth, intrinsics, depth scale.

Depth is aligned to the colour camera (`rs.align(rs.stream.color)`), so the frame's `CameraModel`
is the colour stream's intrinsics with the depth sensor's scale (metres per unit). A recording (a
`.db3` file, as `rs.recorder` writes) can stand in for the device: it plays through the same
pipeline, which is how the driver is tested without hardware.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from pickgrid.geometry import CameraModel, GeometryError
from pickgrid.worker.camera import CAPTURE_TIMEOUT, Frame
from pickgrid.worker.errors import CallTimeout, CameraError
from pickgrid.worker.timeouts import Deadline

logger = logging.getLogger(__name__)

START_TIMEOUT = 15.0  # seconds for the pipeline to start (USB enumeration, firmware checks)
DEFAULT_SIZE = (1280, 720)  # (width, height) pixels of both streams
DEFAULT_FPS = 30  # frames per second


def camera_model(
    intrinsics: Any, depth_scale: float, T_world_camera: np.ndarray, rs: Any
) -> CameraModel:
    """A CameraModel from `rs.intrinsics` (OpenCV-compatible Brown-Conrady coefficients kept)."""
    K = np.array(
        [
            [intrinsics.fx, 0.0, intrinsics.ppx],
            [0.0, intrinsics.fy, intrinsics.ppy],
            [0.0, 0.0, 1.0],
        ]
    )
    coeffs = np.asarray(intrinsics.coeffs, dtype=float)
    distortion = np.zeros(0)
    if np.any(coeffs != 0):
        if intrinsics.model == rs.distortion.brown_conrady:
            distortion = coeffs[:5]
        else:
            logger.warning(
                "RealSense distortion model %s is not OpenCV's; ignoring its coefficients",
                intrinsics.model,
            )
    try:
        return CameraModel(
            K=K, depth_scale=depth_scale, T_world_camera=T_world_camera, distortion=distortion
        )
    except GeometryError as exc:
        raise CameraError(f"RealSense intrinsics unusable: {exc}") from exc


class RealSenseCamera:
    """A RealSense device (by `serial`, or the first one) or a recording played back (`recording`)."""

    def __init__(
        self,
        T_world_camera: np.ndarray | None = None,
        *,
        serial: str | None = None,
        recording: str | None = None,
        size: tuple[int, int] = DEFAULT_SIZE,
        fps: int = DEFAULT_FPS,
    ) -> None:
        import pyrealsense2 as rs

        self._rs = rs
        self.T_world_camera = (
            np.eye(4) if T_world_camera is None else np.asarray(T_world_camera, float)
        )
        self._deadline = Deadline(f"realsense-{serial or recording or 'first'}")
        self._pipeline = rs.pipeline()
        try:
            config = self._config(rs, serial, recording, size, fps)
        except RuntimeError as exc:
            raise CameraError(f"RealSense: {exc}") from exc
        profile = self._call("start", self._pipeline.start, config, timeout=START_TIMEOUT)
        device = profile.get_device()
        if recording is not None:
            device.as_playback().set_real_time(
                False
            )  # frames as fast as we read them, none dropped
        self.depth_scale = float(device.first_depth_sensor().get_depth_scale())
        self._align = rs.align(rs.stream.color)
        logger.info(
            "RealSense started",
            extra={"serial": serial, "recording": recording, "depth_scale": self.depth_scale},
        )

    @staticmethod
    def _config(
        rs: Any, serial: str | None, recording: str | None, size: tuple[int, int], fps: int
    ) -> Any:
        config = rs.config()
        if recording is not None:
            config.enable_device_from_file(str(recording), repeat_playback=True)
            return config
        if serial:
            config.enable_device(serial)
        config.enable_stream(rs.stream.depth, size[0], size[1], rs.format.z16, fps)
        config.enable_stream(rs.stream.color, size[0], size[1], rs.format.rgb8, fps)
        return config

    def _call(self, what: str, fn: Any, *args: Any, timeout: float) -> Any:
        try:
            return self._deadline.call(fn, *args, timeout=timeout, what=what)
        except CallTimeout as exc:
            raise CameraError(str(exc)) from exc
        except (
            RuntimeError
        ) as exc:  # pyrealsense2 raises RuntimeError for device and timeout errors
            raise CameraError(f"RealSense {what}: {exc}") from exc

    def capture(self, timeout: float = CAPTURE_TIMEOUT) -> Frame:
        frames = self._call(
            "wait_for_frames",
            self._pipeline.wait_for_frames,
            int(timeout * 1000),
            timeout=timeout + 1.0,
        )
        aligned = self._align.process(frames)
        depth, colour = aligned.get_depth_frame(), aligned.get_color_frame()
        if not depth or not colour:
            raise CameraError("RealSense: the frameset lacks depth or colour")
        rgb = np.array(colour.get_data(), dtype=np.uint8, copy=True)
        if colour.profile.format() == self._rs.format.bgr8:
            rgb = rgb[..., ::-1].copy()
        depth_raw = np.array(depth.get_data(), dtype=np.uint16, copy=True)
        intrinsics = colour.profile.as_video_stream_profile().get_intrinsics()
        return Frame(
            rgb,
            depth_raw,
            camera_model(intrinsics, self.depth_scale, self.T_world_camera, self._rs),
        )

    def close(self) -> None:
        try:
            self._call("stop", self._pipeline.stop, timeout=5.0)
        except CameraError as exc:
            logger.warning("RealSense stop: %s", exc)
        finally:
            self._deadline.close()
