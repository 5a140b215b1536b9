"""A product's top-face look, learned from the picks a labeller accepted on earlier scans.

Every accepted pick (u, v, yaw) is cut out of its scan as a metric patch in the pick's own frame (the
label frame): x along the pick yaw, y 90 degrees to its left, both on the top-face plane, `res` metres
per pixel, so picks seen from any height, through any lens and at any yaw line up. The patches,
standardised one by one, are averaged into one template: several views of the product, noise and
neighbours averaged out. Because the template lives in the label frame, turning it until it matches
an instance on a new scan gives that instance's pick yaw directly: pick yaw follows what the labeller
chose on earlier trays, for a box relative to its sides as the scan shows them.

Patch pixel (c, r) of an (n, n) patch is the label-frame point ((c - n//2) res, -(r - n//2) res)
(columns along x, rows along -y, as in `pickgrid.repeat.topview`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import map_coordinates

from pickgrid.geometry import CameraModel, wrap_angle
from pickgrid.repeat.errors import ExemplarError, ProductSizeError
from pickgrid.repeat.topview import downscaled, top_height

logger = logging.getLogger(__name__)

PX_PER_SHORT_SIDE = 16.0  # template pixels across the product's shorter side
RES_RANGE = (0.0015, 0.006)  # metres per template pixel
MARGIN = 0.15  # of the shorter side: the band around the top face the template also looks at
MAX_VIEWS = 80  # patches averaged at most
FLAT = 0.15  # template standard deviation on the face (1 under the whole mask) below which it has no print
SYMMETRIC = 0.8  # self-correlation of the template turned, above which two yaws look alike
ROUND_TOLERANCE = 0.05  # a footprint whose sides differ by less than this share is round (a can)


@dataclass
class Exemplar:
    """One earlier scan with its accepted picks.

    rgb : (H, W, 3) uint8.  depth_m : (H, W) float metres, NaN or <= 0 = no depth.
    picks : (N, 3) float [u, v, yaw]: pixels and the world yaw (radians about z) the labeller chose.
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    camera: CameraModel
    picks: np.ndarray


