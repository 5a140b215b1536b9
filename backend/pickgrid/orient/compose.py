"""The place yaw (thesis eq. 4.10): the requested face composed with the in-hand correction.

Frames and angles (radians):

- canonical frame: the gripper frame of the object scan. `requested_rotation` phi is the canonical
  azimuth (about the gripper z axis, from the canonical x axis) of the product face that must point at
  the place direction: the angle `ring_angle_at` returns for the labeller's click on the ring.
- `object_yaw` psi from the in-hand scan: p_gripper = Rz(psi) p_canonical + t, so the face direction
  (cos phi, sin phi, 0) in the canonical frame is (cos(phi + psi), sin(phi + psi), 0) in the gripper.
- place yaw g: the commanded gripper pose at the place is R_world_gripper = Rz(g) diag(1, -1, -1), the
  tool pointing straight down (the xArm's roll = pi, pitch = 0, yaw = g). Its x axis points along the
  world azimuth g and, because z points down, a gripper-frame azimuth a points along the world azimuth
  g - a.
- `place_direction` D: the world azimuth (about world z, from world x) the requested face must point
  at, e.g. the place label's yaw.

The face then points along g - (phi + psi) in the world; setting that to D gives
``g = D + phi + psi``, wrapped to (-pi, pi].
"""

from __future__ import annotations

import math

from pickgrid.geometry import wrap_angle
from pickgrid.orient.errors import OrientError


def compose_place_yaw(
    requested_rotation: float, object_yaw: float, place_direction: float = 0.0
) -> float:
    """Gripper yaw (radians, (-pi, pi]) to command at the place so the requested face points along `place_direction`.

    requested_rotation : canonical azimuth of the face (radians). object_yaw : in-hand yaw psi (radians).
    place_direction : world azimuth the face must point at (radians).
    """
    values = {
        "requested_rotation": requested_rotation,
        "object_yaw": object_yaw,
        "place_direction": place_direction,
    }
    for name, value in values.items():
        if value is None or not isinstance(value, int | float) or not math.isfinite(value):
            raise OrientError(f"{name}: expected a finite angle in radians, got {value!r}")
    return float(wrap_angle(place_direction + requested_rotation + object_yaw))
