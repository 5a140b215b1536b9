"""The OAK driver's frame handling and calibration path through the real `depthai` 3.x, host-side.

No device: a host-only pipeline (`dai.Pipeline(False)`) with a threaded host node producing colour
and depth `ImgFrame`s, the real `Sync` node running on the host, and a `CalibrationHandler` loaded
from EEPROM JSON. The driver reads the synced groups from the pipeline's output queue.
"""

from __future__ import annotations

import datetime
import json
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pickgrid.worker.camera.oak import OakCamera, frame_from_group, load_calibration
from pickgrid.worker.errors import CameraError

pytestmark = pytest.mark.hardware

dai = pytest.importorskip("depthai")

W, H = 96, 54  # the colour size the driver asks the calibration to scale to
CALIB_SIZE = (1920, 1080)  # the size the intrinsics were calibrated at
K_CALIB = [[1500.0, 0.0, 959.5], [0.0, 1500.0, 539.5], [0.0, 0.0, 1.0]]
DISTORTION = [0.1, -0.05, 0.001, 0.002, 0.01] + [0.0] * 9


def calibration_json(tmp_path):
    handler = dai.CalibrationHandler()
    handler.setCameraIntrinsics(dai.CameraBoardSocket.CAM_A, K_CALIB, *CALIB_SIZE)
    handler.setDistortionCoefficients(dai.CameraBoardSocket.CAM_A, DISTORTION)
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(handler.eepromToJson()))
    return path


class Source(dai.node.ThreadedHostNode):
    """Sends `n` colour + depth pairs with shared timestamps, then one colour frame without depth."""

    def __init__(self, n: int = 3, depth_shape=(H, W)) -> None:
        super().__init__()
        self.rgb = self.createOutput()
        self.depth = self.createOutput()
        self.n, self.depth_shape = n, depth_shape

    def run(self) -> None:
        for i in range(self.n):
            if not self.isRunning():
                return
            stamp = datetime.timedelta(seconds=time.monotonic())
            bgr = np.zeros((H, W, 3), np.uint8)
            bgr[...] = (30, 60, 200)  # BGR of RGB (200, 60, 30)
            colour = dai.ImgFrame()
            colour.setCvFrame(bgr, dai.ImgFrame.Type.BGR888i)
            depth = dai.ImgFrame()
            depth.setFrame(np.full(self.depth_shape, 700 + i, np.uint16))
            depth.setType(dai.ImgFrame.Type.RAW16)
            depth.setWidth(self.depth_shape[1])
            depth.setHeight(self.depth_shape[0])
            for frame in (colour, depth):
                frame.setTimestamp(stamp)
                frame.setSequenceNum(i)
            self.rgb.send(colour)
            self.depth.send(depth)
            time.sleep(0.03)


def host_camera(tmp_path, **source_args):
    pipeline = dai.Pipeline(False)
    source = pipeline.create(Source, **source_args)
    sync = pipeline.create(dai.node.Sync)
    sync.setRunOnHost(True)
    sync.setSyncThreshold(datetime.timedelta(milliseconds=10))
    source.rgb.link(sync.inputs["rgb"])
    source.depth.link(sync.inputs["depth"])
    queue = sync.out.createOutputQueue(maxSize=4, blocking=False)
    pipeline.start()
    pose = np.eye(4)
    pose[:3, 3] = [0.4, 0.0, 0.8]
    return OakCamera.from_queue(
        queue, str(calibration_json(tmp_path)), pose, pipeline=pipeline
    ), pose


def test_synced_host_frames_become_a_frame_with_calibrated_intrinsics(tmp_path):
    camera, pose = host_camera(tmp_path)
    try:
        frame = camera.capture(timeout=5.0)
    finally:
        camera.close()
    assert frame.rgb.shape == (H, W, 3) and frame.depth_raw.shape == (H, W)
    assert_allclose(frame.rgb[0, 0], [200, 60, 30])  # BGR from the device becomes RGB
    assert 700 <= int(frame.depth_raw[10, 10]) < 703
    assert_allclose(frame.camera.depth_scale, 0.001)
    scale = W / CALIB_SIZE[0]  # 1920x1080 -> 96x54 keeps the aspect ratio
    assert_allclose(frame.camera.K[0, 0], 1500.0 * scale, rtol=1e-4)
    assert_allclose(frame.camera.K[1, 1], 1500.0 * scale, rtol=1e-4)
    assert_allclose(frame.camera.K[:2, 2], [(W - 1) / 2, (H - 1) / 2], atol=0.6)
    assert_allclose(frame.camera.distortion, DISTORTION, atol=1e-6)
    assert_allclose(frame.camera.T_world_camera, pose)


def test_depth_not_aligned_to_colour_is_refused(tmp_path):
    camera, _ = host_camera(tmp_path, depth_shape=(H // 2, W // 2))
    try:
        with pytest.raises(CameraError, match="not aligned"):
            camera.capture(timeout=5.0)
    finally:
        camera.close()


def test_no_frame_within_the_timeout_is_a_camera_error(tmp_path):
    camera, _ = host_camera(tmp_path, n=0)
    try:
        with pytest.raises(CameraError, match="no synced frame"):
            camera.capture(timeout=0.3)
    finally:
        camera.close()


def test_calibration_loads_from_parsed_json_as_well_as_a_path(tmp_path):
    data = json.loads(calibration_json(tmp_path).read_text())
    handler = load_calibration(data)
    assert_allclose(
        handler.getCameraIntrinsics(dai.CameraBoardSocket.CAM_A, *CALIB_SIZE), K_CALIB, atol=1e-6
    )


def test_a_group_without_depth_is_refused():
    group = dai.MessageGroup()
    colour = dai.ImgFrame()
    colour.setCvFrame(np.zeros((H, W, 3), np.uint8), dai.ImgFrame.Type.BGR888i)
    group["rgb"] = colour
    with pytest.raises(CameraError, match="rgb and depth"):
        frame_from_group(group, dai.CalibrationHandler(), dai.CameraBoardSocket.CAM_A, np.eye(4))
