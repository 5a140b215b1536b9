"""Lattice (grid) inference from a labeller's clicks: the thesis method and ours.

Pure functions on numpy arrays (no web, database or worker). The web layer calls::

    result = suggest_grid(rgb, depth_m, camera, seeds, object_size=(w, l, h), method="ours")
    result.to_dict()   # {"grid": {...}, "suggestions": [...], "axis_support": {...}, "warnings": [...]}
    render_grid(grid, rgb, depth_m, camera, snap=True)      # after the UI edits a grid
    apply_template(grid_dict, rgb, depth_m, camera)         # a saved grid on a new scan

Errors (each message says what was expected and what arrived; the API maps all to 422)::

    GridError (ValueError)
     +-- SeedError         fewer than 2 seeds, wrong shape, off the image, duplicates
     +-- DepthError        depth of the wrong shape, no valid depth around the seeds
     +-- ImageError        colour image not (H, W, 3) uint8
     +-- ObjectSizeError   width, length or height not positive
     +-- GridSpecError     a grid dict with missing or bad fields
     |    +-- GridRangeError   a value out of its physical range (steps, sizes, stagger, ...)
     +-- GridBudgetError   more work than one request may do (sites, time budget)
"""

from pickgrid.grid.api import METHODS, apply_template, render_grid, suggest_grid
from pickgrid.grid.errors import (
    DepthError,
    GridBudgetError,
    GridError,
    GridRangeError,
    GridSpecError,
    ImageError,
    ObjectSizeError,
    SeedError,
)
from pickgrid.grid.model import Grid, GridResult
from pickgrid.grid.ours import TIME_BUDGET

__all__ = [
    "METHODS",
    "TIME_BUDGET",
    "DepthError",
    "Grid",
    "GridBudgetError",
    "GridError",
    "GridResult",
    "GridRangeError",
    "GridSpecError",
    "ImageError",
    "ObjectSizeError",
    "SeedError",
    "apply_template",
    "render_grid",
    "suggest_grid",
]
