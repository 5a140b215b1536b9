"""The RealSense driver through the real `pyrealsense2`, playing a synthetic recording.

`rs.recorder` over a `software_device` writes a `.db3` with no hardware; the driver opens it with
`config.enable_device_from_file`, so the real pipeline, playback, `rs.align` and intrinsics code run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pickgrid.worker.camera.realsense import RealSenseCamera
from pickgrid.worker.errors import CameraError

pytestmark = pytest.mark.hardware

rs = pytest.importorskip("pyrealsense2")

W, H = 80, 60
DEPTH_UNITS = 0.0005  # metres per unit, deliberately not the usual 0.001
FX_COLOUR = 70.0


def _intrinsics(fx: float, coeffs: list[float]) -> rs.intrinsics:
    i = rs.intrinsics()
    i.width, i.height, i.ppx, i.ppy, i.fx, i.fy = W, H, (W - 1) / 2, (H - 1) / 2, fx, fx
    i.model, i.coeffs = rs.distortion.brown_conrady, coeffs
    return i


def _stream(kind, uid: int, fmt, bpp: int, intrinsics) -> rs.video_stream:
    s = rs.video_stream()
    s.type, s.index, s.uid, s.width, s.height, s.fps, s.bpp, s.fmt = (
        kind,
        0,
        uid,
        W,
        H,
        30,
        bpp,
        fmt,
    )
    s.intrinsics = intrinsics
    return s


def _send(sensor, profile, image: np.ndarray, bpp: int, number: int) -> None:
    frame = rs.software_video_frame()
    frame.pixels = np.ascontiguousarray(image)
    frame.stride, frame.bpp = W * bpp, bpp
    frame.timestamp, frame.frame_number = number * 33.3, number
    frame.domain = rs.timestamp_domain.hardware_clock
    frame.profile = profile.as_video_stream_profile()
    sensor.on_video_frame(frame)


def write_recording(path, depth_raw: np.ndarray, rgb: np.ndarray, frames: int = 3) -> None:
    """A .db3 with `frames` identical colour + depth pairs from a software device."""
    device = rs.software_device()
    depth_sensor, colour_sensor = device.add_sensor("Depth"), device.add_sensor("Color")
    depth_profile = depth_sensor.add_video_stream(
        _stream(rs.stream.depth, 0, rs.format.z16, 2, _intrinsics(FX_COLOUR, [0.0] * 5))
    )
    colour_profile = colour_sensor.add_video_stream(
        _stream(
            rs.stream.color,
            1,
            rs.format.rgb8,
            3,
            _intrinsics(FX_COLOUR, [0.05, -0.01, 0.0, 0.0, 0.0]),
        )
    )
    depth_sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNITS)
    extrinsics = rs.extrinsics()
    extrinsics.rotation, extrinsics.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0.0, 0.0, 0.0]
    depth_profile.register_extrinsics_to(colour_profile, extrinsics)
    device.create_matcher(rs.matchers.default)
    recorder = rs.recorder(str(path), device)
    depth_sensor.open(depth_profile)
    colour_sensor.open(colour_profile)
    depth_sensor.start(lambda f: None)
    colour_sensor.start(lambda f: None)
    for n in range(frames):
        _send(depth_sensor, depth_profile, depth_raw, 2, n)
        _send(colour_sensor, colour_profile, rgb, 3, n)
        time.sleep(0.03)
    for sensor in (depth_sensor, colour_sensor):
        sensor.stop()
        sensor.close()
    del recorder  # the recorder writes the file out when it goes away


ROOT = Path(__file__).resolve().parents[2]


def scene() -> tuple[np.ndarray, np.ndarray]:
    """The recorded frame: depth (H, W) uint16 and colour (H, W, 3) uint8."""
    depth = np.full((H, W), 1600, np.uint16)  # 0.8 m at 0.5 mm per unit
    depth[20:40, 30:50] = 1000  # a 0.5 m box in the middle
    depth[0:5, 0:5] = 0  # no depth
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 0] = 200
    rgb[20:40, 30:50] = (10, 220, 30)
    return depth, rgb


def _write_in_child(path: Path, attempts: int = 3) -> None:
    """`write_recording` of `scene()` in a child process, tried up to `attempts` times: the
    recorder over a software device is test scaffolding, and librealsense crashed natively in it
    once under a loaded CI run, taking the test worker with it; a child's crash is only a retry."""
    code = (
        "import sys; from tests.worker.test_realsense_recording import scene, write_recording; "
        "write_recording(sys.argv[1], *scene())"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "backend")])}
    for _ in range(attempts):
        done = subprocess.run(
            [sys.executable, "-c", code, str(path)], cwd=ROOT, env=env, timeout=60
        )
        if done.returncode == 0 and path.exists():
            return
        path.unlink(missing_ok=True)
    pytest.fail(f"the synthetic recording could not be written in {attempts} attempts")


@pytest.fixture
def recording(tmp_path):
    depth, rgb = scene()
    path = tmp_path / "synthetic.db3"
    _write_in_child(path)
    return path, depth, rgb


def test_recording_plays_through_the_real_pipeline_as_an_aligned_frame(recording):
    path, depth, rgb = recording
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 0.9]
    camera = RealSenseCamera(T_world_camera=pose, recording=str(path))
    try:
        frame = camera.capture(timeout=5.0)
    finally:
        camera.close()
    assert frame.rgb.shape == (H, W, 3) and frame.depth_raw.shape == (H, W)
    assert_allclose(frame.rgb[30, 40], [10, 220, 30])  # colour comes through as RGB
    assert_allclose(frame.rgb[5, 5], [200, 0, 0])
    assert frame.depth_raw[30, 40] == 1000 and frame.depth_raw[50, 10] == 1600
    assert_allclose(frame.camera.depth_scale, DEPTH_UNITS, rtol=1e-6)
    assert_allclose(frame.camera.depth_metres(frame.depth_raw)[30, 40], 0.5, rtol=1e-6)
    assert_allclose(
        frame.camera.K,
        [[FX_COLOUR, 0, (W - 1) / 2], [0, FX_COLOUR, (H - 1) / 2], [0, 0, 1]],
        atol=1e-4,
    )
    assert_allclose(frame.camera.distortion, [0.05, -0.01, 0.0, 0.0, 0.0], atol=1e-6)
    assert_allclose(frame.camera.T_world_camera, pose)


def test_a_missing_recording_is_a_camera_error(tmp_path):
    with pytest.raises(CameraError):
        RealSenseCamera(recording=str(tmp_path / "absent.db3"))


def test_a_worker_with_a_real_camera_uploads_what_it_sees_for_labelling(recording):
    from fakes.job_server import FakeJobServer
    from pickgrid.worker.main import run_worker

    path, depth, _ = recording
    server = FakeJobServer()
    pose = np.eye(4)
    pose[:3, 3] = [0.45, 0.0, 0.75]
    jobs = run_worker(
        "http://server", server.token, "sim", "realsense", transport=server.transport, once=True,
        camera_recording=str(path), camera_pose=pose.tolist(), cell="line-3", product_id=42,
    )  # fmt: skip
    assert jobs == 0
    (scan,) = server.scans
    assert scan["meta"]["cell"] == "line-3" and scan["meta"]["product_id"] == 42
    assert_allclose(scan["meta"]["camera"]["depth_scale"], DEPTH_UNITS, rtol=1e-6)
    assert_allclose(scan["meta"]["camera"]["T_world_camera"], pose)
    assert scan["files"] == ["depth", "rgb"]
