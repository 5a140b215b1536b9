"""The three calls the web layer makes: suggest a grid, render an edited grid, apply a saved one."""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import numpy as np

from pickgrid.geometry import CameraModel
from pickgrid.grid.errors import GridError, SeedError
from pickgrid.grid.evidence import build_evidence
from pickgrid.grid.inputs import check_camera, check_images, check_object_size, check_seeds
from pickgrid.grid.model import Grid, GridResult
from pickgrid.grid.ours import infer_size, ours_plane, snap_cells, suggest_ours
from pickgrid.grid.scene import pixels_per_metre, seeds_on_plane, suggestion_dicts, typical_depth
from pickgrid.grid.thesis import suggest_thesis

logger = logging.getLogger(__name__)

METHODS = ("ours", "thesis")


def suggest_grid(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    seeds: np.ndarray,
    object_size: tuple[float, float, float] | None = None,
    method: str = "ours",
    snap: bool = True,
    previous: Grid | dict[str, Any] | None = None,
    time_budget: float | None = None,
) -> GridResult:
    """Infer the whole array of products from a labeller's clicks on one top-down RGB-D scan.

    rgb : (H, W, 3) uint8.  depth_m : (H, W) float metres, NaN (or <= 0) = no depth.
    seeds : (N >= 2, 3) float [u, v, yaw] pixels and radians, in click order, the first two in one
    row or column.  object_size : (width, length, height) metres, or None to infer it.
    previous : the grid (or its dict) of the last call on this scan (online refinement, basis kept).
    time_budget : seconds the method may take (GridBudgetError beyond), None (the default) for no
    limit: the API gives every request TIME_BUDGET; benchmarks and tests measure the method alone.
    Depth may be all missing (an RGB-only scan): ours then needs `object_size` and works from the
    camera pose and the image.
    Raises a GridError subclass with a message saying what is wrong.
    """
    if method not in METHODS:
        raise GridError(f"method: expected one of {METHODS}, got {method!r}")
    rgb, depth = check_images(rgb, depth_m)
    camera = check_camera(camera)
    seeds = check_seeds(seeds, depth.shape)
    size = check_object_size(object_size)
    if isinstance(previous, dict):
        previous = Grid.from_dict(previous)
    if method == "thesis":
        if size is None:
            size = _size_for_thesis(depth, camera, seeds)
        result = suggest_thesis(rgb, depth, camera, seeds, size, previous)
    else:
        try:
            result = suggest_ours(
                rgb,
                depth,
                camera,
                seeds,
                size,
                snap=snap,
                previous=previous,
                time_budget=time_budget,
            )
        except np.linalg.LinAlgError as exc:  # a degenerate configuration of seeds and scan
            raise GridError(
                f"no grid fits these seeds on this scan ({exc}); add a seed in another row"
            ) from exc
    logger.debug(
        "%s grid: counts %s, %d suggestions", method, result.grid.counts, len(result.suggestions)
    )
    return result


def _size_for_thesis(depth, camera, seeds) -> tuple[float, float, float]:
    ppm = pixels_per_metre(camera, typical_depth(depth, camera, seeds[:, :2]))
    plane = ours_plane(depth, camera, seeds[:, :2], 10.0)
    return (
        infer_size(seeds_on_plane(camera, plane, seeds[:, :2])) if ppm > 0 else (0.05, 0.05, 0.05)
    )


def render_grid(
    grid: Grid | dict[str, Any],
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    snap: bool = True,
) -> list[dict[str, Any]]:
    """Suggestions for a grid as the UI left it; with `snap`, moved onto products and dropped where none."""
    grid = grid if isinstance(grid, Grid) else Grid.from_dict(grid)
    rgb, depth = check_images(rgb, depth_m)
    camera = check_camera(camera)
    if not snap:
        return suggestion_dicts(grid, camera, depth.shape)
    ev = _evidence_for(grid, rgb, depth, camera)
    ij, uv, pres = snap_cells(grid, ev, camera)
    return suggestion_dicts(grid, camera, depth.shape, ij=ij, uv=uv, extras={"score": pres})


def _evidence_for(grid: Grid, rgb, depth, camera, template: bool = True):
    uv0 = camera.project_world(grid.positions(np.array([[0, 0]])))[0]
    if not np.all(np.isfinite(uv0)):
        return None
    fp = min(grid.object_size[:2]) if grid.object_size else 0.9 * min(grid.steps)
    z = float((camera.T_camera_world[:3, :3] @ grid.origin + camera.T_camera_world[:3, 3])[2])
    ppm = pixels_per_metre(camera, max(z, 1e-3))
    height = grid.object_size[2] if grid.object_size else 0.05
    H, W = depth.shape
    inside = 0 <= uv0[0] < W and 0 <= uv0[1] < H
    tol = float(np.clip(0.3 * height, 0.004, 0.015))
    return build_evidence(
        rgb, depth, camera, grid.plane, fp * ppm, uv0 if inside and template else None, tol
    )


def apply_template(
    grid_dict: dict[str, Any] | Grid,
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    anchor_seeds: np.ndarray | None = None,
) -> GridResult:
    """Load a saved grid onto a new scan of the same tray type: re-locate it, then suggest.

    Without anchors the saved grid is slid (within half a step per axis) to where the scan's products
    line up best with its cells. With `anchor_seeds` (N, 3) the tray is found from them: the seeds
    refine the saved grid online (its basis kept), which also recovers a moved tray.
    """
    grid = grid_dict if isinstance(grid_dict, Grid) else Grid.from_dict(grid_dict)
    rgb, depth = check_images(rgb, depth_m)
    camera = check_camera(camera)
    if anchor_seeds is not None:
        seeds = check_seeds(anchor_seeds, depth.shape)
        return suggest_ours(rgb, depth, camera, seeds, grid.object_size, snap=True, previous=grid)
    moved = _register(grid, rgb, depth, camera)
    ev = _evidence_for(moved, rgb, depth, camera)
    ij, uv, pres = snap_cells(moved, ev, camera)
    suggestions = suggestion_dicts(moved, camera, depth.shape, ij=ij, uv=uv, extras={"score": pres})
    return GridResult(
        grid=moved, suggestions=suggestions, axis_support={}, warnings=[], method="template"
    )


def _register(grid: Grid, rgb, depth, camera) -> Grid:
    """The grid translated in its plane by the offset (grid search, half a step each way) that puts
    the most cells on products. The plane is refitted on the new scan where it has depth."""
    uv = camera.project_world(grid.positions())
    H, W = depth.shape
    ok = (
        np.all(np.isfinite(uv), axis=1)
        & (uv[:, 0] >= 0)
        & (uv[:, 0] < W)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] < H)
    )
    if not np.any(ok):
        raise SeedError(
            "template: the saved grid falls outside this scan; click two products to anchor it"
        )
    # depth only: a template cut at the grid's old position would rate that position best
    ev = _evidence_for(grid, rgb, depth, camera, template=False)
    if ev is None:
        return grid
    best, best_score = np.zeros(3), -np.inf
    for a in np.linspace(-0.5, 0.5, 21):
        for b in np.linspace(-0.5, 0.5, 21):
            shift = a * grid.steps[0] * grid.axes[0] + b * grid.steps[1] * grid.axes[1]
            values = ev.sample(camera.project_world(grid.positions() + shift))
            score = float(np.nanmean(values)) if np.any(np.isfinite(values)) else -np.inf
            if score > best_score + 1e-9:
                best, best_score = shift, score
    return dataclasses.replace(grid, origin=grid.origin + best)
