"""Planes in 3D: PCA and RANSAC fits, ray intersection, an in-plane basis.

A plane is a point on it and a unit normal, both (3,) float in one frame (usually the world, metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pickgrid.geometry.errors import GeometryError

RANSAC_ITERATIONS = 64
RANSAC_THRESHOLD = 0.003  # metres, inlier distance
MAX_SCORED = 1000  # points each hypothesis is scored on


@dataclass(frozen=True)
class Plane:
    """point : (3,) float, metres.  normal : (3,) float, unit length."""

    point: np.ndarray
    normal: np.ndarray

    def __post_init__(self) -> None:
        point = np.asarray(self.point, dtype=float).reshape(-1)
        normal = np.asarray(self.normal, dtype=float).reshape(-1)
        if point.shape != (3,) or normal.shape != (3,):
            raise GeometryError(
                f"plane: expected (3,) point and normal, got {point.shape} and {normal.shape}"
            )
        length = np.linalg.norm(normal)
        if not np.isfinite(length) or length < 1e-12 or not np.all(np.isfinite(point)):
            raise GeometryError("plane: point and normal must be finite and the normal non-zero")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", normal / length)

    def facing(self, position: np.ndarray) -> Plane:
        """The same plane with its normal turned towards `position` (3,) (e.g. the camera)."""
        if np.dot(np.asarray(position, dtype=float) - self.point, self.normal) < 0:
            return Plane(self.point, -self.normal)
        return self

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distances (N,) of `points` (N, 3) along the normal, metres."""
        return (_as_points(points) - self.point) @ self.normal

    def project(self, points: np.ndarray) -> np.ndarray:
        """Orthogonal projection (N, 3) of `points` (N, 3) onto the plane."""
        pts = _as_points(points)
        return pts - np.outer(self.distance(pts), self.normal)

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Points (N, 3) where rays from `origin` (3,) along `dirs` (N, 3) meet the plane; NaN if parallel or behind."""
        d = _as_points(dirs)
        denom = d @ self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((self.point - np.asarray(origin, dtype=float)) @ self.normal) / denom
        t[(np.abs(denom) < 1e-12) | (t <= 0)] = np.nan
        return np.asarray(origin, dtype=float) + t[:, None] * d

    def basis(self, u_hint: np.ndarray) -> np.ndarray:
        """(2, 3) orthonormal in-plane axes: e1 along `u_hint` (3,) projected on the plane, e2 = normal x e1."""
        hint = np.asarray(u_hint, dtype=float).reshape(3)
        e1 = hint - np.dot(hint, self.normal) * self.normal
        length = np.linalg.norm(e1)
        if length < 1e-12:
            raise GeometryError("plane basis: the hint is parallel to the normal")
        e1 /= length
        return np.stack([e1, np.cross(self.normal, e1)])

    def to_dict(self) -> dict[str, list[float]]:
        return {"point": self.point.tolist(), "normal": self.normal.tolist()}


def _as_points(points: object) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim == 1 and arr.size == 3:
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise GeometryError(f"expected (N, 3) points, got shape {arr.shape}")
    return arr


def _finite_points(points: object, minimum: int) -> np.ndarray:
    pts = _as_points(points)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < minimum:
        raise GeometryError(f"plane fit: expected at least {minimum} finite points, got {len(pts)}")
    return pts


def fit_plane_pca(points: np.ndarray) -> Plane:
    """Least-squares plane through `points` (N >= 3, 3): the two largest principal components span it.

    Non-finite rows are ignored. Raises GeometryError when fewer than 3 remain or they are collinear.
    """
    pts = _finite_points(points, 3)
    centre = pts.mean(axis=0)
    d = pts - centre
    cov = np.array([[np.dot(d[:, r], d[:, c]) for c in range(3)] for r in range(3)])
    evals, evecs = np.linalg.eigh(cov)  # ascending: the smallest component is the normal
    if evals[1] <= 1e-12 * max(evals[2], 1e-18):
        raise GeometryError("plane fit: the points are collinear")
    return Plane(centre, evecs[:, 0])


def fit_plane_ransac(
    points: np.ndarray,
    threshold: float = RANSAC_THRESHOLD,
    iterations: int = RANSAC_ITERATIONS,
    rng: np.random.Generator | None = None,
) -> tuple[Plane, np.ndarray]:
    """Robust plane through `points` (N, 3): RANSAC on 3-point samples, then PCA on the inliers.

    threshold : metres, inlier distance. Returns the plane and the inlier mask (N,) over the input
    rows (non-finite rows are never inliers).
    """
    if threshold <= 0:
        raise GeometryError(f"ransac: threshold must be positive, got {threshold}")
    all_pts = _as_points(points)
    finite = np.all(np.isfinite(all_pts), axis=1)
    pts = _finite_points(all_pts, 3)
    rng = rng or np.random.default_rng(0)
    samples = rng.integers(0, len(pts), size=(iterations, 3))
    a, b, c = pts[samples[:, 0]], pts[samples[:, 1]], pts[samples[:, 2]]
    normals = np.cross(b - a, c - a)
    lengths = np.linalg.norm(normals, axis=1)
    ok = lengths > 1e-12
    if not np.any(ok):
        return fit_plane_pca(pts), _mask(finite, np.ones(len(pts), dtype=bool))
    normals = normals[ok] / lengths[ok, None]
    scoring = (
        pts if len(pts) <= MAX_SCORED else pts[rng.choice(len(pts), MAX_SCORED, replace=False)]
    )
    offsets = np.sum(a[ok] * normals, axis=1)
    dist = np.abs(  # (M, iterations), elementwise: a BLAS product of this shape is slow under load
        scoring[:, 0:1] * normals[:, 0]
        + scoring[:, 1:2] * normals[:, 1]
        + scoring[:, 2:3] * normals[:, 2]
        - offsets
    )
    counts = (dist < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    inliers = np.abs((pts - a[ok][best]) @ normals[best]) < threshold
    plane = fit_plane_pca(pts[inliers]) if inliers.sum() >= 3 else Plane(a[ok][best], normals[best])
    inliers = np.abs(plane.distance(pts)) < threshold
    return plane, _mask(finite, inliers)


def _mask(finite: np.ndarray, inliers_of_finite: np.ndarray) -> np.ndarray:
    out = np.zeros(len(finite), dtype=bool)
    out[finite] = inliers_of_finite
    return out
