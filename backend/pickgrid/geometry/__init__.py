"""Camera model, rigid transforms and plane fits shared by every capability.

Pure functions on numpy arrays; nothing here imports the web, the database or the worker.

Errors::

    GeometryError (ValueError)   an array of the wrong shape, a non-rigid pose, a singular K
"""

from pickgrid.geometry.camera import CameraModel
from pickgrid.geometry.errors import GeometryError
from pickgrid.geometry.transforms import (
    invert_rigid,
    is_rigid,
    make_rigid,
    rot_z,
    transform_points,
    wrap_angle,
    yaw_of,
)

__all__ = [
    "CameraModel",
    "GeometryError",
    "invert_rigid",
    "is_rigid",
    "make_rigid",
    "rot_z",
    "transform_points",
    "wrap_angle",
    "yaw_of",
]
