"""The geometry behind the ring view: the product's side surface and the object scan's cameras.

A model keeps the object scan's camera and every view's T_world_gripper, so view i's camera in the
canonical frame is exact: T_camera_canonical = inv(T_world_camera) T_world_gripper_i, projected with
the scan camera's lens distortion and shifted into crop pixels by the crop box (`ScanViews`).

Models serialised before the camera and poses were kept (format 1) get them re-estimated instead
(`fit_cameras`): the view crops are matched back to the model's own SIFT keypoints (same images, so
the matches are near-exact), giving crop pixel <-> canonical 3D point pairs for every view; one
pinhole camera in crop pixels (f, cx, cy) and one reference camera pose are fitted to all of them at
once, view i's pose being the reference turned about the canonical z axis (the wrist axis) until the
camera faces the view's stored `face_azimuths[i]`. That fit ignores lens distortion and fails on
featureless prints (the ring then falls back to the concatenated crops).

The side surface (a cylinder or a box, canonical frame, z in [0, h]) is fitted to the keypoints with
the measured size as a fall-back.

With both, `SidePanorama.sample` draws the sides as a true panorama: strip column c shows the surface
at canonical polar azimuth `theta[c]` (about the product axis), strip row k the height z_k, each
sample taken from the view that looks most squarely at that surface (a narrow feather between views).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np
from scipy.optimize import least_squares

from pickgrid.geometry import CameraModel, rot_z, transform_points, wrap_angle

logger = logging.getLogger(__name__)

RATIO = 0.7  # Lowe's ratio for matching a crop's keypoints back to its own view's keypoints
MIN_MATCHES = 60  # fewer crop <-> model pairs over all views: no fit, the ring falls back
MAX_RMS = 3.0  # pixels: a worse camera fit is rejected
FEATHER = np.deg2rad(6.0)  # radians: half-width of the blend between two views (cylinders)
DISTANCES = (0.35, 0.2, 0.7)  # metres, initial camera distances tried by the fit
CORNER_INSET = 0.0012  # metres: box faces are drawn from this far inside their corners
MAX_PAIRS = 80  # pairs per view used by the fit


@dataclass(frozen=True)
class SideSurface:
    """The product's sides in the canonical frame: a cylinder (half = (r, r)) or a box rotated by
    `angle` (half = (a, b) half sides along its own x, y axes); centre (2,) metres; z in [0, height]."""

    kind: str
    centre: np.ndarray
    half: tuple[float, float]
    angle: float
    height: float

    def point_at(self, theta: np.ndarray, inset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Surface xy (N, 2) metres at canonical polar azimuths `theta` (N,) about the centre, and the
        azimuth (N,) of the outward surface normal there (a box face's normal; on a cylinder, theta).
        inset : metres, a box face's points kept this far from its corners (drawing: a corner is a
        silhouette edge in the view that draws the face)."""
        theta = np.asarray(theta, float)
        if self.kind == "cylinder":
            r = self.half[0]
            xy = self.centre + r * np.column_stack([np.cos(theta), np.sin(theta)])
            return xy, np.asarray(wrap_angle(theta))
        a, b = self.half
        local = theta - self.angle
        dx, dy = np.cos(local), np.sin(local)
        with np.errstate(divide="ignore"):
            tx, ty = a / np.abs(dx), b / np.abs(dy)
        on_x = tx <= ty
        t = np.where(on_x, tx, ty)
        d = np.column_stack([dx, dy]) * t[:, None]
        d[:, 0] = np.where(on_x, d[:, 0], np.clip(d[:, 0], inset - a, a - inset))
        d[:, 1] = np.where(on_x, np.clip(d[:, 1], inset - b, b - inset), d[:, 1])
        xy = self.centre + d @ rot_z(self.angle)[:2, :2].T
        normal = np.where(on_x, np.where(dx >= 0, 0.0, np.pi), np.where(dy >= 0, 0.5, -0.5) * np.pi)
        return xy, np.asarray(wrap_angle(normal + self.angle))

    def normal_azimuth(self, theta: float) -> float:
        """Azimuth (radians, (-pi, pi]) of the outward normal of the surface at polar azimuth theta."""
        return float(self.point_at(np.array([theta]))[1][0])


