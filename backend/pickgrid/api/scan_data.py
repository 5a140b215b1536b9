"""Decoded scan images and camera models, cached (scans never change once uploaded)."""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Protocol

import cv2
import numpy as np

from pickgrid.geometry import CameraModel
from pickgrid.geometry.camera import depth_to_metres
from pickgrid.store.blobs import BlobStore
from pickgrid.store.errors import BlobError

CACHE_SCANS = 16  # decoded scans kept in memory (about 12 MB each at 1280x720)


class ScanBlobs(Protocol):
    """What loading a scan's images reads: a `Scan` row, or `compute.ScanRef` in a worker."""

    @property
    def rgb_blob(self) -> str: ...
    @property
    def depth_blob(self) -> str: ...
    @property
    def camera(self) -> dict[str, Any]: ...


class ScanImages:
    """Loads a scan's colour (H, W, 3) uint8 RGB and depth (H, W) float metres (NaN = none)."""

    def __init__(self, blobs: BlobStore) -> None:
        self._blobs = blobs
        self._rgb = lru_cache(maxsize=CACHE_SCANS)(self._load_rgb)
        self._depth_raw = lru_cache(maxsize=CACHE_SCANS)(self._load_depth_raw)
        self._depth_m = lru_cache(maxsize=CACHE_SCANS)(self._load_depth_m)

    def _decode(self, sha: str, flags: int) -> np.ndarray:
        image = cv2.imdecode(np.frombuffer(self._blobs.read(sha), np.uint8), flags)
        if image is None:
            raise BlobError(f"blob {sha} is not a decodable image")
        return image

    def _load_rgb(self, sha: str) -> np.ndarray:
        image = self._decode(sha, cv2.IMREAD_COLOR)
        rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        rgb.setflags(write=False)
        return rgb

    def _load_depth_raw(self, sha: str) -> np.ndarray:
        depth = self._decode(sha, cv2.IMREAD_UNCHANGED)
        depth.setflags(write=False)
        return depth

    def decodes(self) -> tuple[int, int]:
        """(colour images, depth maps in metres) decoded so far (each cache miss)."""
        return self._rgb.cache_info().misses, self._depth_m.cache_info().misses

    def rgb(self, scan: ScanBlobs) -> np.ndarray:
        return self._rgb(scan.rgb_blob)

    def depth_raw(self, scan: ScanBlobs) -> np.ndarray:
        return self._depth_raw(scan.depth_blob)

    def _load_depth_m(self, sha: str, depth_scale: float) -> np.ndarray:
        depth = depth_to_metres(self._depth_raw(sha), depth_scale)
        depth.setflags(write=False)
        return depth

    def depth_m(self, scan: ScanBlobs) -> np.ndarray:
        """(H, W) float metres, NaN = no depth; converted once per scan (every grid edit reads it)."""
        return self._depth_m(scan.depth_blob, camera_of(scan).depth_scale)


def camera_of(scan: ScanBlobs) -> CameraModel:
    return CameraModel.from_dict(scan.camera)


def colourised_depth(depth_raw: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB false-colour view of raw depth, near = warm; no depth = black."""
    valid = depth_raw > 0
    out = np.zeros((*depth_raw.shape, 3), np.uint8)
    if not np.any(valid):
        return out
    lo, hi = np.percentile(depth_raw[valid], [2, 98])
    scaled = np.clip((depth_raw.astype(float) - lo) / max(hi - lo, 1.0), 0, 1)
    coloured = cv2.applyColorMap((255 * (1 - scaled)).astype(np.uint8), cv2.COLORMAP_TURBO)
    out[valid] = cv2.cvtColor(coloured, cv2.COLOR_BGR2RGB)[valid]
    return out


def lift_pixel(
    camera: CameraModel, depth_m: np.ndarray, u: float, v: float, max_radius: int = 15
) -> list[float] | None:
    """World point [x, y, z] under pixel (u, v): median depth in the smallest window with valid depth."""
    h, w = depth_m.shape
    col, row = int(round(u)), int(round(v))
    for radius in (2, 5, 9, max_radius):
        window = depth_m[
            max(row - radius, 0) : row + radius + 1, max(col - radius, 0) : col + radius + 1
        ]
        valid = window[np.isfinite(window)]
        if valid.size:
            z = float(np.median(valid))
            return camera.deproject_world(np.array([[u, v]]), np.array([z]))[0].tolist()
    return None
