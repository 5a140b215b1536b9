"""Segmenting the product held in the gripper from one RGB-D view (thesis section 4.2.2).

The thesis rule: with T_camera_gripper = inv(T_world_camera) T_world_gripper and d_gripper the norm of
its translation, keep pixels whose range lies within alpha * max(w, l) of d_gripper (alpha = 1.3), then
cut away every row above the gripper tip's image row (the gripper) and below the row of the product's
bottom (the tip moved by the product height along the gripper z axis), which removes the next product
on the conveyor. `method="ours"` keeps the same depth band but replaces the two horizontal cuts by a
cut in the gripper frame (0 <= z <= h + margin, radius <= alpha * half the footprint diagonal), which
also holds when the product or the camera is tilted.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from pickgrid.geometry import CameraModel, invert_rigid, transform_points
from pickgrid.orient.errors import SegmentationError
from pickgrid.orient.validate import check_depth, check_pose, check_size

logger = logging.getLogger(__name__)

ALPHA = 1.3  # depth band half-width in units of max(w, l), thesis eq. 4.8
MIN_PIXELS = 150  # fewer product pixels than this is no product
Z_MARGIN = 0.012  # metres below the stated height still kept by method "ours" (tilt, grasp slip)
TOP_MARGIN = 0.003  # metres above the tip still kept by method "ours" (the cup's lip)


@dataclass(frozen=True)
class Segmentation:
    """The held product's pixels in one view.

    mask : (H, W) bool. box : (x0, y0, x1, y1) pixel bounds of the mask, x1/y1 exclusive.
    tip_row, bottom_row : image rows of the gripper tip and the product's bottom (thesis cuts).
    """

    mask: np.ndarray
    box: tuple[int, int, int, int]
    tip_row: float
    bottom_row: float


@lru_cache(maxsize=8)
def _ray_norms(K_bytes: bytes, dist_bytes: bytes, shape: tuple[int, int]) -> np.ndarray:
    """|(x/z, y/z, 1)| per pixel (H, W): range = z-depth * norm."""
    camera = CameraModel(
        K=np.frombuffer(K_bytes).reshape(3, 3), distortion=np.frombuffer(dist_bytes)
    )
    h, w = shape
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    xy = camera.normalized(np.column_stack([u.ravel(), v.ravel()]))
    return np.sqrt(1.0 + (xy**2).sum(axis=1)).reshape(h, w)


def segment_held_product(
    depth_m: np.ndarray,
    camera: CameraModel,
    T_world_gripper: np.ndarray,
    product_size: tuple[float, float, float],
    method: str = "thesis",
    alpha: float = ALPHA,
) -> Segmentation:
    """Mask of the held product in `depth_m` (H, W) float metres, NaN = no depth.

    product_size : (w, l, h) metres. T_world_gripper : (4, 4). Raises SegmentationError when empty.
    """
    depth_m = check_depth(depth_m)
    T_world_gripper = check_pose(T_world_gripper, "T_world_gripper")
    w, length, h = check_size(product_size)
    T_camera_gripper = camera.T_camera_world @ T_world_gripper
    d_gripper = float(np.linalg.norm(T_camera_gripper[:3, 3]))
    norms = _ray_norms(camera.K.tobytes(), camera.distortion.tobytes(), depth_m.shape)
    with np.errstate(invalid="ignore"):
        band = np.abs(depth_m * norms - d_gripper) <= alpha * max(w, length)
    tip_row, bottom_row = _cut_rows(camera, T_camera_gripper, h)
    if method == "thesis":
        rows = np.arange(depth_m.shape[0])[:, None]
        mask = band & (rows >= tip_row) & (rows <= bottom_row)
    elif method == "ours":
        mask = _gripper_box(band, depth_m, camera, T_camera_gripper, (w, length, h), alpha)
    else:
        raise SegmentationError(f"method: expected 'thesis' or 'ours', got {method!r}")
    mask = cv2.morphologyEx(
        mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)
    ).astype(bool)
    return Segmentation(mask, _bounding_box(mask, d_gripper), tip_row, bottom_row)


def _cut_rows(
    camera: CameraModel, T_camera_gripper: np.ndarray, height: float
) -> tuple[float, float]:
    """Image rows of the gripper tip and of the tip moved `height` metres along the gripper z axis."""
    tip = T_camera_gripper[:3, 3]
    bottom = tip + height * T_camera_gripper[:3, 2]
    uv = camera.project(np.stack([tip, bottom]))
    if not np.all(np.isfinite(uv)):
        raise SegmentationError("the gripper tip or the product's bottom is behind the camera")
    top_row, bottom_row = sorted((float(uv[0, 1]), float(uv[1, 1])))
    return top_row, bottom_row


def _gripper_box(band, depth_m, camera, T_camera_gripper, size, alpha) -> np.ndarray:
    """Band pixels whose 3D point lies in the product's box below the gripper (gripper frame)."""
    w, length, h = size
    points_camera, uv = camera.depth_to_points(depth_m, band)
    p = transform_points(invert_rigid(T_camera_gripper), points_camera)
    radius = alpha * 0.5 * float(np.hypot(w, length))
    keep = (
        (p[:, 2] >= -TOP_MARGIN)
        & (p[:, 2] <= h + Z_MARGIN)
        & (np.hypot(p[:, 0], p[:, 1]) <= radius)
    )
    mask = np.zeros(depth_m.shape, bool)
    idx = uv[keep].astype(int)
    mask[idx[:, 1], idx[:, 0]] = True
    return mask


def _bounding_box(mask: np.ndarray, d_gripper: float) -> tuple[int, int, int, int]:
    count = int(mask.sum())
    if count < MIN_PIXELS:
        raise SegmentationError(
            f"no held product found: {count} pixels within the depth band around the gripper "
            f"({d_gripper:.3f} m from the camera), expected at least {MIN_PIXELS}"
        )
    rows, cols = np.nonzero(mask)
    return int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1
