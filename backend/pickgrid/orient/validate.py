"""Input checks shared by the orient modules; each raises a ViewsError that says what arrived."""

from __future__ import annotations

from typing import Any

import numpy as np

from pickgrid.geometry import GeometryError
from pickgrid.geometry.transforms import as_pose
from pickgrid.orient.errors import OrientError, ViewsError


def check_rgb(rgb: object, name: str = "rgb") -> np.ndarray:
    """(H, W, 3) uint8."""
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise ViewsError(
            f"{name}: expected an (H, W, 3) uint8 image, got shape {arr.shape} {arr.dtype}"
        )
    return arr


def check_depth(depth_m: object, name: str = "depth_m") -> np.ndarray:
    """(H, W) float metres; NaN, 0 and negative values all mean no depth (returned as NaN)."""
    arr = np.asarray(depth_m)
    if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.floating):
        raise ViewsError(
            f"{name}: expected an (H, W) float image in metres, got shape {arr.shape} {arr.dtype}"
        )
    depth = arr.astype(float)  # a copy: zeros and negatives (no depth) become NaN
    with np.errstate(invalid="ignore"):
        depth[~(depth > 0)] = np.nan
    return depth


def check_pose(T: object, name: str = "T_world_gripper") -> np.ndarray:
    try:
        return as_pose(T, name)
    except GeometryError as exc:
        raise ViewsError(str(exc)) from exc


def check_size(size: Any) -> tuple[float, float, float]:
    try:
        w, length, h = (float(s) for s in size)
    except (TypeError, ValueError) as exc:
        raise OrientError(
            f"product_size: expected (width, length, height) metres, got {size!r}"
        ) from exc
    if not all(np.isfinite([w, length, h])) or min(w, length, h) <= 0:
        raise OrientError(f"product_size: expected positive metres, got {(w, length, h)}")
    return w, length, h


def check_view(rgb: object, depth_m: object, T_world_gripper: object, index: int | None = None):
    """One view (rgb, depth_m, T_world_gripper) checked for shapes, matching sizes and a rigid pose."""
    tag = "" if index is None else f"view {index}: "
    rgb_arr = check_rgb(rgb, f"{tag}rgb")
    depth = check_depth(depth_m, f"{tag}depth_m")
    if depth.shape != rgb_arr.shape[:2]:
        raise ViewsError(f"{tag}depth {depth.shape} and rgb {rgb_arr.shape[:2]} differ in size")
    return rgb_arr, depth, check_pose(T_world_gripper, f"{tag}T_world_gripper")