def fit_surface(points: np.ndarray, centre: np.ndarray, measured_size) -> SideSurface:
    """A cylinder or a box through the keypoints `points` (M, 3) canonical metres, whichever fits better."""
    w, length, h = (float(s) for s in measured_size)
    centre = np.asarray(centre, float)
    xy = np.asarray(points, float)[:, :2] - centre
    if len(xy) < 20:
        r = 0.25 * (w + length)
        return SideSurface("cylinder", centre, (r, r), 0.0, h)
    radius = np.hypot(xy[:, 0], xy[:, 1])
    r = float(np.median(radius))
    cyl_res = float(np.median(np.abs(radius - r)))
    box = _fit_box(xy, centre, h)
    box_res = _box_residual(box, xy)
    if box_res < cyl_res:
        return box
    return _fit_circle(xy, centre, r, h)


def _fit_circle(xy: np.ndarray, centre: np.ndarray, r: float, h: float) -> SideSurface:
    """A cylinder through the keypoints xy (M, 2) (relative to `centre`), robust least squares: the
    cloud's bounding-box centre is a fraction of a millimetre off the axis, which shows as ring error."""
    sol = least_squares(
        lambda q: np.hypot(xy[:, 0] - q[0], xy[:, 1] - q[1]) - q[2],
        [0.0, 0.0, r],
        loss="soft_l1",
        f_scale=0.001,
    )
    dx, dy, radius = (float(v) for v in sol.x)
    if not (sol.success and 0.5 * r < radius < 2.0 * r and np.hypot(dx, dy) < 0.5 * r):
        return SideSurface("cylinder", centre, (r, r), 0.0, h)
    return SideSurface("cylinder", centre + np.array([dx, dy]), (radius, radius), 0.0, h)


def _fit_box(xy: np.ndarray, centre: np.ndarray, h: float) -> SideSurface:
    (_, _), (_, _), deg = cv2.minAreaRect(xy.astype(np.float32))
    angle = float(np.deg2rad(deg))
    local = xy @ rot_z(angle)[:2, :2]  # into the box's axes
    a0, b0 = np.percentile(np.abs(local), 95, axis=0)
    on_x = np.abs(local[:, 0]) / max(a0, 1e-6) >= np.abs(local[:, 1]) / max(b0, 1e-6)
    a = float(np.median(np.abs(local[on_x, 0]))) if np.any(on_x) else float(a0)
    b = float(np.median(np.abs(local[~on_x, 1]))) if np.any(~on_x) else float(b0)
    return SideSurface("box", centre, (a, b), angle, h)


def _box_residual(box: SideSurface, xy: np.ndarray) -> float:
    local = xy @ rot_z(box.angle)[:2, :2]
    a, b = box.half
    ex, ey = np.abs(np.abs(local[:, 0]) - a), np.abs(np.abs(local[:, 1]) - b)
    on_x = np.abs(local[:, 0]) / a >= np.abs(local[:, 1]) / b
    return float(np.median(np.where(on_x, ex, ey)))


