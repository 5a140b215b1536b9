"""Helpers both methods share: depth around seeds, seeds on the plane, suggestions from a grid."""

from __future__ import annotations

from typing import Any

import numpy as np

from pickgrid.geometry import CameraModel, wrap_angle
from pickgrid.geometry.plane import Plane
from pickgrid.grid.errors import DepthError
from pickgrid.grid.model import Grid


def typical_depth(depth_m: np.ndarray, camera: CameraModel, uv: np.ndarray, half: int = 6) -> float:
    """Median valid depth (metres) in small windows around pixels `uv` (N, 2); DepthError if none."""
    H, W = depth_m.shape
    vals = []
    for u, v in np.round(uv).astype(int):
        win = depth_m[
            max(v - half, 0) : min(v + half + 1, H), max(u - half, 0) : min(u + half + 1, W)
        ]
        vals.append(win[np.isfinite(win)])
    allv = np.concatenate(vals) if vals else np.zeros(0)
    if allv.size == 0:
        raise DepthError(
            f"depth: no valid depth within {half} px of any of the {len(uv)} seeds; the pick-face plane cannot be fitted"
        )
    return float(np.median(allv))


def pixels_per_metre(camera: CameraModel, depth: float) -> float:
    """Image scale (pixels per metre) of a length at z-depth `depth` metres, seen head-on."""
    return float(0.5 * (camera.K[0, 0] + camera.K[1, 1]) / depth)


def window_pixels(
    uv: np.ndarray, half: float, shape: tuple[int, int], max_points: int
) -> list[np.ndarray]:
    """Per seed, the pixels (M, 2) int of a square window of half-size `half` px, strided to <= max_points."""
    H, W = shape
    h = max(1, int(round(half)))
    stride = max(1, int(np.ceil((2 * h + 1) / np.sqrt(max_points))))
    offs = np.arange(-h, h + 1, stride)
    du, dv = np.meshgrid(offs, offs)
    out = []
    for u, v in np.round(uv).astype(int):
        pu, pv = u + du.ravel(), v + dv.ravel()
        inside = (pu >= 0) & (pu < W) & (pv >= 0) & (pv < H)
        out.append(np.column_stack([pu[inside], pv[inside]]))
    return out


def seeds_on_plane(camera: CameraModel, plane: Plane, uv: np.ndarray) -> np.ndarray:
    """World points (N, 3) where the rays through seed pixels `uv` (N, 2) meet `plane`."""
    origin, dirs = camera.rays_world(uv)
    pts = plane.intersect(origin, dirs)
    if not np.all(np.isfinite(pts)):
        raise DepthError("depth: the fitted plane does not face the camera at every seed")
    return pts


def suggestion_dicts(
    grid: Grid,
    camera: CameraModel,
    shape: tuple[int, int],
    ij: np.ndarray | None = None,
    uv: np.ndarray | None = None,
    extras: dict[str, np.ndarray] | None = None,
) -> list[dict[str, Any]]:
    """Contract suggestions {"u", "v", "yaw", "position", "index"} for cells `ij` (default: all).

    uv : (N, 2) pixels to report instead of the projected cell centres (after snapping); positions
    are then the plane points under those pixels. Cells projecting off the image are left out.
    """
    ij = grid.indices() if ij is None else np.asarray(ij, dtype=int).reshape(-1, 2)
    if len(ij) == 0:
        return []
    if uv is None:
        positions = grid.positions(ij)
        uv = camera.project_world(positions)
    else:
        origin, dirs = camera.rays_world(uv)
        positions = grid.plane.intersect(origin, dirs)
    H, W = shape
    yaw = float(wrap_angle(grid.yaw))
    out = []
    for n, ((u, v), pos, (i, j)) in enumerate(zip(uv, positions, ij, strict=True)):
        if not (
            np.isfinite(u) and np.isfinite(v) and -0.5 <= u <= W - 0.5 and -0.5 <= v <= H - 0.5
        ):
            continue
        if not np.all(np.isfinite(pos)):
            continue
        item: dict[str, Any] = {
            "u": float(u),
            "v": float(v),
            "yaw": yaw,
            "position": [float(x) for x in pos],
            "index": [int(i), int(j)],
        }
        for key, values in (extras or {}).items():
            value = float(values[n])
            item[key] = value if np.isfinite(value) else None
        out.append(item)
    return out