@dataclass
class Appearance:
    """The learned look of one product.

    template : (n, n) float32, label frame, zero mean and unit variance under `mask`.
    mask : (n, n) float32 0/1, the top face plus a MARGIN band, label frame.
    res : metres per template pixel.  size : (width, length, height) metres.
    round : the footprint is a disc (a can); else a rectangle whose width axis makes `width_angle`
    (radians) with the label frame's x axis.
    top_z : world z (metres) of the top faces on the earlier scans.
    prior_yaw : circular mean of the labelled yaws (world, radians): the yaw where the look cannot tell.
    self_ncc : median correlation of the patches with the template (how well a true instance matches).
    symmetry : "full" (the look is the same at every yaw: a plain can), "half" (the same after half a
    turn: a plain box) or "none"; where the look cannot tell yaws apart, the labelled yaws decide.
    views, scans : patches averaged and scans they came from.
    """

    template: np.ndarray
    mask: np.ndarray
    res: float
    size: tuple[float, float, float]
    round: bool
    width_angle: float
    top_z: float
    prior_yaw: float
    self_ncc: float
    views: int
    scans: int
    symmetry: str = "none"

    @property
    def footprint(self) -> float:
        """The shorter side of the top face, metres."""
        return float(min(self.size[:2]))

    def rotated(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """Template and mask (n, n) float32 with the label frame's x axis at world angle `theta`,
        as they appear in a top view (columns along world x, rows along world -y)."""
        n = self.template.shape[0]
        c0 = n // 2
        c, s = np.cos(theta), np.sin(theta)
        M = np.array([[c, -s, c0 - c * c0 + s * c0], [s, c, c0 - s * c0 - c * c0]])
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        t = cv2.warpAffine(self.template, M, (n, n), flags=flags, borderValue=0.0)
        m = cv2.warpAffine(self.mask, M, (n, n), flags=flags, borderValue=0.0)
        return t, (m > 0.5).astype(np.float32)


def check_size(size: object) -> tuple[float, float, float]:
    """(width, length, height) metres, each finite and positive."""
    try:
        arr = np.asarray(size, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ProductSizeError(
            f"size: expected (width, length, height) metres, got {size!r}"
        ) from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ProductSizeError(
            f"size: expected three positive metres (width, length, height), got {arr.tolist()}"
        )
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _check_exemplar(k: int, ex: Exemplar) -> np.ndarray:
    rgb = np.asarray(ex.rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ExemplarError(
            f"exemplar {k}: rgb expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}"
        )
    if np.shape(ex.depth_m) != rgb.shape[:2]:
        raise ExemplarError(
            f"exemplar {k}: depth expected shape {rgb.shape[:2]}, got {np.shape(ex.depth_m)}"
        )
    picks = np.asarray(ex.picks, dtype=float)
    if picks.ndim != 2 or picks.shape[1] != 3 or not np.all(np.isfinite(picks)):
        raise ExemplarError(
            f"exemplar {k}: picks expected (N, 3) finite [u, v, yaw], got {picks.shape}"
        )
    H, W = rgb.shape[:2]
    inside = (
        (picks[:, 0] >= 0) & (picks[:, 0] <= W - 1) & (picks[:, 1] >= 0) & (picks[:, 1] <= H - 1)
    )
    return picks[inside]


def template_size(size: tuple[float, float, float]) -> tuple[float, int]:
    """(res metres per pixel, n pixels per side) of a template that holds the face turned any way."""
    short = min(size[:2])
    res = float(np.clip(short / PX_PER_SHORT_SIDE, *RES_RANGE))
    m = MARGIN * short
    n = int(np.ceil(np.hypot(size[0] + 2 * m, size[1] + 2 * m) / res)) | 1
    return res, n


def sample_patches(
    ex: Exemplar, picks: np.ndarray, top_z: float, res: float, n: int, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Label-frame patches of `picks` (N, 3): grey (N, n, n) float32 and top-face depth (N, n, n)
    float32 (1 on the plane z = top_z, 0 off it, NaN without depth)."""
    cam = ex.camera
    origin, dirs = cam.rays_world(picks[:, :2])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (top_z - origin[2]) / dirs[:, 2]
    centres = origin + t[:, None] * dirs
    c0 = n // 2
    cols, rows = np.meshgrid(np.arange(n) - c0, np.arange(n) - c0)
    q = np.stack([cols.ravel() * res, -rows.ravel() * res], axis=1)  # (n*n, 2) label frame
    cos, sin = np.cos(picks[:, 2]), np.sin(picks[:, 2])
    wx = centres[:, 0, None] + cos[:, None] * q[None, :, 0] - sin[:, None] * q[None, :, 1]
    wy = centres[:, 1, None] + sin[:, None] * q[None, :, 0] + cos[:, None] * q[None, :, 1]
    world = np.stack([wx, wy, np.full_like(wx, top_z)], axis=-1).reshape(-1, 3)
    uv = cam.project_world(world).astype(np.float32)
    z_cam = world @ cam.T_camera_world[2, :3] + cam.T_camera_world[2, 3]
    uv[~np.isfinite(uv)] = -1e4
    shape = (len(picks) * n, n)
    grey_full = cv2.cvtColor(np.ascontiguousarray(ex.rgb), cv2.COLOR_RGB2GRAY)
    grey, uv_small = downscaled(grey_full, uv.reshape(*shape, 2), cam, top_z, res)
    patches = cv2.remap(
        grey.astype(np.float32), uv_small[..., 0], uv_small[..., 1], cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REFLECT,
    )  # fmt: skip
    depth = np.nan_to_num(np.asarray(ex.depth_m, dtype=np.float32), nan=0.0)
    uvf = uv.reshape(*shape, 2)
    d = cv2.remap(depth, uvf[..., 0], uvf[..., 1], cv2.INTER_NEAREST, borderValue=0.0)
    top = np.where(d > 0, (np.abs(d - z_cam.reshape(shape)) < tol).astype(np.float32), np.nan)
    return patches.reshape(len(picks), n, n), top.reshape(len(picks), n, n).astype(np.float32)


def _standardised(patch: np.ndarray, mask: np.ndarray) -> np.ndarray:
    sel = mask > 0.5
    mean = float(patch[sel].mean())
    std = float(patch[sel].std())
    return np.where(sel, (patch - mean) / max(std, 1e-3), 0.0).astype(np.float32)


def footprint_mask(
    n: int,
    res: float,
    size: tuple[float, float, float],
    round_: bool,
    width_angle: float,
    grow: float = MARGIN,
) -> np.ndarray:
    """(n, n) float32 0/1: the top face grown by `grow` of its shorter side (MARGIN), label frame."""
    c0 = n // 2
    cols, rows = np.meshgrid(np.arange(n) - c0, np.arange(n) - c0)
    x, y = cols * res, -rows * res
    m = grow * min(size[:2])
    if round_:
        inside = np.hypot(x, y) <= 0.5 * size[0] + m
    else:
        c, s = np.cos(width_angle), np.sin(width_angle)
        a, b = c * x + s * y, -s * x + c * y  # along the width axis, along the length axis
        inside = (np.abs(a) <= 0.5 * size[0] + m) & (np.abs(b) <= 0.5 * size[1] + m)
    return inside.astype(np.float32)


def box_width_angle(
    mean_grey: np.ndarray, mean_top: np.ndarray, res: float, size: tuple[float, float, float]
) -> float:
    """Angle (radians, [0, pi)) of a box's width axis in the label frame: the turn of a width x length
    rectangle whose outline lies on the strongest edges of the averaged top-face depth, or, without
    depth, of the averaged print (less reliable: a print's own borders compete with the outline)."""
    n = mean_grey.shape[0]
    c0 = n // 2
    if np.mean(np.isfinite(mean_top)) > 0.5:
        image = np.nan_to_num(mean_top, nan=float(np.nanmean(mean_top))).astype(np.float32)
    else:
        image = (mean_grey / max(float(mean_grey.std()), 1e-3)).astype(np.float32)
    edges = np.hypot(cv2.Sobel(image, cv2.CV_32F, 1, 0), cv2.Sobel(image, cv2.CV_32F, 0, 1))
    s = np.linspace(-0.5, 0.5, 41)
    hw, hl = 0.5 * size[0], 0.5 * size[1]
    sides = np.concatenate(
        [
            np.column_stack([np.full_like(s, hw), s * size[1]]),
            np.column_stack([np.full_like(s, -hw), s * size[1]]),
            np.column_stack([s * size[0], np.full_like(s, hl)]),
            np.column_stack([s * size[0], np.full_like(s, -hl)]),
        ]
    )  # (a, b) along width, along length
    best, best_angle = -np.inf, 0.0
    for angle in np.deg2rad(np.arange(0.0, 180.0, 2.0)):
        c, si = np.cos(angle), np.sin(angle)
        x = c * sides[:, 0] - si * sides[:, 1]
        y = si * sides[:, 0] + c * sides[:, 1]
        score = float(map_coordinates(edges, [c0 - y / res, c0 + x / res], order=1).mean())
        if score > best:
            best, best_angle = score, float(angle)
    return best_angle


def learn_appearance(
    exemplars: list[Exemplar], size: tuple[float, float, float], max_views: int = MAX_VIEWS
) -> Appearance:
    """The product's look from earlier scans' accepted picks; ExemplarError when none is usable.

    size : (width, length, height) metres. Top faces are found at the median world z of the depth
    around the picks, or at z = height (tray floor at z = 0) on scans without depth there.
    """
    size = check_size(size)
    res, n = template_size(size)
    short = min(size[:2])
    tol = float(np.clip(0.3 * size[2], 0.004, 0.015))
    round_ = abs(size[0] - size[1]) <= ROUND_TOLERANCE * max(size[:2])
    greys, tops, yaws, heights, scans = [], [], [], [], 0
    budget = max_views
    for k, ex in enumerate(exemplars):
        picks = _check_exemplar(k, ex)[:budget]
        if len(picks) == 0:
            continue
        ppm = (
            0.5
            * (ex.camera.K[0, 0] + ex.camera.K[1, 1])
            / max(abs(ex.camera.T_world_camera[2, 3] - size[2]), 1e-3)
        )
        measured = top_height(ex.depth_m, ex.camera, picks[:, :2], max(2, int(0.2 * short * ppm)))
        top_z = measured if measured is not None else size[2]
        g, t = sample_patches(ex, picks, top_z, res, n, tol)
        greys.append(g)
        tops.append(t)
        yaws.append(picks[:, 2])
        heights.append(top_z)
        scans += 1
        budget -= len(picks)
        if budget <= 0:
            break
    if not greys:
        raise ExemplarError(
            "exemplars: no accepted pick inside its scan to learn the product's look from"
        )
    grey, top, yaw = np.concatenate(greys), np.concatenate(tops), np.concatenate(yaws)
    full = np.ones((n, n), np.float32)
    mean_grey = np.mean([_standardised(p, full) for p in grey], axis=0)
    known = np.isfinite(top).sum(axis=0)
    mean_top = np.where(known > 0, np.nansum(top, axis=0) / np.maximum(known, 1), np.nan)
    width_angle = 0.0 if round_ else box_width_angle(mean_grey, mean_top, res, size)
    mask = footprint_mask(n, res, size, round_, width_angle)
    template = _standardised(np.mean([_standardised(p, mask) for p in grey], axis=0), mask)
    sel = mask > 0.5
    ncc = [float(np.mean(_standardised(p, mask)[sel] * template[sel])) for p in grey]
    prior = float(np.angle(np.mean(np.exp(1j * yaw))))
    look = Appearance(
        template=template,
        mask=mask,
        res=res,
        size=size,
        round=round_,
        width_angle=width_angle,
        top_z=float(np.median(heights)),
        prior_yaw=float(wrap_angle(prior)),
        self_ncc=float(np.median(ncc)),
        views=len(grey),
        scans=scans,
    )
    look.symmetry = symmetry(look)
    logger.debug(
        "learned %d views from %d scans: self ncc %.2f, width angle %.0f deg, symmetry %s",
        look.views, look.scans, look.self_ncc, np.rad2deg(width_angle), look.symmetry,
    )  # fmt: skip
    return look


def symmetry(look: Appearance, turns: int = 24) -> str:
    """ "full", "half" or "none": whether the template's top face (without the band around it, which
    shows the neighbours) correlates with itself (>= SYMMETRIC) turned by every angle, by half a
    turn, or neither."""
    n = look.template.shape[0]
    face = footprint_mask(n, look.res, look.size, look.round, look.width_angle, grow=-0.1)
    t0 = look.template
    if float(t0[face > 0.5].std()) < FLAT:  # no print on the face: only its outline is seen
        return "full" if look.round else "half"

    def turned(theta: float) -> tuple[np.ndarray, np.ndarray]:
        t, _ = look.rotated(theta)
        c0 = n // 2
        c, s = np.cos(theta), np.sin(theta)
        M = np.array([[c, -s, c0 - c * c0 + s * c0], [s, c, c0 - s * c0 - c * c0]])
        m = cv2.warpAffine(face, M, (n, n), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP)
        return t, m

    scores = []
    for k in range(1, turns):
        t, m = turned(2 * np.pi * k / turns)
        sel = (face > 0.5) & (m > 0.5)
        a, b = t0[sel] - t0[sel].mean(), t[sel] - t[sel].mean()
        scores.append(float((a * b).sum() / max(np.sqrt((a * a).sum() * (b * b).sum()), 1e-9)))
    if min(scores) >= SYMMETRIC:
        return "full"
    return "half" if scores[turns // 2 - 1] >= SYMMETRIC else "none"
