"""SIFT keypoints of the segmented product, lifted to 3D in the gripper frame (thesis section 4.2.3).

`extract_features(..., crop=True)` (ours) runs SIFT on the segmentation's bounding box only and keeps
keypoints whose descriptor window lies inside the mask (so silhouette corners, which do not move with
the product, are dropped); `crop=False` (the thesis) runs SIFT on the whole image with the mask. Ours also stretches the box's
grey levels to the full range first, so that dim light does not push features under SIFT's contrast
threshold.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np

from pickgrid.geometry import CameraModel, invert_rigid, transform_points

logger = logging.getLogger(__name__)

BOX_MARGIN = 8  # pixels added around the mask's bounding box before SIFT
INSIDE_FACTOR = 0.6  # keep a keypoint when its distance to the mask edge >= this * its SIFT size
DEPTH_WINDOW = 2  # pixels: depth at a keypoint = median of the valid depths in a (2k+1)^2 window


def _sift() -> cv2.SIFT:
    """A fresh detector per call (default parameters): OpenCV detectors are not promised thread-safe."""
    return cv2.SIFT_create()  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Features:
    """Keypoints of one view.

    uv : (N, 2) float pixels. points_gripper : (N, 3) float metres, gripper frame.
    descriptors : (N, 128) float32 SIFT.
    """

    uv: np.ndarray
    points_gripper: np.ndarray
    descriptors: np.ndarray

    def __len__(self) -> int:
        return len(self.uv)


def empty_features() -> Features:
    return Features(np.zeros((0, 2)), np.zeros((0, 3)), np.zeros((0, 128), np.float32))


def extract_features(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    mask: np.ndarray,
    box: tuple[int, int, int, int],
    camera: CameraModel,
    T_world_gripper: np.ndarray,
    crop: bool = True,
) -> Features:
    """SIFT keypoints (default parameters) inside `mask` (H, W) bool with valid depth, in the gripper frame."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if crop:
        uv, desc = _sift_in_box(gray, mask, box)
    else:
        kps, desc = _sift().detectAndCompute(gray, mask.astype(np.uint8))
        uv = np.array([k.pt for k in kps], float).reshape(-1, 2)
    if desc is None or len(uv) == 0:
        return empty_features()
    z = _depth_at(depth_m, mask, uv)
    ok = np.isfinite(z)
    if not np.any(ok):
        return empty_features()
    points_camera = camera.deproject(uv[ok], z[ok])
    T_gripper_camera = invert_rigid(T_world_gripper) @ camera.T_world_camera
    return Features(
        uv[ok],
        transform_points(T_gripper_camera, points_camera),
        np.ascontiguousarray(desc[ok], np.float32),
    )


def _sift_in_box(gray: np.ndarray, mask: np.ndarray, box: tuple[int, int, int, int]):
    h, w = gray.shape
    x0, y0 = max(box[0] - BOX_MARGIN, 0), max(box[1] - BOX_MARGIN, 0)
    x1, y1 = min(box[2] + BOX_MARGIN, w), min(box[3] + BOX_MARGIN, h)
    sub_mask = mask[y0:y1, x0:x1].astype(np.uint8)
    kps, desc = _sift().detectAndCompute(_stretch(gray[y0:y1, x0:x1], sub_mask), sub_mask)
    if desc is None or not kps:
        return np.zeros((0, 2)), None
    uv = np.array([k.pt for k in kps], float)
    sizes = np.array([k.size for k in kps], float)
    inside = cv2.distanceTransform(sub_mask, cv2.DIST_L2, 3)
    d = inside[
        np.clip(np.round(uv[:, 1]).astype(int), 0, y1 - y0 - 1),
        np.clip(np.round(uv[:, 0]).astype(int), 0, x1 - x0 - 1),
    ]
    keep = d >= INSIDE_FACTOR * sizes
    return uv[keep] + np.array([x0, y0], float), desc[keep]


def _stretch(gray: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Grey levels stretched so that the masked 1st..99th percentiles span 0..255 (dim light)."""
    values = gray[mask > 0]
    if values.size == 0:
        return np.ascontiguousarray(gray)
    lo, hi = np.percentile(values, [1, 99])
    if hi - lo < 1.0:
        return np.ascontiguousarray(gray)
    return np.clip((gray.astype(np.float32) - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)


def _depth_at(depth_m: np.ndarray, mask: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Median valid masked depth (N,) metres around each pixel; NaN where none."""
    h, w = depth_m.shape
    k = DEPTH_WINDOW
    masked = np.where(mask, depth_m, np.nan)
    padded = np.pad(masked, k, constant_values=np.nan)
    cols = np.round(uv[:, 0]).astype(int)
    rows = np.round(uv[:, 1]).astype(int)
    offsets = np.arange(-k, k + 1)
    win = padded[
        (rows + k)[:, None, None] + offsets[None, :, None],
        (cols + k)[:, None, None] + offsets[None, None, :],
    ]
    win = win.reshape(len(uv), -1)
    out = np.full(len(uv), np.nan)
    has = np.isfinite(win).any(axis=1)
    if np.any(has):
        out[has] = np.nanmedian(win[has], axis=1)
    return out
