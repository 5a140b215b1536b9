"""Input checks shared by every grid method: each raises a GridError subclass that says what is wrong."""

from __future__ import annotations

import numpy as np

from pickgrid.geometry import CameraModel
from pickgrid.grid.errors import DepthError, GridError, ImageError, ObjectSizeError, SeedError

DUPLICATE_PX = 3.0  # pixels: two seeds closer than this are the same click


def check_images(rgb: object, depth_m: object) -> tuple[np.ndarray, np.ndarray]:
    """rgb (H, W, 3) uint8 and depth_m (H, W) float metres (NaN or <= 0 = no depth), same H and W."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ImageError(
            f"rgb: expected an (H, W, 3) uint8 image, got shape {rgb.shape} dtype {rgb.dtype}"
        )
    depth = np.asarray(depth_m, dtype=float)
    if depth.shape != rgb.shape[:2]:
        raise DepthError(
            f"depth: expected shape {rgb.shape[:2]} to match the colour image, got {depth.shape}"
        )
    bad = depth <= 0
    if bad.any():
        depth = np.where(bad, np.nan, depth)
    return rgb, depth


def check_camera(camera: object) -> CameraModel:
    if not isinstance(camera, CameraModel):
        raise GridError(f"camera: expected a CameraModel, got {type(camera).__name__}")
    return camera


def check_seeds(seeds: object, shape: tuple[int, int]) -> np.ndarray:
    """Seeds (N >= 2, 3) finite [u, v, yaw] inside an image of `shape` (H, W), no two at one pixel.

    Also accepts the contract's list of {"u", "v", "yaw"?} objects and (N, 2) pixels (yaw 0).
    """
    if isinstance(seeds, list | tuple) and seeds and all(isinstance(s, dict) for s in seeds):
        seeds = [_seed_row(k, s) for k, s in enumerate(seeds)]
    try:
        arr = np.asarray(seeds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SeedError(
            f"seeds: expected numbers [u, v, yaw], got {type(seeds).__name__} ({exc})"
        ) from exc
    if arr.ndim == 2 and arr.shape[1] == 2:
        arr = np.column_stack([arr, np.zeros(len(arr))])
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise SeedError(f"seeds: expected (N, 3) [u, v, yaw], got shape {arr.shape}")
    if len(arr) < 2:
        raise SeedError(
            f"seeds: at least 2 are needed (the first two in one row or column), got {len(arr)}"
        )
    if not np.all(np.isfinite(arr)):
        raise SeedError("seeds: contain NaN or infinity")
    H, W = shape
    off = np.nonzero(
        (arr[:, 0] < -0.5) | (arr[:, 0] > W - 0.5) | (arr[:, 1] < -0.5) | (arr[:, 1] > H - 0.5)
    )[0]
    if off.size:
        k = int(off[0])
        raise SeedError(
            f"seeds: seed {k} at (u={arr[k, 0]:.1f}, v={arr[k, 1]:.1f}) is off the {W}x{H} image"
        )
    gaps = np.linalg.norm(arr[:, None, :2] - arr[None, :, :2], axis=2) + np.eye(len(arr)) * 1e9
    a, b = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    if gaps[a, b] < DUPLICATE_PX:
        raise SeedError(
            f"seeds: seeds {min(a, b)} and {max(a, b)} are {gaps[a, b]:.1f} px apart (duplicates); click each product once"
        )
    return arr


def _seed_row(k: int, seed: dict) -> list[float]:
    missing = [key for key in ("u", "v") if key not in seed]
    if missing:
        raise SeedError(f"seeds: seed {k} is missing {missing}")
    return [seed["u"], seed["v"], seed.get("yaw", 0.0)]


def check_object_size(object_size: object) -> tuple[float, float, float] | None:
    """None, or (width, length, height) metres, each finite and positive."""
    if object_size is None:
        return None
    if isinstance(object_size, dict):
        try:
            object_size = (object_size["width"], object_size["length"], object_size["height"])
        except KeyError as exc:
            raise ObjectSizeError(
                f"object: expected width, length and height, missing {exc}"
            ) from exc
    try:
        size = np.asarray(object_size, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ObjectSizeError(
            f"object: expected three numbers (width, length, height), got {object_size!r}"
        ) from exc
    if size.shape != (3,):
        raise ObjectSizeError(
            f"object: expected three numbers (width, length, height), got {size.size}"
        )
    if not np.all(np.isfinite(size)) or np.any(size <= 0):
        names = ("width", "length", "height")
        bad = [
            f"{n}={v}" for n, v in zip(names, size, strict=True) if not (np.isfinite(v) and v > 0)
        ]
        raise ObjectSizeError(f"object: sizes must be positive metres, got {', '.join(bad)}")
    return (float(size[0]), float(size[1]), float(size[2]))
