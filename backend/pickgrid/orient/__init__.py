"""Auto-orientation: the object scan, in-hand registration, the ring view, the place yaw.

Pure functions on numpy arrays (OpenCV SIFT, Open3D for the fused cloud); nothing here imports the
web, the database or the worker. The public API::

    model = build_object_model(views, camera, product_size, progress=None)  # -> ObjectModel
    model.summary(), model.to_bytes(), ObjectModel.from_bytes(blob)
    res = estimate_orientation(model, rgb, depth_m, camera, T_world_gripper, method="ours")
    res.to_dict()  # {"object_yaw": psi | None, "confidence", "inliers", "symmetric", "alternatives", ...}
    ring = render_ring(model); ring_angle_at(ring or model, x, y); ring_point_at(ring, angle)
    compose_place_yaw(requested_rotation, object_yaw, place_direction=0.0)

The contract: the held object satisfies p_gripper = Rz(psi) p_canonical + t, the canonical frame being
the gripper frame of the object scan.

Errors (all ValueError, the API maps them to 422)::

    OrientError (ValueError)
     +-- ViewsError          no views, mismatched counts, wrong image shapes, non-rigid poses
     +-- SegmentationError   no held product found in a view
     +-- ModelError          no keypoints to build a model from, bytes that are not a model
     +-- RingError           a click outside the ring
"""

from pickgrid.orient.compose import compose_place_yaw
from pickgrid.orient.errors import ModelError, OrientError, RingError, SegmentationError, ViewsError
from pickgrid.orient.model import ObjectModel, build_object_model, pair_views
from pickgrid.orient.register import OrientationResult, estimate_orientation
from pickgrid.orient.ring import RingView, render_ring, ring_angle_at, ring_point_at
from pickgrid.orient.segment import Segmentation, segment_held_product

__all__ = [
    "ModelError",
    "ObjectModel",
    "OrientError",
    "OrientationResult",
    "RingError",
    "RingView",
    "Segmentation",
    "SegmentationError",
    "ViewsError",
    "build_object_model",
    "compose_place_yaw",
    "estimate_orientation",
    "pair_views",
    "render_ring",
    "ring_angle_at",
    "ring_point_at",
    "segment_held_product",
]
