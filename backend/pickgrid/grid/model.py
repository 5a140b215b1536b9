"""The grid state and the result of one suggestion, with their JSON forms.

A grid lives in the world frame (metres): cell (i, j) sits at

    origin + (i + stagger * (j mod 2)) * steps[0] * axes[0] + j * steps[1] * axes[1]

for 0 <= i < counts[0], 0 <= j < counts[1]. `axes` are unit vectors in the pick-face plane; they are
not necessarily perpendicular (oblique packing). `stagger` is 0 for a lattice, +-0.5 for hexagonal
packing where every other row is shifted by half a step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pickgrid.geometry.plane import Plane
from pickgrid.grid.errors import GridRangeError, GridSpecError

# physical ranges of a grid (metres unless stated): anything outside is no tray a camera sees, and
# projecting it would overflow into NaN pixels
MAX_POSITION_M = 100.0  # |coordinate| of the origin and the plane's point
STEP_RANGE_M = (1e-4, 10.0)  # a cell step
SIZE_RANGE_M = (1e-3, 10.0)  # each side of the product
MAX_STAGGER = 1.0  # |stagger| (0 or +-0.5 in practice), in steps
MAX_YAW_RAD = 1e3  # |yaw|: any angle, but no float that trigonometry turns into noise


@dataclass
class Grid:
    """origin : (3,) metres.  axes : (2, 3) unit vectors.  steps : (2,) metres.  counts : (2,) int."""

    origin: np.ndarray
    axes: np.ndarray
    steps: np.ndarray
    counts: tuple[int, int]
    plane: Plane
    stagger: float = 0.0
    yaw: float = 0.0
    object_size: tuple[float, float, float] | None = None
    method: str = "ours"

    def indices(self) -> np.ndarray:
        """(n1 * n2, 2) int cell indices (i, j) in row-major order over (i, j)."""
        i, j = np.meshgrid(np.arange(self.counts[0]), np.arange(self.counts[1]), indexing="ij")
        return np.column_stack([i.ravel(), j.ravel()])

    def positions(self, ij: np.ndarray | None = None) -> np.ndarray:
        """World positions (N, 3) of cells `ij` (N, 2) (default: every cell), metres."""
        ij = self.indices() if ij is None else np.asarray(ij, dtype=float).reshape(-1, 2)
        i = ij[:, 0] + self.stagger * np.mod(ij[:, 1], 2)
        return (
            self.origin
            + np.outer(i * self.steps[0], self.axes[0])
            + np.outer(ij[:, 1] * self.steps[1], self.axes[1])
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "origin": self.origin.tolist(),
            "axes": self.axes.tolist(),
            "steps": [float(s) for s in self.steps],
            "counts": [int(c) for c in self.counts],
            "plane": self.plane.to_dict(),
            "stagger": float(self.stagger),
            "yaw": float(self.yaw),
            "object_size": None
            if self.object_size is None
            else [float(x) for x in self.object_size],
            "method": self.method,
        }

    @classmethod
    def from_arrays(
        cls,
        origin: Any,
        axes: Any,
        steps: Any,
        counts: Any,
        plane_point: Any,
        plane_normal: Any,
        stagger: float = 0.0,
        yaw: float = 0.0,
        object_size: Any = None,
        method: str = "ours",
    ) -> Grid:
        """A grid from array-likes, checked: origin (3,), axes (2, 3) non-zero (normalised here),
        steps (2,) positive metres, counts (2,) ints in 1..1000, plane point and normal (3,).
        Raises GridSpecError saying which field is wrong."""
        try:
            origin = _vector(origin, (3,), "origin")
            axes = _vector(axes, (2, 3), "axes")
            steps = _vector(steps, (2,), "steps")
            counts = tuple(int(c) for c in counts)
            stagger, yaw = float(stagger), float(yaw)
            plane = Plane(
                _vector(plane_point, (3,), "plane.point"),
                _unit_scale(_vector(plane_normal, (3,), "plane.normal")),
            )
            size = (
                None
                if object_size is None
                else tuple(float(x) for x in _vector(object_size, (3,), "object_size"))
            )
        except (TypeError, ValueError) as exc:
            if isinstance(exc, GridSpecError):
                raise
            raise GridSpecError(f"grid: {exc}") from exc
        _check_ranges(origin, steps, plane.point, size, stagger, yaw)
        axes = np.array([_unit_scale(a) for a in axes])
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-9):
            raise GridSpecError("grid: axes must be non-zero vectors")
        if abs(float(axes[0] @ axes[1])) > (1.0 - 1e-6) * norms[0] * norms[1]:
            raise GridRangeError("grid: axes must not be parallel (the cells would coincide)")
        if np.any(steps <= 0) or len(counts) != 2 or min(counts) < 1:
            raise GridSpecError(
                f"grid: steps must be positive and counts >= 1, got {steps.tolist()} and {list(counts)}"
            )
        if max(counts) > 1000:
            raise GridSpecError(f"grid: counts {list(counts)} exceed 1000 cells per axis")
        return cls(
            origin=origin,
            axes=axes / norms[:, None],
            steps=steps,
            counts=(counts[0], counts[1]),
            plane=plane,
            stagger=stagger,
            yaw=yaw,
            object_size=size,  # type: ignore[arg-type]
            method=str(method),
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Grid:
        """Parse the JSON of `to_dict` (the contract's grid plus optional extras)."""
        if not isinstance(data, dict):
            raise GridSpecError(f"grid: expected an object, got {type(data).__name__}")
        missing = [k for k in ("origin", "axes", "steps", "counts", "plane") if k not in data]
        if missing:
            raise GridSpecError(f"grid: missing fields {missing}")
        plane = data["plane"]
        if not isinstance(plane, dict) or "point" not in plane or "normal" not in plane:
            raise GridSpecError("grid: plane expected an object with point and normal")
        return cls.from_arrays(
            data["origin"],
            data["axes"],
            data["steps"],
            data["counts"],
            plane["point"],
            plane["normal"],
            stagger=data.get("stagger", 0.0),
            yaw=data.get("yaw", 0.0),
            object_size=data.get("object_size"),
            method=data.get("method", "ours"),
        )


def _check_ranges(
    origin: np.ndarray,
    steps: np.ndarray,
    point: np.ndarray,
    size: tuple[float, ...] | None,
    stagger: float,
    yaw: float,
) -> None:
    """Raise GridRangeError for a value that is non-finite or outside its physical range."""
    problems = []
    if np.any(np.abs(origin) > MAX_POSITION_M) or np.any(np.abs(point) > MAX_POSITION_M):
        problems.append(f"origin and plane.point must lie within {MAX_POSITION_M:g} m")
    lo, hi = STEP_RANGE_M
    if np.any((steps < lo) | (steps > hi)) and np.all(steps > 0):
        problems.append(f"steps must be {lo:g}..{hi:g} m, got {steps.tolist()}")
    lo, hi = SIZE_RANGE_M
    if size is not None and any(not lo <= x <= hi for x in size):
        problems.append(f"object_size must be {lo:g}..{hi:g} m per side, got {list(size)}")
    if not np.isfinite(stagger) or abs(stagger) > MAX_STAGGER:
        problems.append(f"stagger must be within +-{MAX_STAGGER:g} steps, got {stagger}")
    if not np.isfinite(yaw) or abs(yaw) > MAX_YAW_RAD:
        problems.append(f"yaw must be a finite angle in radians, got {yaw}")
    if problems:
        raise GridRangeError("grid: " + "; ".join(problems))


def _unit_scale(vector: np.ndarray) -> np.ndarray:
    """`vector` divided by its largest |component| (a zero vector stays zero): normalising it
    afterwards cannot overflow, whatever its magnitude."""
    big = float(np.max(np.abs(vector)))
    return vector / big if big > 0 else vector


def _vector(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise GridSpecError(f"grid: {name} expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GridSpecError(f"grid: {name} contains NaN or infinity")
    return arr


@dataclass
class GridResult:
    """A grid, its suggestions (contract dicts), per-axis support and warnings.

    notice : one line for the labeller about what the suggestions rest on, e.g. "no depth:
    suggestions from the image alone", or None. evidence : which cues the scan had ("depth": the share
    of the scan where depth has contrast, or "none"; "appearance": whether the products' look was
    used; "extent_from_scan": False when the suggestions stop at the seeds' extent).
    """

    grid: Grid
    suggestions: list[dict[str, Any]]
    axis_support: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    method: str = "ours"
    notice: str | None = None
    evidence: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "grid": self.grid.to_dict(),
            "suggestions": self.suggestions,
            "axis_support": self.axis_support,
            "warnings": list(self.warnings),
            "method": self.method,
            "notice": self.notice,
            "evidence": dict(self.evidence),
        }
