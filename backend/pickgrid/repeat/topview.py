"""A metric top-down view of a scan on the horizontal plane of the products' top faces.

The view is an orthographic image of the plane z = `top_z` (world frame, z up): view pixel (c, r)
shows the world point (x0 + c * res, y0 - r * res, top_z), so columns run along world x and rows
along world -y (as a camera looking down sees it). Products of one type are the same size in every
view whatever the camera height, tilt or lens distortion, which is what lets a template learned on
earlier scans match a new one.

Each view also says, per pixel, whether the scan's depth puts a surface on the plane there (`top`):
1 on the plane (within `tol` metres), 0 off it, NaN where the scan has no depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pickgrid.geometry import CameraModel
from pickgrid.repeat.errors import SceneError

MAX_VIEW_PX = 1200  # pixels per side of a view at most (a wider view is cropped about its centre)
MAX_EXTENT = 4.0  # metres per side of the plane a view covers at most
BORDER_SAMPLES = 24  # pixels per image side whose rays bound the view


@dataclass
class TopView:
    """A view of the plane z = top_z.

    grey : (h, w) float32, 0..255, NaN-free (0 where the camera does not see).
    seen : (h, w) bool, the camera sees the point.  top : (h, w) float32, 1 / 0 / NaN (see module).
    origin : (2,) world xy (metres) of pixel (0, 0).  res : metres per view pixel.
    """

    grey: np.ndarray
    seen: np.ndarray
    top: np.ndarray
    origin: np.ndarray
    res: float
    top_z: float
    camera: CameraModel

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.grey.shape[0]), int(self.grey.shape[1]))

    def to_world(self, cr: np.ndarray) -> np.ndarray:
        """World points (N, 3) on the plane of view pixels `cr` (N, 2) (column, row), sub-pixel."""
        cr = np.asarray(cr, dtype=float).reshape(-1, 2)
        x = self.origin[0] + cr[:, 0] * self.res
        y = self.origin[1] - cr[:, 1] * self.res
        return np.column_stack([x, y, np.full(len(cr), self.top_z)])

    def to_view(self, xy: np.ndarray) -> np.ndarray:
        """View pixels (N, 2) (column, row) of world points `xy` (N, 2 or 3), metres."""
        xy = np.asarray(xy, dtype=float).reshape(len(xy), -1)[:, :2]
        return np.column_stack(
            [(xy[:, 0] - self.origin[0]) / self.res, (self.origin[1] - xy[:, 1]) / self.res]
        )

    def to_image(self, cr: np.ndarray) -> np.ndarray:
        """Scan pixels (N, 2) (u, v) of view pixels `cr` (N, 2)."""
        return self.camera.project_world(self.to_world(cr))


def plane_footprint(
    camera: CameraModel, shape: tuple[int, int], top_z: float
) -> tuple[np.ndarray, np.ndarray]:
    """World xy bounds (min (2,), max (2,)) of what the camera (image `shape` (H, W)) sees on z = top_z."""
    H, W = shape
    s = np.linspace(0.0, 1.0, BORDER_SAMPLES)
    border = np.concatenate(
        [
            np.column_stack([s * (W - 1), np.zeros_like(s)]),
            np.column_stack([s * (W - 1), np.full_like(s, H - 1)]),
            np.column_stack([np.zeros_like(s), s * (H - 1)]),
            np.column_stack([np.full_like(s, W - 1), s * (H - 1)]),
        ]
    )
    origin, dirs = camera.rays_world(border)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (top_z - origin[2]) / dirs[:, 2]
    ok = np.isfinite(t) & (t > 0)
    if not np.any(ok):
        raise SceneError(
            f"camera: no ray meets the top-face plane z={top_z:.3f} m; the camera does not look down"
        )
    pts = origin[:2] + t[ok, None] * dirs[ok, :2]
    centre = origin[:2] + float(np.median(t[ok])) * np.median(dirs[ok, :2], axis=0)
    lo = np.maximum(pts.min(axis=0), centre - MAX_EXTENT / 2)
    hi = np.minimum(pts.max(axis=0), centre + MAX_EXTENT / 2)
    return lo, hi


def render_top_view(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    top_z: float,
    res: float,
    tol: float,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> TopView:
    """The view of plane z = top_z (world, metres) at `res` metres per pixel.

    rgb : (H, W, 3) uint8.  depth_m : (H, W) float metres, NaN or <= 0 = no depth.
    bounds : world xy (min, max) to cover, default everything the camera sees on the plane.
    """
    H, W = depth_m.shape
    lo, hi = bounds if bounds is not None else plane_footprint(camera, (H, W), top_z)
    centre, half = 0.5 * (lo + hi), 0.5 * MAX_VIEW_PX * res  # keep the scale: crop, not shrink
    lo, hi = np.maximum(lo, centre - half), np.minimum(hi, centre + half)
    w = max(int(np.ceil((hi[0] - lo[0]) / res)), 1)
    h = max(int(np.ceil((hi[1] - lo[1]) / res)), 1)
    origin = np.array([lo[0], hi[1]])
    cols, rows = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    view = TopView(
        np.zeros((h, w), np.float32), np.zeros((h, w), bool), np.zeros((h, w), np.float32),
        origin, res, top_z, camera,
    )  # fmt: skip
    world = view.to_world(np.column_stack([cols.ravel(), rows.ravel()]))
    z_cam = world @ camera.T_camera_world[2, :3] + camera.T_camera_world[2, 3]
    uv = camera.project_world(world).reshape(h, w, 2).astype(np.float32)
    uv[~np.isfinite(uv)] = -1e4
    grey_full = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    grey, uv_small = downscaled(grey_full, uv, camera, top_z, res)
    view.grey = cv2.remap(
        grey.astype(np.float32), uv_small[..., 0], uv_small[..., 1], cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=0.0,
    )  # fmt: skip
    view.seen = (
        (uv[..., 0] >= 0) & (uv[..., 0] <= W - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= H - 1)
    )
    depth = np.nan_to_num(np.asarray(depth_m, dtype=np.float32), nan=0.0)
    d = cv2.remap(depth, uv[..., 0], uv[..., 1], cv2.INTER_NEAREST, borderValue=0.0)
    valid = (d > 0) & view.seen
    on_plane = np.abs(d - z_cam.reshape(h, w)) < tol
    view.top = np.where(valid, on_plane.astype(np.float32), np.nan).astype(np.float32)
    return view


def downscaled(
    grey: np.ndarray, uv: np.ndarray, camera: CameraModel, top_z: float, res: float
) -> tuple[np.ndarray, np.ndarray]:
    """The grey image shrunk (area average) to about the view's scale, and the map for it."""
    z = abs(camera.T_world_camera[2, 3] - top_z)
    px_per_view_px = 0.5 * (camera.K[0, 0] + camera.K[1, 1]) / max(z, 1e-3) * res
    f = max(1, int(np.floor(px_per_view_px)))
    if f == 1:
        return grey, uv
    H, W = grey.shape
    small = cv2.resize(
        np.ascontiguousarray(grey[: H // f * f, : W // f * f]), (W // f, H // f),
        interpolation=cv2.INTER_AREA,
    )  # fmt: skip
    return small, ((uv - (f - 1) / 2.0) / f).astype(np.float32)


def top_height(depth_m: np.ndarray, camera: CameraModel, uv: np.ndarray, half: int) -> float | None:
    """Median world z (metres) of the valid depth in windows of half-size `half` px around pixels
    `uv` (N, 2); None when there is none."""
    H, W = depth_m.shape
    zs = []
    for u, v in np.round(np.asarray(uv, dtype=float).reshape(-1, 2)).astype(int):
        v0, v1, u0, u1 = (
            max(v - half, 0),
            min(v + half + 1, H),
            max(u - half, 0),
            min(u + half + 1, W),
        )
        if v1 <= v0 or u1 <= u0:
            continue
        win = depth_m[v0:v1, u0:u1]
        vv, uu = np.nonzero(np.isfinite(win) & (win > 0))
        if len(vv) == 0:
            continue
        pix = np.column_stack([uu + u0, vv + v0]).astype(float)
        zs.append(camera.deproject_world(pix, win[vv, uu])[:, 2])
    if not zs:
        return None
    return float(np.median(np.concatenate(zs)))


def scene_top_height(
    depth_m: np.ndarray, camera: CameraModel, prior_z: float, window: float, tol: float
) -> float | None:
    """The height (world z, metres) within `window` of `prior_z` where the most of the scan's surface
    lies (the mode of a 2 mm histogram, refined by the median within `tol`); None without depth there."""
    valid = np.isfinite(depth_m) & (depth_m > 0)
    stride = max(1, int(np.sqrt(valid.size / 40000)))
    sub = valid[::stride, ::stride]
    vv, uu = np.nonzero(sub)
    if len(vv) < 50:
        return None
    pix = np.column_stack([uu * stride, vv * stride]).astype(float)
    z = camera.deproject_world(pix, depth_m[vv * stride, uu * stride])[:, 2]
    near = z[np.abs(z - prior_z) < window]
    if near.size < 0.002 * len(z) or near.size < 30:
        return None
    edges = np.arange(prior_z - window, prior_z + window + 0.002, 0.002)
    counts, _ = np.histogram(near, edges)
    mode = 0.5 * (edges[int(np.argmax(counts))] + edges[int(np.argmax(counts)) + 1])
    return float(np.median(near[np.abs(near - mode) < tol]))
