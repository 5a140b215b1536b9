"""The thesis method (chapter 4.1), implemented as written, as the baseline.

Plane: depth sampled around each seed in a window of min(0.7 w, 0.02) m (at most 2500 points per
seed, uniform stride), PCA over the raw point cloud. Missing depth is a raw 0, which deprojects to the
camera centre: those points go into the PCA as they would in the raw cloud (the thesis reports that
invalid depth spoiled its grids; it is not patched here). Basis: u from the first two seeds, v from the
first later seed whose perpendicular share |u x (c - p)| / |c - p| exceeds EPSILON, made perpendicular
to u. Steps: per axis a 2 mm-binned signal of the seeds' distances from the corner, numpy FFT, the
lowest `find_peaks(distance=3)` peak at or above f_min = 1 / (1.25 max(w, l)); counts from the seeds'
extent; yaw of the first seed.

With only two seeds on an axis (the corners-only protocol) the signal is two spikes, its spectrum
|2 cos(pi f D)| peaks at every f = k / D, and the method takes the first k with D / k <= 1.25 max(w, l):
right for tight packing of up to 5 products, a step too short beyond (and for any gap between
products). With one seed on an axis there is no peak: that axis gets one cell. These are recorded by the
benchmark, not fixed.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.signal import find_peaks

from pickgrid.geometry import CameraModel
from pickgrid.geometry.plane import Plane, fit_plane_pca
from pickgrid.grid.errors import DepthError, SeedError
from pickgrid.grid.model import Grid, GridResult
from pickgrid.grid.scene import (
    pixels_per_metre,
    suggestion_dicts,
    typical_depth,
    window_pixels,
)

logger = logging.getLogger(__name__)

KERNEL_FACTOR = 0.7  # the thesis' epsilon for the sampling window, times the product width
KERNEL_MAX = 0.02  # metres
MAX_POINTS = 2500  # per seed
EPSILON = 0.3  # perpendicular share of |c - p| that marks a seed in another row (the thesis leaves it open)
DX = 0.002  # metres, signal bin
ALPHA = 1.25  # f_min = 1 / (ALPHA * max(w, l))


def thesis_plane(depth_m: np.ndarray, camera: CameraModel, uv: np.ndarray, width: float) -> Plane:
    """PCA plane (facing the camera) of the raw cloud around the seed pixels `uv` (N, 2)."""
    z = typical_depth(depth_m, camera, uv)
    kernel = min(KERNEL_FACTOR * width, KERNEL_MAX)
    half = 0.5 * kernel * pixels_per_metre(camera, z)
    pix = np.concatenate(window_pixels(uv, half, depth_m.shape, MAX_POINTS))
    raw = np.nan_to_num(depth_m[pix[:, 1], pix[:, 0]], nan=0.0)  # missing depth is a raw 0
    pts = camera.deproject_world(pix.astype(float), raw)
    try:
        plane = fit_plane_pca(pts)
    except ValueError as exc:
        raise DepthError(f"depth: the points around the seeds do not span a plane ({exc})") from exc
    return plane.facing(camera.T_world_camera[:3, 3])


def seed_points(
    depth_m: np.ndarray, camera: CameraModel, plane: Plane, uv: np.ndarray
) -> np.ndarray:
    """Seeds deprojected with their own depth (raw 0 when missing), then projected onto the plane."""
    H, W = depth_m.shape
    px = np.clip(np.round(uv).astype(int), 0, [W - 1, H - 1])
    z = np.nan_to_num(depth_m[px[:, 1], px[:, 0]], nan=0.0)
    return plane.project(camera.deproject_world(uv, z))


def thesis_basis(
    points: np.ndarray, normal: np.ndarray, fixed: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """u, v (or None) and the corner p of seed points (N, 3) on the plane, as in section 4.1.3."""
    if fixed is not None:
        u, v = fixed
    else:
        d = points[1] - points[0]
        if np.linalg.norm(d) < 1e-9:
            raise SeedError("seeds: the first two seeds land on the same point of the plane")
        u, v = d / np.linalg.norm(d), None
    p = points[0]
    if v is None:
        for c in points[2:]:
            r = c - p
            if (
                np.linalg.norm(r) > 1e-9
                and np.linalg.norm(np.cross(u, r)) / np.linalg.norm(r) > EPSILON
            ):
                w = r - np.dot(u, r) * u
                v = w / np.linalg.norm(w)
                break
    score = points @ u + (points @ v if v is not None else 0.0)
    p = points[int(np.argmin(score))]
    return u, v, p


def _degenerate(plane: Plane, p: np.ndarray, seeds: np.ndarray, object_size) -> GridResult:
    """The result when the first two seeds deproject to one point (both without depth): no u axis."""
    axes = plane.basis(
        np.array([1.0, 0.0, 0.0]) if abs(plane.normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    )
    grid = Grid(
        p,
        axes,
        np.array([1.0, 1.0]) * max(object_size[:2]),
        (1, 1),
        plane,
        yaw=float(seeds[0, 2]),
        object_size=(float(object_size[0]), float(object_size[1]), float(object_size[2])),
        method="thesis",
    )
    warning = (
        "the first two seeds deproject to one point (no depth at either): u is undefined, no grid"
    )
    return GridResult(
        grid=grid, suggestions=[], axis_support={}, warnings=[warning], method="thesis"
    )


def fft_step(distances: np.ndarray, f_min: float) -> float | None:
    """Step (metres) from unsigned distances (N,) as in section 4.1.4; None when no peak survives."""
    n = int(max(0, round(float(np.max(distances)) / DX) + 2))
    signal = np.zeros(n)
    for d in distances:
        signal[int(round(d / DX))] += 1.0
    spectrum = np.abs(np.fft.fft(signal))
    peaks, _ = find_peaks(spectrum, distance=3)
    freqs = peaks / (DX * n)
    above = peaks[freqs >= f_min]
    if above.size == 0:
        return None
    return float(DX * n / above.min())


def suggest_thesis(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    seeds: np.ndarray,
    object_size: tuple[float, float, float],
    previous: Grid | None = None,
) -> GridResult:
    """The thesis method on checked inputs; `previous` keeps its basis (online update)."""
    w, length, _ = object_size
    uv = seeds[:, :2]
    plane = thesis_plane(depth_m, camera, uv, w)
    pts = seed_points(depth_m, camera, plane, uv)
    fixed = previous.axes if previous is not None else None
    if fixed is None and np.linalg.norm(pts[1] - pts[0]) < 1e-9:
        return _degenerate(plane, pts[0], seeds, object_size)
    u, v, p = thesis_basis(pts, plane.normal, fixed)
    f_min = 1.0 / (ALPHA * max(w, length))
    steps, counts, warnings = [], [], []
    for name, axis in (("u", u), ("v", v)):
        if axis is None:
            steps.append(max(w, length))
            counts.append(1)
            warnings.append(f"axis {name}: no seed off the first row, the grid has one row")
            continue
        d = np.abs((pts - p) @ axis)
        step = fft_step(d, f_min)
        if step is None:
            step = max(float(d.max()), max(w, length))
            warnings.append(f"axis {name}: no spectral peak above f_min, one step spans the seeds")
        steps.append(step)
        counts.append(int(round(float(d.max()) / step)) + 1)
    if v is None:
        v = np.cross(plane.normal, u)
    grid = Grid(
        origin=p,
        axes=np.stack([u, v]),
        steps=np.array(steps),
        counts=(counts[0], counts[1]),
        plane=plane,
        yaw=float(seeds[0, 2]),
        object_size=(float(object_size[0]), float(object_size[1]), float(object_size[2])),
        method="thesis",
    )
    support = {
        name: {
            "distinct": int(len(np.unique(np.round(np.abs((pts - p) @ ax) / s)))),
            "step_from": "seeds",
        }
        for name, ax, s in (("u", u, steps[0]), ("v", v, steps[1]))
    }
    suggestions = suggestion_dicts(grid, camera, depth_m.shape)
    return GridResult(
        grid=grid, suggestions=suggestions, axis_support=support, warnings=warnings, method="thesis"
    )
