"""One pick-and-place: approach, suction, lift, (orient), place, release, report.

The pick point arrives in the robot base frame (the server lifts the label's pixel through the
scan's depth to the product's top face). The gripper comes straight down on it with its wrist at the
label's yaw, so the product's x axis and the gripper's roughly agree. When the product has an object
model and a requested rotation, the held product is shown to the in-hand camera at the scan pose, the
server measures psi (``p_gripper = Rz(psi) p_canonical``) and the place yaw is composed from it.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from pickgrid import contract
from pickgrid.geometry import wrap_angle
from pickgrid.worker.arm.poses import pose_down
from pickgrid.worker.client import JobClient
from pickgrid.worker.errors import CameraError, JobError, ServerError
from pickgrid.worker.jobs import Job, Place
from pickgrid.worker.robot import Robot

logger = logging.getLogger(__name__)

APPROACH_HEIGHT = 0.10  # metres above the pick and place points where straight-down moves start
DESCEND_SPEED = 0.05  # m/s for the last approach and the lift
PLACE_CLEARANCE = 0.005  # metres between the held product's bottom and the belt at release
DEFAULT_PRODUCT_HEIGHT = 0.10  # metres, when the job names no product
MIN_CONFIDENCE = 0.5  # orientation answers below this are not trusted...
# ...except a half-turn-symmetric answer: the server caps its confidence because it cannot tell the
# two halves apart, but both show the same print, so placing by either satisfies the requested face.
ACCEPT_HALF_TURN = True


def compose_yaw(object_yaw: float, requested_rotation: float, place_yaw: float) -> float:
    """The wrist yaw at release that points the requested face along `place_yaw` (radians).

    `pickgrid.orient.compose_place_yaw` (thesis eq. 4.10): g = place_yaw + requested_rotation + psi
    for a top-down gripper; the same formula stands in when the orient module cannot be imported.
    """
    try:
        from pickgrid.orient import compose_place_yaw
    except ImportError:
        return float(wrap_angle(place_yaw + requested_rotation + object_yaw))
    return compose_place_yaw(
        requested_rotation=requested_rotation, object_yaw=object_yaw, place_direction=place_yaw
    )


class PickRunner:
    """Carries out picks with `robot`, asking `client` for orientation; ArmError propagates."""

    def __init__(self, robot: Robot, client: JobClient) -> None:
        self.robot = robot
        self.client = client
        self.holding = False  # a product is in the gripper (sealed, not yet released)

    def run(self, job: Job, pick: contract.JobTarget, place: Place) -> dict[str, Any]:
        """Pick `pick` and put it at `place`; returns the contract's result item (with extras)."""
        started = time.monotonic()
        log = {"job_id": job.id, "label_id": pick.label_id}
        product = job.product
        position = _point(pick.position, "pick position")
        yaw = _angle(pick.yaw, "pick yaw")
        place_point = _point(place.position, "place position")
        place_yaw = _angle(place.yaw, "place yaw")
        height = float((product.height if product else None) or DEFAULT_PRODUCT_HEIGHT)
        result: dict[str, Any] = {
            "label_id": pick.label_id,
            "success": False,
            "measured_yaw": None,
            "place_yaw": None,
            "error": None,
            "attempted": True,
        }
        if not self._grasp(position, yaw, log):
            result["error"] = "no seal at the pick point"
            result["duration_s"] = round(time.monotonic() - started, 3)
            logger.info("pick missed", extra={**log, "step": "grasp"})
            return result
        orientation = self._orient(product, log)
        result.update(orientation)
        if orientation.get("measured_yaw") is not None and product is not None:
            place_yaw = compose_yaw(
                orientation["measured_yaw"], float(product.requested_rotation or 0.0), place_yaw
            )
        self._place(place_point, place_yaw, height, log)
        result.update(
            success=True, place_yaw=place_yaw, duration_s=round(time.monotonic() - started, 3)
        )
        logger.info("pick placed", extra={**log, "step": "placed", "place_yaw": place_yaw})
        return result

    # -- steps -----------------------------------------------------------------------------------

    def _grasp(self, position: np.ndarray, yaw: float, log: dict[str, Any]) -> bool:
        arm = self.robot.arm
        above = position + [0.0, 0.0, APPROACH_HEIGHT]
        logger.info(
            "approach", extra={**log, "step": "approach", "position": position.round(4).tolist()}
        )
        arm.move_to(pose_down(above, yaw))
        arm.move_to(pose_down(position, yaw), speed=DESCEND_SPEED)
        sealed = arm.vacuum(True)
        self.holding = sealed
        if not sealed:
            arm.vacuum(False)
        arm.move_to(pose_down(above, yaw), speed=DESCEND_SPEED)
        return sealed

    def put_back(self, pick: contract.JobTarget) -> None:
        """Return the held product to where it was picked (after an arm error); ArmError propagates."""
        position = _point(pick.position, "pick position")
        yaw = _angle(pick.yaw, "pick yaw")
        above = position + [0.0, 0.0, APPROACH_HEIGHT]
        arm = self.robot.arm
        logger.info("put back", extra={"label_id": pick.label_id, "step": "put_back"})
        arm.move_to(pose_down(above, yaw))
        arm.move_to(pose_down(position, yaw), speed=DESCEND_SPEED)
        arm.vacuum(False)
        self.holding = False
        arm.move_to(pose_down(above, yaw), speed=DESCEND_SPEED)

    def _orient(self, product: contract.ProductOut | None, log: dict[str, Any]) -> dict[str, Any]:
        """{"measured_yaw", "orient_confidence", "orient_error"?}; measured_yaw None when unknown."""
        if product is None or not product.has_model or product.requested_rotation is None:
            return {}
        if self.robot.inhand_camera is None or self.robot.scan_pose is None:
            return {"orient_error": "this cell has no in-hand camera or scan pose"}
        arm = self.robot.arm
        arm.move_to(self.robot.scan_pose)
        try:
            frame = self.robot.inhand_camera.capture()
            answer = self.client.orient(
                product.id, frame.rgb, frame.depth_raw, frame.camera, arm.pose()
            )
        except (CameraError, ServerError) as exc:
            logger.warning("orientation failed: %s", exc, extra={**log, "step": "orient"})
            return {"orient_error": str(exc)}
        psi, confidence = answer.object_yaw, float(answer.confidence)
        symmetric = answer.symmetric and ACCEPT_HALF_TURN
        out: dict[str, Any] = {"orient_confidence": confidence}
        if psi is not None and math.isfinite(psi) and (confidence >= MIN_CONFIDENCE or symmetric):
            out["measured_yaw"] = float(wrap_angle(psi))
            if symmetric:
                out["orient_symmetric"] = True  # either half turn shows the same print
        else:
            out["orient_error"] = (
                f"no confident orientation (object_yaw={psi}, confidence={confidence:.2f})"
            )
        logger.info("oriented", extra={**log, "step": "orient", **out})
        return out

    def _place(self, point: np.ndarray, yaw: float, height: float, log: dict[str, Any]) -> None:
        arm = self.robot.arm
        release = point + [0.0, 0.0, height + PLACE_CLEARANCE]
        above = release + [0.0, 0.0, APPROACH_HEIGHT]
        logger.info(
            "place", extra={**log, "step": "place", "position": point.round(4).tolist(), "yaw": yaw}
        )
        arm.move_to(pose_down(above, yaw))
        arm.move_to(pose_down(release, yaw), speed=DESCEND_SPEED)
        arm.vacuum(False)
        self.holding = False
        arm.move_to(pose_down(above, yaw), speed=DESCEND_SPEED)


def _point(value: Any, what: str) -> np.ndarray:
    try:
        point = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        point = np.zeros(0)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise JobError(f"{what}: expected [x, y, z] finite metres, got {value!r}")
    return point


def _angle(value: Any, what: str) -> float:
    if value is None:
        return 0.0
    try:
        angle = float(value)
    except (TypeError, ValueError):
        angle = math.nan
    if not math.isfinite(angle):
        raise JobError(f"{what}: expected finite radians, got {value!r}")
    return angle
