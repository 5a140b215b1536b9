"""The worker's entry point: build the arm and cameras, handle signals, run the job loop.

`pickgrid worker --server URL --token T --robot sim|xarm --camera sim|realsense|oak` calls
`run_worker`. Logging is configured by the command line, never here.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import socket
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np

from pickgrid.sim.cell import SimCell, cell_spec
from pickgrid.worker.client import JobClient
from pickgrid.worker.loop import LEASE_SECONDS, POLL_INTERVAL, Worker, WorkerConfig
from pickgrid.worker.robot import Robot

logger = logging.getLogger(__name__)

ROBOTS = ("sim", "xarm")
CAMERAS = ("sim", "realsense", "oak")


def run_worker(
    server: str,
    token: str,
    robot: str,
    camera: str,
    stop_event: threading.Event | None = None,
    **options: Any,
) -> int:
    """Run the worker until `stop_event` is set (or SIGTERM/SIGINT); returns the jobs reported.

    options : worker_name (str), poll_interval (s), lease_seconds (s), heartbeat_interval (s),
        once (bool: one job or one empty poll), cell (a cell name or a SimCell), arm_ip (xArm),
        camera_pose / scan_pose (4x4 lists, real cameras), camera_serial, camera_recording (a RealSense
        .db3 played instead of the device), place_position ([x, y, z] m), place_yaw (rad),
        demo_scans (int or None: tray scans the simulated cell uploads; 0 = none), cell_report (path),
        sim_seconds_per_metre (pace of the simulated arm; 0 = instant moves),
        upload_scans (real cameras: upload a scan at start and after each job; default True),
        product_id (the product those scans show),
        feed_interval (s; sim demo: look at the queue this often and add a tray while it is short;
        None = off), queue_low (feed while fewer scans than this wait untaken),
        operator_token (sim demo: a labeller or admin token for the product's requested rotation),
        transport (an httpx transport, for tests).
    """
    if robot not in ROBOTS:
        raise ValueError(f"robot: expected one of {ROBOTS}, got {robot!r}")
    if camera not in CAMERAS:
        raise ValueError(f"camera: expected one of {CAMERAS}, got {camera!r}")
    stop_event = stop_event or threading.Event()
    config = WorkerConfig(
        worker_name=options.get("worker_name") or f"{socket.gethostname()}-{robot}",
        poll_interval=float(options.get("poll_interval", POLL_INTERVAL)),
        lease_seconds=float(options.get("lease_seconds", LEASE_SECONDS)),
        heartbeat_interval=options.get("heartbeat_interval"),
        once=bool(options.get("once", False)),
    )
    cell = _cell(robot, camera, options)
    transport = options.get("transport")
    client = JobClient(server, token, transport=transport)
    operator_token = options.get("operator_token")
    operator = JobClient(server, operator_token, transport=transport) if operator_token else None
    hardware = build_robot(robot, camera, cell, options)
    feeder: Any = None
    try:
        with _signals_set(stop_event):
            feeder = _demo(
                client, cell, robot, camera, {**options, "operator": operator, "stop": stop_event}
            )
            if feeder is not None and options.get("feed_interval"):
                feeder.start_feeding(float(options["feed_interval"]), stop_event)
            feeder = feeder or _uploader(client, hardware, camera, options)
            worker = Worker(
                client,
                hardware,
                config,
                stop_event,
                on_job_done=feeder.after_job if feeder else None,
                on_job_start=getattr(feeder, "before_job", None),
            )
            return worker.run()
    finally:
        stop_event.set()
        if hasattr(feeder, "stop_feeding"):
            feeder.stop_feeding()
        hardware.close()
        client.close()
        if operator is not None:
            operator.close()


def build_robot(robot: str, camera: str, cell: SimCell | None, options: dict[str, Any]) -> Robot:
    """The arm and cameras named by `robot` and `camera` (sim ones share `cell`)."""
    arm = _arm(robot, cell, options)
    try:
        if camera == "sim":
            assert cell is not None
            return sim_robot(cell, arm, cell.spec.name)
        cam = _real_camera(camera, options)
    except BaseException:
        arm.close()
        raise
    scan_pose = options.get("scan_pose")
    place_point: Any = options.get("place_position")
    if place_point is None and cell is not None:
        place_point = cell.place_pose()[0]
    return Robot(
        arm,
        cam,
        cam,
        None if scan_pose is None else np.asarray(scan_pose, float),
        None if place_point is None else np.asarray(place_point, float),
        float(options.get("place_yaw", 0.0)),
        options.get("cell_name"),
    )


def sim_robot(cell: SimCell, arm: Any, cell_name: str | None = None) -> Robot:
    """A robot in the simulated cell: `arm` with the cell's tray and in-hand cameras and its poses."""
    from pickgrid.worker.camera.sim import SimInhandCamera, SimTrayCamera

    place, place_yaw = cell.place_pose()
    return Robot(
        arm,
        SimTrayCamera(cell),
        SimInhandCamera(cell, arm.pose),
        cell.scan_pose(0.0),
        place,
        place_yaw,
        cell_name,
    )


def _cell(robot: str, camera: str, options: dict[str, Any]) -> SimCell | None:
    cell = options.get("cell")
    if isinstance(cell, SimCell):
        return cell
    if robot == "sim" or camera == "sim":
        return SimCell(cell_spec(cell))
    return None


def _arm(robot: str, cell: SimCell | None, options: dict[str, Any]) -> Any:
    if robot == "sim":
        from pickgrid.worker.arm.sim import SimArm

        assert cell is not None
        return SimArm(cell, seconds_per_metre=float(options.get("sim_seconds_per_metre", 0.0)))
    from pickgrid.worker.arm.xarm import XArm

    arm_ip = options.get("arm_ip")
    if not arm_ip:
        raise ValueError("robot 'xarm' needs the arm_ip option (the controller's address)")
    return XArm(str(arm_ip))


def _real_camera(camera: str, options: dict[str, Any]) -> Any:
    pose = np.asarray(options.get("camera_pose", np.eye(4)), float)
    if "camera_pose" not in options:
        logger.warning(
            "no camera_pose given: scans will be in the camera frame, not the robot base frame"
        )
    if camera == "realsense":
        from pickgrid.worker.camera.realsense import RealSenseCamera

        return RealSenseCamera(
            T_world_camera=pose,
            serial=options.get("camera_serial"),
            recording=options.get("camera_recording"),
        )
    from pickgrid.worker.camera.oak import OakCamera

    return OakCamera(T_world_camera=pose, device_id=options.get("camera_serial"))


def _demo(
    client: JobClient, cell: SimCell | None, robot: str, camera: str, options: dict[str, Any]
) -> Any:
    if cell is None or robot != "sim" or camera != "sim":
        return None
    scans = options.get("demo_scans")
    if scans == 0 and not options.get("cell_report"):
        return None
    from pickgrid.worker.demo import QUEUE_LOW, Demo

    demo = Demo(
        client,
        cell,
        scans=scans,
        report_path=options.get("cell_report"),
        operator=options.get("operator"),
        queue_low=int(options.get("queue_low") or QUEUE_LOW),
        stop_event=options.get("stop"),
    )
    demo.start()
    return demo


def _uploader(client: JobClient, hardware: Robot, camera: str, options: dict[str, Any]) -> Any:
    """A real camera's scans go to the server at start and after each job (upload_scans=False: not)."""
    if camera == "sim" or not options.get("upload_scans", True):
        return None
    from pickgrid.worker.scans import ScanUploader

    uploader = ScanUploader(client, hardware.camera, options.get("cell"), options.get("product_id"))
    uploader.upload()
    return uploader


@contextlib.contextmanager
def _signals_set(stop_event: threading.Event) -> Iterator[None]:
    """SIGTERM and SIGINT set `stop_event` (only possible from the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        logger.info(
            "signal %s: finishing the current pick, then stopping", signal.Signals(signum).name
        )
        stop_event.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