class Cameras(Protocol):
    """The object scan's cameras, view i projecting canonical points into its crop's pixels."""

    def project(self, i: int, X: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class ScanViews:
    """The object scan's cameras as recorded: one CameraModel (lens distortion included) and each
    crop's T_camera_canonical (n, 4, 4); origin (2,) image pixels of crop pixel (0, 0)."""

    camera: CameraModel
    T_camera_canonical: np.ndarray
    origin: np.ndarray

    def project(self, i: int, X: np.ndarray) -> np.ndarray:
        """Crop pixels (N, 2) of canonical points X (N, 3) in view i (NaN behind the camera)."""
        pts = transform_points(self.T_camera_canonical[i], np.asarray(X, float).reshape(-1, 3))
        return self.camera.project(pts) - self.origin


def scan_views(model) -> ScanViews | None:
    """The model's recorded cameras (strip order), or None when it keeps none (a format-1 model) or
    they do not match its crops."""
    if not model.has_scan_geometry:
        return None
    poses = np.asarray(model.T_world_gripper, float)
    box = np.asarray(model.crop_box).reshape(-1)
    n, hc, wc = model.crops.shape[:3]
    if (
        poses.shape != (n, 4, 4)
        or box.shape != (4,)
        or (box[3] - box[1], box[2] - box[0]) != (hc, wc)
    ):
        logger.warning(
            "ring: stored poses %s / crop box %s do not match %d crops of %dx%d px",
            poses.shape,
            box.tolist(),
            n,
            wc,
            hc,
        )
        return None
    camera = model.camera
    T = np.stack([camera.T_camera_world @ p for p in poses])
    return ScanViews(camera, T, box[:2].astype(float))


@dataclass(frozen=True)
class ScanCameras:
    """The object scan's cameras in crop pixels: K = [[f, 0, cx], [0, f, cy], [0, 0, 1]] for all views,
    view i's pose T_canonical_camera = Rz(alphas[i]) [R_ref | C_ref] (C_ref (3,) metres)."""

    f: float
    cx: float
    cy: float
    R_ref: np.ndarray
    C_ref: np.ndarray
    alphas: np.ndarray
    rms: float

    def centre(self, i: int) -> np.ndarray:
        return rot_z(self.alphas[i]) @ self.C_ref

    def project(self, i: int, X: np.ndarray) -> np.ndarray:
        """Crop pixels (N, 2) of canonical points X (N, 3) in view i (NaN behind the camera)."""
        R = rot_z(self.alphas[i]) @ self.R_ref
        cam = (np.asarray(X, float) - self.centre(i)) @ R
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(cam[:, 2] > 1e-6, cam[:, 2], np.nan)
            return np.column_stack(
                [self.f * cam[:, 0] / z + self.cx, self.f * cam[:, 1] / z + self.cy]
            )


def view_order(model) -> np.ndarray:
    """Input view index (n,) of every strip crop: the model stores crops in strip order, keypoints'
    `view_of` in input order, and the strip order is the input order or its reverse."""
    n = model.n_views
    phi = np.asarray(model.face_azimuths, float)
    rel = model.points[:, :2] - model.centre_xy
    err = np.zeros(2)
    for j in range(n):
        sel = rel[model.view_of == j]
        if len(sel) == 0:
            continue
        az = np.arctan2(
            np.sin(np.arctan2(sel[:, 1], sel[:, 0])).sum(),
            np.cos(np.arctan2(sel[:, 1], sel[:, 0])).sum(),
        )
        err[0] += abs(wrap_angle(az - phi[j]))
        err[1] += abs(wrap_angle(az - phi[n - 1 - j]))
    return np.arange(n) if err[0] <= err[1] else np.arange(n)[::-1]


def crop_correspondences(model) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per strip crop: (uv (K, 2) crop pixels, X (K, 3) canonical metres) from SIFT matches to its view."""
    order = view_order(model)
    sift = cv2.SIFT_create()  # type: ignore[attr-defined]
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    out = []
    for i, crop in enumerate(model.crops):
        sel = np.nonzero(model.view_of == order[i])[0]
        gray = cv2.cvtColor(crop, cv2.COLOR_RGB2GRAY)
        gray = cv2.normalize(gray, None, 0, 255, cv2.NORM_MINMAX)
        kps, desc = sift.detectAndCompute(gray, None)
        if desc is None or len(sel) < 2 or len(kps) < 2:
            out.append((np.zeros((0, 2)), np.zeros((0, 3))))
            continue
        pairs = matcher.knnMatch(desc, model.descriptors[sel], k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < RATIO * p[1].distance]
        uv = np.array([kps[m.queryIdx].pt for m in good], float).reshape(-1, 2)
        X = model.points[sel[[m.trainIdx for m in good]]].reshape(-1, 3)
        out.append((uv, X))
    return out


def _alphas(C_ref: np.ndarray, centre: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Wrist turns (n,) about canonical z that make the camera face each view's azimuth phi (n,)."""
    base = np.arctan2(C_ref[1] - centre[1], C_ref[0] - centre[0])
    alpha = np.asarray(wrap_angle(phi - base), float)
    for _ in range(4):
        c, s = np.cos(alpha), np.sin(alpha)
        x = c * C_ref[0] - s * C_ref[1] - centre[0]
        y = s * C_ref[0] + c * C_ref[1] - centre[1]
        alpha = alpha + np.asarray(wrap_angle(phi - np.arctan2(y, x)))
    return alpha


def _cameras(
    params: np.ndarray, centre: np.ndarray, phi: np.ndarray, rms: float = np.nan
) -> ScanCameras:
    f, cx, cy = params[:3]
    R_ref = cv2.Rodrigues(params[3:6])[0]
    C_ref = params[6:9]
    return ScanCameras(
        float(f), float(cx), float(cy), R_ref, C_ref, _alphas(C_ref, centre, phi), rms
    )


def _stack(pairs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All pairs at once: uv (K, 2), X (K, 3), view index (K,); at most MAX_PAIRS per view (evenly)."""
    uvs, Xs, views = [], [], []
    for i, (uv, X) in enumerate(pairs):
        keep = np.linspace(0, max(len(uv) - 1, 0), min(len(uv), MAX_PAIRS)).astype(int)
        uvs.append(uv[keep].reshape(-1, 2))
        Xs.append(X[keep].reshape(-1, 3))
        views.append(np.full(len(keep), i))
    return np.concatenate(uvs), np.concatenate(Xs), np.concatenate(views)


def _project_pairs(params, X, views, centre, phi) -> np.ndarray:
    """Crop pixels (K, 2) of canonical points X (K, 3), each in its view `views` (K,)."""
    cams = _cameras(params, centre, phi)
    a = cams.alphas[views]
    c, s = np.cos(a), np.sin(a)
    turned = np.column_stack([c * X[:, 0] + s * X[:, 1], -s * X[:, 0] + c * X[:, 1], X[:, 2]])
    cam = (turned - cams.C_ref) @ cams.R_ref  # Rz(-alpha) undoes the view's wrist turn
    z = np.maximum(cam[:, 2], 1e-3)
    return np.column_stack([cams.f * cam[:, 0] / z + cams.cx, cams.f * cam[:, 1] / z + cams.cy])


def _residuals(params, uv, X, views, centre, phi) -> np.ndarray:
    return (_project_pairs(params, X, views, centre, phi) - uv).ravel()


def _initial(pairs, centre, phi, height: float, distance: float) -> np.ndarray:
    """Reference camera `distance` metres out along phi[0], level, image y along canonical z; f, cx, cy
    from a linear fit to the pairs under that pose."""
    d = np.array([np.cos(phi[0]), np.sin(phi[0]), 0.0])
    z_axis, y_axis = -d, np.array([0.0, 0.0, 1.0])
    R = np.column_stack([np.cross(y_axis, z_axis), y_axis, z_axis])
    C = np.array([centre[0], centre[1], 0.5 * height]) + distance * d
    params = np.concatenate([[1.0, 0.0, 0.0], cv2.Rodrigues(R)[0].ravel(), C])
    cams = _cameras(params, centre, phi)
    rows, rhs = [], []
    for i, (uv, X) in enumerate(pairs):
        if len(uv) == 0:
            continue
        R_i = rot_z(cams.alphas[i]) @ R
        cam = (X - cams.centre(i)) @ R_i
        n = np.maximum(cam[:, 2], 1e-3)
        ones, zeros = np.ones(len(uv)), np.zeros(len(uv))
        rows += [
            np.column_stack([cam[:, 0] / n, ones, zeros]),
            np.column_stack([cam[:, 1] / n, zeros, ones]),
        ]
        rhs += [uv[:, 0], uv[:, 1]]
    sol = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]
    params[:3] = sol
    return params


def fit_cameras(pairs, centre: np.ndarray, phi: np.ndarray, height: float) -> ScanCameras | None:
    """The scan cameras best explaining the crop <-> model pairs, or None when too few or too poor."""
    count = sum(len(uv) for uv, _ in pairs)
    if count < MIN_MATCHES:
        logger.warning(
            "ring: %d crop <-> model matches, need %d for a panorama", count, MIN_MATCHES
        )
        return None
    uv, X, views = _stack(pairs)
    rms = np.inf
    for (
        distance
    ) in DISTANCES:  # the first start nearly always converges; the others are a safety net
        x0 = _initial(pairs, centre, phi, height, distance)
        if not x0[0] > 0:
            continue
        sol = least_squares(
            _residuals, x0, args=(uv, X, views, centre, phi), loss="soft_l1", f_scale=1.5
        )
        err = np.hypot(*sol.fun.reshape(-1, 2).T)
        rms = float(np.sqrt(np.mean(np.minimum(err, 10.0) ** 2)))
        if rms <= MAX_RMS and sol.x[0] > 0:
            return _cameras(sol.x, centre, phi, rms)
    logger.warning("ring: scan camera fit rejected (rms %.2f px)", rms)
    return None


@dataclass(frozen=True)
class SidePanorama:
    """The fitted surface and cameras of one model, and the crops (n, hc, wc, 3) they index."""

    surface: SideSurface
    cameras: Cameras
    face_azimuths: np.ndarray

    def sample(self, crops: np.ndarray, theta: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Panorama (len(z), len(theta), 3) uint8: column c shows the surface at canonical polar
        azimuth theta[c] (radians), row k the height z[k] (metres, canonical z)."""
        xy, normal = self.surface.point_at(theta, CORNER_INSET)
        weights = self.view_weights(normal)
        acc = np.zeros((len(z), len(theta), 3), np.float32)
        for i, w in enumerate(weights):
            cols = np.nonzero(w > 0)[0]
            if cols.size == 0:
                continue
            X = np.empty((len(z), cols.size, 3))
            X[..., :2] = xy[cols][None, :, :]
            X[..., 2] = np.asarray(z, float)[:, None]
            uv = self.cameras.project(i, X.reshape(-1, 3)).reshape(len(z), cols.size, 2)
            uv = np.nan_to_num(uv, nan=-1e4).astype(np.float32)
            part = cv2.remap(
                crops[i], uv[..., 0], uv[..., 1], cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE
            )
            acc[:, cols] += w[cols][None, :, None] * part.astype(np.float32)
        return np.clip(np.round(acc), 0, 255).astype(np.uint8)

    def sense(self) -> float:
        """+1 when the canonical azimuth grows towards the right of the scan images, else -1."""
        phi = float(self.face_azimuths[0])
        xy, _ = self.surface.point_at(np.array([phi - 0.05, phi + 0.05]))
        X = np.column_stack([xy, np.full(2, 0.5 * self.surface.height)])
        u = self.cameras.project(0, X)[:, 0]
        return 1.0 if u[1] >= u[0] else -1.0

    def view_weights(self, normal: np.ndarray) -> np.ndarray:
        """(n, N) blend weights: the view facing the surface normal most squarely, on a cylinder
        feathered into the next one over FEATHER either side of the half-way direction (a box face
        comes from one view: its corners are seams anyway); each column sums to 1."""
        dist = np.abs(np.asarray(wrap_angle(normal[None, :] - self.face_azimuths[:, None])))
        order = np.argsort(dist, axis=0)
        first, second = order[0], order[1] if len(dist) > 1 else order[0]
        cols = np.arange(dist.shape[1])
        gap = dist[second, cols] - dist[first, cols]
        feather = FEATHER if self.surface.kind == "cylinder" else 1e-9
        share = np.clip(0.5 + gap / (2 * feather), 0.5, 1.0)
        weights = np.zeros_like(dist)
        weights[first, cols] = share
        weights[second, cols] += 1.0 - share
        return weights


def model_panorama(model) -> SidePanorama | None:
    """The model's panorama geometry: its recorded scan cameras when it keeps them, else fitted
    (`fit_panorama`); None when neither is available."""
    views = scan_views(model)
    if views is None:
        return fit_panorama(model)
    surface = fit_surface(model.points, model.centre_xy, model.measured_size)
    logger.info(
        "ring: %s surface, recorded scan cameras (%s distortion)",
        surface.kind,
        "with" if views.camera.has_distortion else "no",
    )
    return SidePanorama(surface, views, np.asarray(model.face_azimuths, float))


def fit_panorama(model) -> SidePanorama | None:
    """The panorama of a model that keeps no scan cameras (format 1), re-estimated from its crops;
    None when they cannot be matched back well enough."""
    logger.info("ring: the model keeps no scan cameras, fitting them to its crops")
    phi = np.asarray(model.face_azimuths, float)
    surface = fit_surface(model.points, model.centre_xy, model.measured_size)
    cameras = fit_cameras(crop_correspondences(model), surface.centre, phi, surface.height)
    if cameras is None:
        return None
    logger.info(
        "ring: %s surface, scan cameras f %.0f px at %.3f m, rms %.2f px",
        surface.kind,
        cameras.f,
        float(np.linalg.norm(cameras.C_ref[:2] - surface.centre)),
        cameras.rms,
    )
    return SidePanorama(surface, cameras, phi)
