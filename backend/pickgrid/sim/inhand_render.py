"""A small vectorised ray caster for the in-hand simulator: textured cylinders, boxes and planes.

Each primitive returns, for every ray, the hit distance (inf for a miss) and, for the hits only, the
world-frame surface normal and the albedo colour (float RGB 0..255). The scene keeps the nearest hit.
Solids live in a local frame with z along their axis and occupy z in [z0, z1]; their side texture is
wrapped once around the perimeter (column = arc-length fraction, row = (z - z0) / (z1 - z0)).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from pickgrid.geometry import invert_rigid


def rotate(v: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rows of `v` (N, 3) rotated by `R` (3, 3), i.e. v @ R.T, without BLAS (which oversubscribes a
    busy machine's cores for such thin products)."""
    return v[:, 0:1] * R[:, 0] + v[:, 1:2] * R[:, 1] + v[:, 2:3] * R[:, 2]


def dot3(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Row-wise dot products (N,) of `v` (N, 3) with one vector `w` (3,)."""
    return v[:, 0] * w[0] + v[:, 1] * w[1] + v[:, 2] * w[2]


def sample_texture(texture: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Bilinear samples (N, 3) float of `texture` (H, W, 3) at fractional columns/rows (N,), wrapping columns."""
    h, w = texture.shape[:2]
    n = int(np.size(col))
    if n == 0:
        return np.zeros((0, 3))
    pad = (-n) % 1024  # remap maps must stay under SHRT_MAX rows: lay the samples out 1024 wide
    mx = np.pad(np.mod(col, w), (0, pad)).astype(np.float32).reshape(-1, 1024)
    my = np.pad(np.clip(row, 0, h - 1), (0, pad)).astype(np.float32).reshape(-1, 1024)
    out = cv2.remap(texture, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1, 3)[:n].astype(float)


@dataclass
class Solid:
    """A textured cylinder (half_xy = (r, r)) or box (half_xy = (w/2, l/2)) spanning z in [z0, z1] locally."""

    kind: str
    half_xy: tuple[float, float]
    z0: float
    z1: float
    T_world_local: np.ndarray
    side_texture: np.ndarray
    cap_colour: tuple[float, float, float] = (200.0, 200.0, 200.0)
    _T_local_world: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._T_local_world = invert_rigid(self.T_world_local)

    def intersect(
        self, o_w: np.ndarray, d_w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Rays (origin (3,), directions (N, 3)) -> t (N,), hit index (M,), normals (M, 3), colours (M, 3)."""
        R, p = self._T_local_world[:3, :3], self._T_local_world[:3, 3]
        o = R @ o_w + p
        near = self._bounding_sphere_hits(o, d_w, R)
        d = rotate(d_w[near], R)
        if self.kind == "cylinder":
            t_near, n_local, col, row, side = self._cylinder(o, d)
        else:
            t_near, n_local, col, row, side = self._box(o, d)
        t = np.full(len(d_w), np.inf)
        t[near] = t_near
        local_hit = np.nonzero(np.isfinite(t_near))[0]
        colours = np.empty((local_hit.size, 3))
        side_hit = side[local_hit]
        colours[side_hit] = sample_texture(
            self.side_texture, col[local_hit][side_hit], row[local_hit][side_hit]
        )
        colours[~side_hit] = self.cap_colour
        normals = rotate(n_local[local_hit], self.T_world_local[:3, :3])
        return t, near[local_hit], normals, colours

    def _bounding_sphere_hits(
        self, o: np.ndarray, d_w: np.ndarray, R_local_world: np.ndarray
    ) -> np.ndarray:
        """Indices of the rays (local origin `o`, world unit directions (N, 3)) passing the bounding sphere."""
        centre = np.array([0.0, 0.0, 0.5 * (self.z0 + self.z1)])
        radius = np.sqrt(
            self.half_xy[0] ** 2 + self.half_xy[1] ** 2 + (0.5 * (self.z1 - self.z0)) ** 2
        )
        oc = centre - o
        along = dot3(d_w, R_local_world.T @ oc)  # (R d) . oc == d . (R^T oc)
        miss2 = oc @ oc - along**2
        return np.nonzero(miss2 <= radius * radius)[0]

    def _rows(self, z: np.ndarray) -> np.ndarray:
        return (z - self.z0) / (self.z1 - self.z0) * (self.side_texture.shape[0] - 1)

    def _caps(self, o: np.ndarray, d: np.ndarray, inside) -> tuple[np.ndarray, np.ndarray]:
        t_best = np.full(len(d), np.inf)
        normal_z = np.zeros(len(d))
        with np.errstate(divide="ignore", invalid="ignore"):
            for zc, nz in ((self.z0, -1.0), (self.z1, 1.0)):
                t = (zc - o[2]) / d[:, 2]
                x, y = o[0] + t * d[:, 0], o[1] + t * d[:, 1]
                ok = (t > 1e-6) & inside(x, y) & (t < t_best)
                t_best[ok], normal_z[ok] = t[ok], nz
        return t_best, normal_z

    def _cylinder(self, o: np.ndarray, d: np.ndarray):
        r = self.half_xy[0]
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2.0 * (o[0] * d[:, 0] + o[1] * d[:, 1])
        c = o[0] ** 2 + o[1] ** 2 - r * r
        disc = b * b - 4.0 * a * c
        with np.errstate(divide="ignore", invalid="ignore"):
            t_side = (-b - np.sqrt(np.where(disc >= 0, disc, np.nan))) / (2.0 * a)
        z = o[2] + t_side * d[:, 2]
        t_side = np.where((t_side > 1e-6) & (z >= self.z0) & (z <= self.z1), t_side, np.inf)
        t_cap, nz = self._caps(o, d, lambda x, y: x * x + y * y <= r * r)
        side = t_side <= t_cap
        t = np.minimum(t_side, t_cap)
        hit_pts = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
        n = np.zeros((len(d), 3))
        n[side, :2] = hit_pts[side, :2] / r
        n[~side, 2] = nz[~side]
        angle = np.arctan2(hit_pts[:, 1], hit_pts[:, 0])
        col = (1.0 - np.mod(angle, 2 * np.pi) / (2 * np.pi)) * self.side_texture.shape[
            1
        ]  # print reads left to right
        return t, n, col, self._rows(hit_pts[:, 2]), side

    def _box(self, o: np.ndarray, d: np.ndarray):
        hx, hy = self.half_xy
        lo = np.array([-hx, -hy, self.z0])
        hi = np.array([hx, hy, self.z1])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o) / d, (hi - o) / d
        t_near, t_far = np.minimum(t1, t2), np.maximum(t1, t2)
        t_near = np.nan_to_num(t_near, nan=-np.inf)
        t_far = np.nan_to_num(t_far, nan=np.inf)
        axis = np.argmax(t_near, axis=1)
        t_in, t_out = t_near.max(axis=1), t_far.min(axis=1)
        t = np.where((t_in <= t_out) & (t_in > 1e-6), t_in, np.inf)
        hit_pts = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
        n = np.zeros((len(d), 3))
        n[np.arange(len(d)), axis] = -np.sign(d[np.arange(len(d)), axis])
        side = axis < 2
        col = (1.0 - self._perimeter(hit_pts, n)) * self.side_texture.shape[
            1
        ]  # print reads left to right
        return t, n, col, self._rows(hit_pts[:, 2]), side

    def _perimeter(self, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Arc-length fraction (N,) around the box, counter-clockwise from the +x face's -y edge."""
        hx, hy = self.half_xy
        w, length = 2 * hx, 2 * hy
        s = np.where(n[:, 0] > 0.5, p[:, 1] + hy, 0.0)
        s = np.where(n[:, 1] > 0.5, length + (hx - p[:, 0]), s)
        s = np.where(n[:, 0] < -0.5, length + w + (hy - p[:, 1]), s)
        s = np.where(n[:, 1] < -0.5, 2 * length + w + (p[:, 0] + hx), s)
        return s / (2 * (w + length))


@dataclass
class Plane:
    """A textured plane `normal . p = offset` (world frame), limited by `keep(p) -> bool (N,)`.

    The texture is laid out with `tex_axes` (2, 3) world directions and `tex_scale` pixels per metre.
    """

    normal: np.ndarray
    offset: float
    tex_axes: np.ndarray
    texture: np.ndarray
    tex_scale: float
    keep: Callable[[np.ndarray], np.ndarray] | None = None

    def intersect(
        self, o_w: np.ndarray, d_w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        denom = dot3(d_w, self.normal)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.offset - o_w @ self.normal) / denom
        t = np.where(np.isfinite(t) & (t > 1e-6), t, np.inf)
        if self.keep is not None:
            pts = o_w + np.where(np.isfinite(t), t, 0.0)[:, None] * d_w
            t = np.where(self.keep(pts), t, np.inf)
        hit = np.nonzero(np.isfinite(t))[0]
        pts = o_w + t[hit, None] * d_w[hit]
        axes = np.asarray(self.tex_axes)
        uv = np.column_stack([dot3(pts, axes[0]), dot3(pts, axes[1])]) * self.tex_scale
        colours = sample_texture(self.texture, uv[:, 0], np.mod(uv[:, 1], self.texture.shape[0]))
        normals = np.tile(self.normal, (hit.size, 1))
        return t, hit, normals, colours


def cast(primitives: list, o_w: np.ndarray, d_w: np.ndarray, background: float = 30.0):
    """Nearest hits: t (N,) metres along unit rays, normals (N, 3) world, albedo (N, 3), surface id (N,) (-1 none)."""
    n = len(d_w)
    t_best = np.full(n, np.inf)
    normals = np.zeros((n, 3))
    albedo = np.full((n, 3), background)
    ids = np.full(n, -1)
    for k, prim in enumerate(primitives):
        t, hit, nrm, col = prim.intersect(o_w, d_w)
        closer = t[hit] < t_best[hit]
        idx = hit[closer]
        t_best[idx], normals[idx], albedo[idx], ids[idx] = t[idx], nrm[closer], col[closer], k
    return t_best, normals, albedo, ids
