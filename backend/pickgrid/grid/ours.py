"""Our grid inference: the seeds set the basis, the product size bounds the steps, the scan decides.

1. Plane: RANSAC over valid depth only, in windows on the seeds' top faces (holes and tilt tolerated).
   Without depth near the seeds (an RGB-only scan) the pick face is the world plane z = height: the
   camera pose gives the table frame and the product size its height; where the products that run
   locates show that plane tilted (a tray seen obliquely), it runs again on the tilted plane.
2. Seeds go onto the plane (ray intersection, no depth needed at the seed pixel itself).
3. Evidence (`pickgrid.grid.evidence`): top-face depth where the scan has depth contrast, the first
   seed's patch, the seeds' shared shape (where their prints differ), and every seed's yaw- and
   lighting-invariant look; its peaks are product detections (where neither a template nor depth
   localises: the peaks of the look learned from the clicks).
4. Step along u (first two seeds): Rayleigh periodogram of the row's seeds and detections over
   periods [0.92, 3.5] x the footprint along u. Each candidate's nodes between the extreme points are
   scored on the scan (+1 a product there, -0.5 none, 0 where it cannot tell), plus one vote from
   the image's repetition under the step (`Evidence.repetition`); the best total wins and a tie
   goes to the largest period, so that d/2 or d/3 wins only when the sites in between show products
   or the image repeats at that step and not at half of it (a footprint never fits below 0.92 of
   itself).
5. Second axis: row spacing the same way from the perpendicular offsets; the row shift from the
   seeds' phases decides rectangular, hexagonal (every other row shifted by half) or oblique (each row
   shifted by sigma) packing (a hexagonal choice is checked against the rectangle on the scan); v is
   not forced perpendicular to u.
6. Least-squares fit of origin and both lattice vectors over every point with its integer index.
7. Extent, site by site: the cells of the seeds' index box the scan does not show empty, then every
   neighbouring site the scan shows a product on, in rings, until none is added (a flood fill over
   the lattice, so the outline follows the products, whatever the lattice's own axes are). Where
   the scan cannot tell at a site past the seeds along an axis they do not span, the image's
   repetition from the accepted neighbours can. Where depth is silent, a group of sites that look
   alike, away from every seed, and that the learned look does not call centres is dropped (a
   tray's empty cups, `pickgrid.grid.empties`).
8. Suggestions snap onto the product seen nearby; a seed's suggestion stays within `SEED_SNAP` of
   the click.

Work is bounded: a product must be at least `MIN_FOOTPRINT_PX` pixels across on the scan, at most
`MAX_SITES` sites are looked at, and a deadline is checked in every loop (`GridBudgetError`).

Online: with `previous`, the basis (axis directions and stagger) stays as set; origin, steps and
counts are refitted.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.optimize import minimize

from pickgrid.geometry import CameraModel
from pickgrid.geometry.plane import Plane, fit_plane_ransac
from pickgrid.grid.empties import colour_outliers, empty_lookalikes
from pickgrid.grid.errors import DepthError, GridBudgetError, ObjectSizeError, SeedError
from pickgrid.grid.evidence import (
    REPEAT_NCC,
    Evidence,
    _rotated_rect,
    anchor_offset,
    build_evidence,
    footprint_box_in_use,
    repeat_value,
)
from pickgrid.grid.lattice import (
    PlaneLattice,
    PlaneWarp,
    fit_homography,
    fit_lattice_2d,
    fit_step,
    fit_warp,
    period_candidates,
)
from pickgrid.grid.model import Grid, GridResult
from pickgrid.grid.scene import (
    pixels_per_metre,
    seeds_on_plane,
    suggestion_dicts,
    typical_depth,
    window_pixels,
)

logger = logging.getLogger(__name__)

WINDOW_FRACTION = 0.35  # plane sampling window half-size, times the smaller footprint side
POINTS_PER_SEED = 200
RANSAC_TOL = 0.004  # metres
DUPLICATE_FRACTION = 0.3  # seeds closer than this share of the footprint are one product
# a site counts as a learned-look centre when one lies within this share of the footprint of it
LEARNED_CENTRE_RADIUS = 0.25
PERIOD_RANGE = (0.92, 3.5)  # allowed pitch, times the footprint along the axis
ROW_SPACING_MIN = 0.8  # hexagonal rows of cylinders are 0.866 pitches apart
# on a plane whose pose is assumed (no depth) an oblique view foreshortens the rows: a spacing
# down to this share of the footprint is offered where the seeds fill its rows (`_fills_rows`)
FORESHORTENED_MIN = 0.6
NEAR_ROWS = 2  # with one row clicked, a foreshortened spacing is judged on this many rows each side
PAIR_STEPS = 2.5  # footprints: two seeds of another row this near tell the step (`row_step`)
PAIR_SLACK = 0.25  # steps: ... a whole number of steps apart within this
PACKED = 0.85  # share of the smaller footprint side below which two products' centres overlap
RECT_MARGIN = 0.05  # share of its nodes by which the scan must prefer rectangular to hexagonal
PERIOD_KEEP = (
    0.9  # periods whose Rayleigh value is below this share of the best cannot explain the points
)
DETECT_NCC = 0.5
DETECT_DEPTH = 0.8
SNAP_NCC = 0.35
SNAP_DEPTH = 0.7
SNAP_LOCAL = 0.35  # a localisation peak at least this high counts as a product centre
# cells between the clicks (not clicked) that must all show the seeds' colours before a site
# beyond the clicks of another colour is taken for a product of another kind (one or two such
# cells are what a mixed tray's few clicks leave between them by chance)
COLOUR_CELLS = 3
MAX_GROW = 60  # rings of sites added around the seeds at most
SEED_SNAP = 0.006  # metres: a seed's suggestion stays this close to the labeller's click
LOCATE_REACH = (
    0.35  # footprints: a new site's product is looked for this far from where it should be
)
SHARP_SHARE = 0.75  # share of the other seeds the first seed's patch must locate to be relied on
SHARP_SEEDS = 2  # ... taken over this many other seeds at least
NEIGHBOUR_NCC = (
    SNAP_LOCAL  # past the clicks' unspanned axis: a neighbour's patch locates a site's product
)
WARP_SCALE = 1.35  # a perspective correction changes a lattice step by at most this factor
WARP_RATE = 1.1  # ... and from one cell to the next by at most this factor (`_warp_smooth`)
ALIGN_ROUNDS = 6  # refits of the row's line as it takes in more of the row's points
LEARNED_REACH = 0.2  # footprints: a site no template locates moves to the learned centre this near
LEARNED_PLACED = 0.1  # footprints: a learned centre this near a site's place puts it on its product
OBLIQUE_COS = 0.1  # |cos| of the angle between the lattice axes past which the index box is oblique
HULL_SLACK = 0.25  # steps: a cell this far past the seeds' hull lies outside it
HULL_CORNERS = 4  # corners of the seeds' hull at least for it to bound the array
DRIFT_MAX = 0.2  # a site found from its neighbours lies at most this many steps off the lattice
SNAP_MAX = 0.25  # a suggestion snaps at most this share of the smaller footprint side ...
SNAP_MAX_TEMPLATE = 0.5  # ... or this share where the template's sharp peak locates the products
MIN_FOOTPRINT_PX = 6.0  # a product's smaller side must span this many pixels on the scan
MAX_SITES = 20000  # lattice sites looked at per request
MAX_CANDIDATES = 40  # period candidates scored per axis
TIME_BUDGET = 3.0  # seconds per request
TILT_MIN_DEG = 10.0  # without depth, a pick face tilted less than this stays the posed one
TILT_MAX_DEG = 45.0  # ... and one tilted more is no tray seen from above
TILT_GAIN = 0.6  # the tilt must cut the located sites' lattice residual to this share at most
TILT_SITES = 6  # located sites at least, in three rows and three columns, to measure the tilt
NO_DEPTH = "no depth: suggestions from the image alone"
FLAT_DEPTH = "depth shows no contrast here: suggestions from the image"


class Deadline:
    """A time budget for one request, checked inside the loops; `check` raises GridBudgetError."""

    def __init__(self, seconds: float | None = TIME_BUDGET) -> None:
        self.seconds = seconds
        self.until = None if seconds is None else time.monotonic() + seconds

    def check(self, what: str) -> None:
        if self.until is not None and time.monotonic() > self.until:
            raise GridBudgetError(
                f"grid: {what} did not finish within the {self.seconds:.1f} s budget; "
                "check the product size and the seeds"
            )


@dataclass
class _Frame:
    """The in-plane frame: origin (3,) at seed 0, basis (2, 3) e1 along u, e2 = normal x e1."""

    origin: np.ndarray
    basis: np.ndarray
    plane: Plane
    camera: CameraModel
    shape: tuple[int, int]

    def to2(self, pts: np.ndarray) -> np.ndarray:
        return (pts - self.origin) @ self.basis.T

    def to3(self, xy: np.ndarray) -> np.ndarray:
        return self.origin + np.asarray(xy, dtype=float).reshape(-1, 2) @ self.basis

    def pixels(self, xy: np.ndarray) -> np.ndarray:
        return self.camera.project_world(self.to3(xy))

    def from_pixels(self, uv: np.ndarray) -> np.ndarray:
        origin, dirs = self.camera.rays_world(uv)
        return self.to2(self.plane.intersect(origin, dirs))


# -- plane and size --------------------------------------------------------------------------------


def ours_plane(depth_m: np.ndarray, camera: CameraModel, uv: np.ndarray, half_px: float) -> Plane:
    """RANSAC plane over the valid depth in windows of half-size `half_px` around seed pixels `uv`."""
    pix = np.concatenate(window_pixels(uv, half_px, depth_m.shape, POINTS_PER_SEED))
    z = depth_m[pix[:, 1], pix[:, 0]]
    ok = np.isfinite(z)
    if ok.sum() < 3:
        raise DepthError(
            f"depth: only {int(ok.sum())} valid depth pixels within {half_px:.0f} px of the seeds; need 3 to fit the plane"
        )
    pts = camera.deproject_world(pix[ok].astype(float), z[ok])
    try:
        plane, inliers = fit_plane_ransac(pts, threshold=RANSAC_TOL)
    except ValueError as exc:
        raise DepthError(
            f"depth: the valid points around the seeds do not span a plane ({exc})"
        ) from exc
    logger.debug("plane: %d of %d points inliers", int(inliers.sum()), len(pts))
    return plane.facing(camera.T_world_camera[:3, 3])


def pose_plane(camera: CameraModel, height: float) -> Plane:
    """The pick face without depth: the world plane z = `height` (the table is z = 0), facing the camera."""
    plane = Plane(np.array([0.0, 0.0, float(height)]), np.array([0.0, 0.0, 1.0]))
    return plane.facing(camera.T_world_camera[:3, 3])


def tilted_plane(camera: CameraModel, plane: Plane, uv0: np.ndarray, normal: np.ndarray) -> Plane:
    """The plane with world `normal` (3,) through the point where the ray of pixel `uv0` (2,) meets
    `plane`, facing the camera (the scale at the first seed stays the posed plane's)."""
    origin, dirs = camera.rays_world(np.asarray(uv0, dtype=float).reshape(1, 2))
    point = plane.intersect(origin, dirs)[0]
    return Plane(point, np.asarray(normal, dtype=float)).facing(camera.T_world_camera[:3, 3])


def _lattice_residual(X: np.ndarray, F: np.ndarray) -> float:
    """RMS residual of plane points X (K, 3), in-plane, of the least-squares lattice on the cells'
    features F (K, 3) (column, row, 1), over the shorter lattice vector: 0 for a perfect lattice."""
    centred = X - X.mean(axis=0)
    basis = np.linalg.svd(centred, full_matrices=False)[2][:2]  # the points' own plane
    P = centred @ basis.T
    coef = np.linalg.lstsq(F, P, rcond=None)[0]
    r = P - F @ coef
    step = min(float(np.linalg.norm(coef[0])), float(np.linalg.norm(coef[1])))
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) / max(step, 1e-12)


def plane_tilt(
    camera: CameraModel, uv: np.ndarray, ij: np.ndarray, stagger: float
) -> np.ndarray | None:
    """World normal (3,) of the pick face on which the products at pixels `uv` (K, 2), in lattice
    cells `ij` (K, 2) (hexagonal rows shifted by `stagger`), lie on one affine lattice; None where
    the sites are too few (TILT_SITES, three rows and columns), the tilt from the camera's axis is
    below TILT_MIN_DEG or above TILT_MAX_DEG, or it does not cut the lattice residual to TILT_GAIN
    of the camera-facing plane's. Without depth the plane's pose is assumed (looking straight
    down); a tray seen obliquely foreshortens towards the far rows, so that no lattice fits its
    products on that plane, and the plane through the same rays on which they fit one is its own."""
    ij = np.asarray(ij, dtype=int).reshape(-1, 2)
    if len(ij) < TILT_SITES or min(len(np.unique(ij[:, 0])), len(np.unique(ij[:, 1]))) < 3:
        return None
    _, dirs = camera.rays_world(np.asarray(uv, dtype=float).reshape(-1, 2))
    R = camera.T_world_camera[:3, :3]  # camera axes in the world; the normal is tilted from z
    F = np.column_stack([ij[:, 0] + stagger * np.mod(ij[:, 1], 2), ij[:, 1], np.ones(len(ij))])

    def normal(p: np.ndarray) -> np.ndarray:
        n = R @ np.array([p[0], p[1], 1.0])
        return n / np.linalg.norm(n)

    def cost(p: np.ndarray) -> float:
        n = normal(p)
        along = dirs @ n
        if np.any(along <= 1e-6):  # the plane must lie in front of the camera along every ray
            return np.inf
        return _lattice_residual(dirs / along[:, None], F)

    flat = cost(np.zeros(2))
    start = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]])  # tan of 6 degrees about either axis
    found = minimize(cost, np.zeros(2), method="Nelder-Mead", options={"initial_simplex": start})
    n = normal(found.x)
    tilt = float(np.degrees(np.arccos(np.clip(abs(n @ R[:, 2]), 0.0, 1.0))))
    if not found.fun <= TILT_GAIN * flat or not TILT_MIN_DEG <= tilt <= TILT_MAX_DEG:
        return None
    return n


def has_depth_near(depth_m: np.ndarray, uv: np.ndarray, half: int = 6) -> bool:
    """Whether any seed has valid depth within `half` px (else the scan is treated as RGB-only)."""
    H, W = depth_m.shape
    for u, v in np.round(uv).astype(int):
        win = depth_m[max(v - half, 0) : v + half + 1, max(u - half, 0) : u + half + 1]
        if np.isfinite(win).any():
            return True
    return False


def infer_size(pts: np.ndarray) -> tuple[float, float, float]:
    """A footprint guess from the seeds alone: the closest two are at least one pitch apart."""
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts)) * 1e9
    side = float(min(d.min(), 0.3))
    return (0.95 * side, 0.95 * side, 0.05)


def measure_size(
    depth_m: np.ndarray, camera: CameraModel, plane: Plane, uv0: np.ndarray, ppm: float
):
    """(width, length, height) metres of the top face under the first seed, or None.

    Missing depth is filled from the nearest valid pixel, then the top-face mask (depth on the plane)
    goes through a distance transform: its maximum near the seed is half the short side (a thin
    bridge to a touching neighbour does not raise it), and the core where the distance exceeds 0.6
    of that maximum separates touching products; its minimum-area rectangle, grown back by that
    distance, gives the footprint, and the floor around it the height.
    """
    win, z_plane, (u, v) = _window_on_plane(depth_m, camera, plane, uv0, ppm)
    if win is None:
        return None
    gap = win - z_plane
    top = (np.abs(gap) < 0.006).astype(np.uint8)
    dist = cv2.distanceTransform(top, cv2.DIST_L2, 5)
    r = max(3, int(0.04 * ppm))  # search 4 cm around the click for the face's centre
    near = dist[max(v - r, 0) : v + r + 1, max(u - r, 0) : u + r + 1]
    peak = float(near.max()) if near.size else 0.0
    if peak < 3.0:
        return None
    pv, pu = np.unravel_index(int(np.argmax(near)), near.shape)
    pv, pu = pv + max(v - r, 0), pu + max(u - r, 0)
    core = (dist >= 0.6 * peak).astype(np.uint8)
    _, labels = cv2.connectedComponents(core, connectivity=4)
    ys, xs = np.nonzero(labels == labels[pv, pu])
    if (
        xs.min() == 0
        or ys.min() == 0
        or xs.max() >= core.shape[1] - 1
        or ys.max() >= core.shape[0] - 1
    ):
        return None  # the face runs out of the window: a merged plain array, nothing to measure
    (_, _), (a, b), _ = cv2.minAreaRect(np.column_stack([xs, ys]).astype(np.float32))
    grow = 2.0 * 0.6 * peak + 1.0
    w, length = sorted(((a + grow) / ppm, (b + grow) / ppm))
    w = min(w, 2.0 * (peak + 0.5) / ppm)
    below = gap[gap > 0.01]
    height = float(np.median(below)) if below.size > 50 else 0.05
    return (float(w), float(max(length, w)), float(np.clip(height, 0.01, 0.5)))


def _window_on_plane(depth_m, camera: CameraModel, plane: Plane, uv0, ppm: float):
    """Depth (hole-filled) and the plane's depth in a window of 25 cm half-size around `uv0`,
    and the seed's pixel in the window; (None, None, None) without any valid depth."""
    H, W = depth_m.shape
    half = int(min(0.25 * ppm, 200))
    u, v = int(round(uv0[0])), int(round(uv0[1]))
    u0, v0, u1, v1 = max(u - half, 0), max(v - half, 0), min(u + half + 1, W), min(v + half + 1, H)
    win = depth_m[v0:v1, u0:u1]
    missing = ~np.isfinite(win)
    if missing.all():
        return None, None, None
    if missing.any():
        _, (iy, ix) = distance_transform_edt(missing, return_indices=True)
        win = win[iy, ix]
    return win, _plane_z(camera, plane, (u0, v0, u1, v1)), (u - u0, v - v0)


def _plane_z(camera: CameraModel, plane: Plane, box: tuple[int, int, int, int]) -> np.ndarray:
    """(v1 - v0, u1 - u0) z-depth (metres, camera frame) at which each pixel's ray of the window
    box = (u0, v0, u1, v1) meets `plane`; NaN where it runs parallel to the plane or meets it
    behind the camera. In the camera frame a ray through the normalised point (x, y) is
    z (x, y, 1), so z = offset / (n_c . (x, y, 1)): no unit rays and no 3D points per pixel
    (a window of 400 x 400 pixels took about 50 ms that way)."""
    u0, v0, u1, v1 = box
    vv, uu = np.mgrid[v0:v1, u0:u1]
    xy = camera.normalized(np.column_stack([uu.ravel(), vv.ravel()]).astype(float))
    R, t = camera.T_world_camera[:3, :3], camera.T_world_camera[:3, 3]
    n_c = R.T @ plane.normal
    offset = float(plane.normal @ (plane.point - t))
    x, y = xy[:, 0], xy[:, 1]
    denom = x * n_c[0] + y * n_c[1] + n_c[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = offset / denom
    parallel = np.abs(denom) < 1e-12 * np.sqrt(x * x + y * y + 1.0)  # as Plane.intersect
    z[parallel | ~(z > 0)] = np.nan
    return z.reshape(v1 - v0, u1 - u0)


def footprints(frame: _Frame, yaw: float, size: tuple[float, float, float]) -> tuple[float, float]:
    """Product extent along e1 and e2 (metres): its width lies along yaw (the first seed's)."""
    w, length, _ = size
    x_prod = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    along = abs(float(frame.basis[0] @ x_prod)) / max(
        float(np.linalg.norm(frame.basis @ x_prod)), 1e-9
    )
    return (w, length) if along >= np.sqrt(0.5) else (length, w)


# -- evidence-checked step estimates ---------------------------------------------------------------


def _score(ev: Evidence, frame: _Frame, xy: np.ndarray) -> float:
    """How many of plane points `xy` (N, 2) sit on products: +1 for each the scan shows a product
    centred on, -0.5 for each it shows empty or off a product's centre, 0 where it cannot tell.
    Where no localisation peak tells (no template, no depth) and the learned look is fitted, a
    point counts as centred only where that look calls a centre within 0.25 footprints: the
    other looks (the nearest seed's colour) say what the products are made of, and on a white
    plate of white wells the plastic between two wells is made of it too."""
    uv = frame.pixels(xy)
    pres = ev.presence(uv, radius_frac=0.15)
    moved, peak = ev.locate(uv, 0.25)
    r_px = 0.25 * ev.footprint_px * ev.factor
    off_centre = (
        np.isfinite(peak) & (peak >= SNAP_LOCAL) & (np.linalg.norm(moved - uv, axis=1) > 0.6 * r_px)
    )
    if ev.appearance is not None and ev.appearance.learned is not None:
        # where no localisation peak tells (no template, no depth: a plain well), the learned
        # look is the centre-specific cue: a site the other looks call a product's material
        # (the plastic between two white wells) but it does not call a centre is off-centre
        ask = np.nonzero(~np.isfinite(peak) & (pres >= 1.0))[0]
        if len(ask):
            off_centre[ask] |= ~ev.learned_centre(uv[ask], radius_frac=LEARNED_CENTRE_RADIUS)
    known = np.isfinite(pres)
    present = known & (pres >= 1.0) & ~off_centre
    absent = (known & (pres < 1.0)) | off_centre
    return float(np.sum(present) - 0.5 * np.sum(absent))


def _repeat_vote(ev: Evidence, frame: _Frame, xy: np.ndarray, prev: np.ndarray) -> float:
    """Whether the image repeats under a candidate lattice: +1 it does (and not under half the
    step), -0.5 it does not, 0 cannot tell. The repetition correlations from each node's
    neighbour one lattice step away, `prev` (N, 2), to the node, `xy` (N, 2) (plane points),
    averaged over the pairs that tell, decide once (`repeat_value`)."""
    step, half = ev.repetition_ncc(frame.pixels(prev), frame.pixels(xy))
    known = np.isfinite(step) & np.isfinite(half)
    if not np.any(known):
        return 0.0
    value = repeat_value(np.array([step[known].mean()]), np.array([half[known].mean()]))[0]
    return 0.0 if not np.isfinite(value) else (1.0 if value >= 1.0 else -0.5)


def _choose(periods: list[float], scores: list[float], votes: list[float]) -> int:
    """Index of the best candidate by its nodes' score plus its repetition vote (`_repeat_vote`:
    the image counts as one node's evidence); a tie goes to the largest period (fewest
    assumptions)."""
    total = [sc + v for sc, v in zip(scores, votes, strict=True)]
    best = max(total)
    ok = [k for k, sc in enumerate(total) if sc >= best - 1e-9]
    return max(ok, key=lambda k: periods[k])


def row_step(
    xs: np.ndarray,
    w: np.ndarray,
    fp: float,
    ev: Evidence,
    frame: _Frame,
    prior_gap: float,
    deadline: Deadline | None = None,
    pairs: np.ndarray | None = None,
) -> tuple[float, float, str]:
    """(step, offset, source) along e1 from row positions `xs` (N,) with weights `w` (N,).

    `pairs` (M,): offsets along e1 between two seeds that share another row, at most
    PAIR_STEPS footprints apart; a candidate that puts such a pair between two cells is refused
    while another fits every pair (an empty cell between the first two clicks makes their double
    distance a candidate the scan then prefers: nothing stands at the midpoint)."""
    lo, hi = PERIOD_RANGE[0] * fp, PERIOD_RANGE[1] * fp
    cands = period_candidates(xs, (lo, hi), w, keep=PERIOD_KEEP)[:MAX_CANDIDATES]
    if pairs is not None and len(pairs):
        fits = [c for c in cands if _pairs_fit(pairs, c[0])]
        cands = fits or cands
    if not cands:
        return fp + prior_gap, float(xs[0]), "prior"
    scores, votes = [], []
    for s, _ in cands:
        if deadline is not None:
            deadline.check("the step along u")
        k = np.round(xs / s)
        nodes = np.arange(k.min(), min(k.max(), k.min() + MAX_SITES) + 1) * s
        prev = np.where(np.arange(len(nodes)) == 0, nodes + s, nodes - s)
        zero = np.zeros(len(nodes))
        at, before = np.column_stack([nodes, zero]), np.column_stack([prev, zero])
        scores.append(_score(ev, frame, at))
        votes.append(_repeat_vote(ev, frame, at, before))
    s = cands[_choose([c[0] for c in cands], scores, votes)][0]
    k = np.round(xs / s)
    if len(np.unique(k)) < 2:
        return s, float(xs[0]), "prior"
    a, s = fit_step(xs, k, w)
    return s, a, "scan" if len(xs) > np.sum(w >= 2) else "seeds"


def _pairs_fit(pairs: np.ndarray, step: float) -> bool:
    """Whether every offset in `pairs` (M,) lies within PAIR_SLACK of a whole, nonzero number of
    `step`s."""
    n = np.abs(pairs) / step
    k = np.round(n)
    return bool(np.all((k >= 1) & (np.abs(n - k) < PAIR_SLACK)))


def _pairs_in_rows(xy: np.ndarray, band: float, reach: float) -> np.ndarray:
    """(M,) offsets along e1 between two seeds `xy` (N, 2) (frame points, the first row at
    e2 = 0) that share a row other than the first (within `band` across) and lie at most
    `reach` apart along it."""
    off = np.nonzero(np.abs(xy[:, 1]) >= band)[0]
    out = [
        xy[b, 0] - xy[a, 0]
        for a in off
        for b in off
        if b > a and abs(xy[b, 1] - xy[a, 1]) < band and abs(xy[b, 0] - xy[a, 0]) <= reach
    ]
    return np.array(out, dtype=float)


def _shift_model(
    xy: np.ndarray, w: np.ndarray, s1: float, a1: float, s2: float, side: float = 0.0
) -> tuple[float, float]:
    """(stagger, sigma): hexagonal (0.5, 0), oblique (0, sigma) or rectangular (0, 0) from row phases.

    `xy` (N, 2) plane points with weights `w` (N,), row step `s1` and offset `a1` along e1, row
    spacing `s2`; `side` the product's smaller footprint side (metres, 0: not asked). An oblique
    shift that puts a product closer than PACKED sides to its neighbour in the next row cannot
    hold the products: where the phases prefer hexagonal packing to rectangular, it is hexagonal.
    """
    j = np.round(xy[:, 1] / s2)
    off = j != 0
    if not np.any(off):
        return 0.0, 0.0
    phi, jj, ww = (xy[off, 0] - a1) / s1, j[off], w[off]

    def score(shift: np.ndarray) -> np.ndarray:  # shift (..., M) -> agreement (...) in [-1, 1]
        # the real part: row 0 fixes the phase, so other rows must land on phase 0 after the shift
        return (ww * np.cos(2 * np.pi * (phi - shift))).sum(axis=-1) / ww.sum()

    rect, hexa = float(score(np.zeros_like(jj))), float(score(0.5 * np.mod(jj, 2)))
    sigmas = np.linspace(-0.5, 0.5, 101)
    obl = score(sigmas[:, None] * jj[None, :])
    best = max(rect, hexa, float(obl.max()))
    if rect >= best - 0.05:
        return 0.0, 0.0
    if hexa >= best - 0.05:
        return 0.5, 0.0
    sigma = float(sigmas[int(np.argmax(obl))])
    if np.hypot(sigma * s1, s2) < PACKED * side and hexa > rect:
        # rows closer than a product's side interleave, half a pitch along: the phases of a
        # hexagonal tray read with a step that perspective shortens at the first two clicks (its
        # error grows along the row) fit a small free shear better than the half-pitch shift,
        # and the refit then shrinks the step to put every seed on that shear (pink_lady_tray
        # neighbours: rows 0.81 sides apart, shear 0.15 steps, the step 48 px for a 52-58 px pitch)
        return 0.5, 0.0
    return 0.0, sigma


def _lattice_from(a1: float, s1: float, s2: float, stagger: float, sigma: float) -> PlaneLattice:
    return PlaneLattice(
        np.array([a1, 0.0]), np.array([s1, 0.0]), np.array([sigma * s1, s2]), stagger
    )


def _fills_rows(y: np.ndarray, seeds: np.ndarray, s2: float) -> bool:
    """Whether the seeds' offsets across the rows `y` (N,) (`seeds` (N,) bool marks them) are
    all on rows of spacing `s2` and hold rows a coarser spacing would skip: one seed in a row no
    multiple of 2 and one in a row no multiple of 3 (rows counted from the first seed's). A
    fraction 1/m of the true spacing fits every point as well, the detections too where they
    lie on rims between rows, but puts every clicked product in every m-th row."""
    t = (y[seeds] - y[seeds][0]) / s2
    k = np.round(t).astype(int)
    if np.any(np.abs(t - k) >= 0.25):
        return False
    return all(bool(np.any(k % m != 0)) for m in (2, 3))


def second_axis(
    xy: np.ndarray,
    w: np.ndarray,
    s1: float,
    a1: float,
    fp_v: float,
    gap: float,
    ev: Evidence,
    frame: _Frame,
    deadline: Deadline | None = None,
) -> tuple[PlaneLattice, str]:
    """The lattice with the row spacing and row shift chosen from the points and the scan."""
    lo, hi = ROW_SPACING_MIN * fp_v, PERIOD_RANGE[1] * fp_v
    cands = period_candidates(xy[:, 1], (lo, hi), w, keep=PERIOD_KEEP)[:MAX_CANDIDATES]
    if len(cands) and not bool(np.any(np.isfinite(ev.depth_match))):
        short = period_candidates(xy[:, 1], (FORESHORTENED_MIN * fp_v, lo), w, keep=PERIOD_KEEP)
        cands += [c for c in short[:MAX_CANDIDATES] if _fills_rows(xy[:, 1], w >= 2, c[0])]
    options = []
    handicap: list[float] = []  # share of its box's nodes an option must win by
    for s2, _ in cands:
        side = min(fp_v, s1 - gap)  # s1 - gap: the footprint along e1, or the step if shorter
        stagger, sigma = _shift_model(xy, w, s1, a1, s2, side)
        options.append((s2, _lattice_from(a1, s1, s2, stagger, sigma)))
        handicap.append(0.0)
        # (rows closer than PACKED sides hold no products unshifted: no rectangle is offered)
        if stagger != 0.0 and s2 >= PACKED * side:
            # the row phases chose hexagonal packing: every other row half a pitch along. The
            # phases are the seeds' and the detections' offsets along the row, and a detection
            # (a template peak) on the rim or wall between two products sits exactly half a
            # pitch off: a rectangular 12-well plate whose first well's patch also matches the
            # rims between wells came out hexagonal, with every suggestion of its middle row
            # between two wells. The rectangular packing is asked of the scan as well, and wins
            # only by a clear margin (an oblique shift is left to the phases: it is what a
            # slanted view gives, and the scan's nodes drift there)
            options.append((s2, _lattice_from(a1, s1, s2, 0.0, 0.0)))
            handicap.append(RECT_MARGIN)
    source = "seeds" if options else "prior"
    if not options:  # one row only: try the packings the size allows on both sides, ask the scan
        tight = fp_v + gap
        for s2, stagger in (
            (tight, 0.0),
            (np.sqrt(max(tight**2 - (0.5 * s1) ** 2, 0.0)) or tight, 0.5),
        ):
            if s2 >= lo:
                options.append((s2, _lattice_from(a1, s1, s2, stagger, 0.0)))
                handicap.append(0.0)
    scores, votes = [], []
    for (_, lat), margin in zip(options, handicap, strict=True):
        if deadline is not None:
            deadline.check("the row spacing")
        ij = lat.cells(xy)
        j_lo, j_hi = ij[:, 1].min() - (source == "prior"), ij[:, 1].max() + (source == "prior")
        i_lo, i_hi = ij[:, 0].min(), ij[:, 0].max()
        if (i_hi - i_lo + 1) * (j_hi - j_lo + 1) > MAX_SITES:
            scores.append(-np.inf)
            votes.append(0.0)
            continue
        box = np.array([(i, j) for i in range(i_lo, i_hi + 1) for j in range(j_lo, j_hi + 1)])
        # each node's neighbour one row down (one row up for the lowest row)
        below = box - np.where(box[:, 1:] == j_lo, -1, 1) * np.array([[0, 1]])
        scores.append(_score(ev, frame, lat.at(box)) - margin * len(box))
        votes.append(_repeat_vote(ev, frame, lat.at(box), lat.at(below)))
    total = [sc + v for sc, v in zip(scores, votes, strict=True)]
    best = max(total)
    ok = [k for k, sc in enumerate(total) if sc >= best - 1e-9]
    # a tie: rectangular before staggered, then the largest row spacing
    k = min(ok, key=lambda k: (options[k][1].stagger != 0.0, -options[k][0]))
    lat = options[k][1]
    if not bool(np.any(np.isfinite(ev.depth_match))) and _one_row(xy[w >= 2, 1], fp_v):
        short = period_candidates(xy[:, 1], (FORESHORTENED_MIN * fp_v, lo), w, keep=PERIOD_KEEP)
        lat = _foreshortened_rows(
            lat, [c[0] for c in short[:MAX_CANDIDATES]], xy[w >= 2], ev, frame
        )
    return lat, source


def _one_row(y_seeds: np.ndarray, fp_v: float) -> bool:
    """Whether every seed's offset across the rows, `y_seeds` (N,), lies in the first seed's row
    (the row band of `_estimate`, 0.35 footprints `fp_v`)."""
    return bool(np.all(np.abs(y_seeds) < 0.35 * fp_v))


def _near_rows(lat: PlaneLattice, xy_seeds: np.ndarray, side: int) -> np.ndarray:
    """Cells (K, 2) of the `NEAR_ROWS` rows next to the seeds' row on one `side` (+1 or -1), over
    the seeds' span along it (`xy_seeds` (N, 2), plane points, all in row 0)."""
    i = lat.cells(xy_seeds)[:, 0]
    return np.array(
        [(a, side * b) for a in range(i.min(), i.max() + 1) for b in range(1, NEAR_ROWS + 1)]
    )


def _near_score(lat: PlaneLattice, xy_seeds: np.ndarray, ev: Evidence, frame: _Frame) -> float:
    """`_centred` over the rows next to the clicked row (`_near_rows`), on the side where it is
    higher: a clicked row at the array's edge has no products on its other side."""
    return max(_centred(lat.at(_near_rows(lat, xy_seeds, side)), ev, frame) for side in (1, -1))


def _foreshortened_rows(
    lat: PlaneLattice, spacings: list[float], xy_seeds: np.ndarray, ev: Evidence, frame: _Frame
) -> PlaneLattice:
    """The lattice `lat`, or a hexagonal one at a row spacing of `spacings` (metres, below the
    floor) where that one puts more of the rows next to the clicked row on product centres
    (`_centred` over `_near_rows`). One clicked row shows no spacing across the rows, and no
    seed fills the rows a foreshortened spacing needs (`_fills_rows`); the detections farther
    down the tray, where an oblique view widens the rows, give the candidates, and the rows next
    to the clicked one tell them apart. `xy_seeds` (N, 2) plane points, all in row 0."""
    best, best_score = lat, max(_near_score(lat, xy_seeds, ev, frame), 0.0)
    for s2 in spacings:
        hexa = _lattice_from(float(lat.o[0]), float(lat.A1[0]), s2, 0.5, 0.0)
        score = _near_score(hexa, xy_seeds, ev, frame)
        if score > best_score:
            best, best_score = hexa, score
    return best


# -- refinement, extent, suggestions ---------------------------------------------------------------


def refine(lat: PlaneLattice, xy: np.ndarray, w: np.ndarray, fixed: bool) -> PlaneLattice:
    """Least-squares lattice over points `xy` (N, 2) at their integer cells (directions kept if `fixed`)."""
    ij = lat.cells(xy)
    near = np.linalg.norm(lat.at(ij) - xy, axis=1) < 0.3 * min(
        np.linalg.norm(lat.A1), np.linalg.norm(lat.A2)
    )
    ij, xy, w = ij[near], xy[near], w[near]
    if len(np.unique(ij[:, 0])) < 2 and len(np.unique(ij[:, 1])) < 2:
        return lat
    dirs = np.stack([lat.A1 / np.linalg.norm(lat.A1), lat.A2 / np.linalg.norm(lat.A2)])
    free = not fixed and len(np.unique(ij[:, 0])) >= 2 and len(np.unique(ij[:, 1])) >= 2
    if free:
        o, A1, A2 = fit_lattice_2d(xy, ij, lat.stagger, w)
    elif (
        len(np.unique(ij[:, 1])) >= 2
        and len(np.unique(ij[:, 0] + lat.stagger * (ij[:, 1] % 2))) >= 2
    ):
        o, A1, A2 = fit_lattice_2d(xy, ij, lat.stagger, w, directions=dirs)
    else:
        return lat
    out = PlaneLattice(o, A1, A2, lat.stagger)
    if abs(A1[0] * A2[1] - A1[1] * A2[0]) < 0.3 * np.linalg.norm(A1) * np.linalg.norm(A2):
        return lat  # a degenerate fit (nearly parallel vectors): keep the estimate
    return out


def initial_warp(
    lat: PlaneLattice,
    xy: np.ndarray,
    w: np.ndarray,
    n_seeds: int,
    judge: Callable[[PlaneWarp], float] | None = None,
) -> PlaneWarp:
    """A perspective correction for the lattice from the points (seeds first, then detections;
    (N, 2) with weights (N,)): the homography that puts the most of them on its cells (`fit_warp`),
    the identity unless one puts more there. It starts from the lattice as it is and from the
    seeds' own homographies when
    four or more seeds span two rows and two columns: a seed that lies far between two cells of
    the affine lattice (perspective widens the near rows) is tried at both. `judge` (a warp's
    score on the scan; default none): where no detections back the seeds, four of them are
    fitted exactly by every such assignment, so the points cannot choose among the homographies
    that put the most of them on cells; the scan's evidence there does (ties: the first start)."""
    seeds = xy[:n_seeds]
    starts = []
    for cells in _seed_cell_options(lat, seeds):
        if len(np.unique(cells[:, 0])) >= 2 and len(np.unique(cells[:, 1])) >= 2:
            start = fit_homography(lat.at(cells), seeds)
            if start is not None:
                starts.append(start)
    if judge is None:
        warp, _ = fit_warp(lat, xy, w, starts=[PlaneWarp.identity(), *starts], rounds=4)
    else:
        fits = [fit_warp(lat, xy, w, starts=[s], rounds=4) for s in [PlaneWarp.identity(), *starts]]
        most = max(n for _, n in fits)
        tied = [wp for wp, n in fits if n == most]
        scores = [judge(wp) for wp in tied]
        warp = tied[int(np.argmax(scores))]
    if warp.is_identity or not _warp_smooth(lat, warp, lat.cells(warp.inverse().apply(seeds))):
        return PlaneWarp.identity()
    return warp


def _seed_cell_options(lat: PlaneLattice, seeds: np.ndarray, limit: int = 16) -> list[np.ndarray]:
    """Cell assignments (K, 2) for seeds (K, 2): the nearest cells, and for every seed that lies
    between 0.2 and 0.8 of a step off along an axis (the first seed, the origin, excepted) both
    neighbouring cells on that axis; at most `limit` assignments."""
    c = lat.coords(seeds)
    options: list[list[tuple[int, int]]] = []
    for k, (ci, cj) in enumerate(c):
        each = []
        for ii in _both(ci) if k else [int(np.round(ci))]:
            for jj in _both(cj) if k else [int(np.round(cj))]:
                each.append((ii, jj))
        options.append(each)
    out = [np.array([[int(np.round(ci)), int(np.round(cj))] for ci, cj in c])]
    combos = int(np.prod([len(o) for o in options]))
    if combos <= 1 or combos > limit:
        return out
    for pick in itertools.product(*options):
        out.append(np.array(pick, dtype=int))
    return out


def _both(x: float) -> list[int]:
    f = x - np.floor(x)
    return [int(np.floor(x)), int(np.floor(x)) + 1] if 0.2 <= f <= 0.8 else [int(np.round(x))]


def extent(
    lat: PlaneLattice,
    xy_seeds: np.ndarray,
    ev: Evidence,
    frame: _Frame,
    deadline: Deadline | None = None,
    warp: PlaneWarp | None = None,
) -> tuple[
    np.ndarray, np.ndarray, tuple[int, int, int, int], bool, np.ndarray, np.ndarray, np.ndarray
]:
    """(seed cells (N, 2), occupied cells (K, 2), their index box, whether the scan told anything
    beyond the seeds, the cells' plane points (K, 2), whether each was located on its product
    (K,) bool: a seed, or a site moved onto a localisation peak, and whether each was placed on
    the learned look's centre instead (K,) bool: no template located it, and the learned look
    calls a centre within LEARNED_PLACED footprints of its place). The cells of the seeds' index box that the
    scan does not show empty, then, ring by ring, every neighbouring site (8-connected) the scan
    shows a product on. A new site is looked for where its accepted neighbours put it (their
    located products plus the lattice step), and moved onto the product seen there: the fill
    follows an array that bends or shrinks with perspective, which one affine lattice does not.
    `warp` (default: none) corrects the lattice's points for perspective; where the template
    locates the products it is refitted after every ring on the sites located so far.
    A site whose image is a straight band along a lattice axis (a shelf's edge) is not added,
    and a box cell plain along both (an empty slot's back) is left out (`_on_band`)."""
    warp = PlaneWarp.identity() if warp is None else warp
    ij_seeds = lat.cells(warp.inverse().apply(xy_seeds))
    i0, j0 = ij_seeds.min(axis=0)
    i1, j1 = ij_seeds.max(axis=0)
    pos: dict[tuple[int, int], np.ndarray] = {}
    empty: set[tuple[int, int]] = set()
    one_colour = False  # whether the cells between the seeds are all of the seeds' colours
    if (i1 - i0 + 1) * (j1 - j0 + 1) <= MAX_SITES:
        box = np.array([(i, j) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)])
        at = warp.apply(lat.at(box))
        pres, inside = _site_presence(lat, box, ev, frame, at)
        keep = inside & ~(np.isfinite(pres) & (pres < 1.0))
        # where presence cannot tell, a cell past the seeds' outline on an oblique lattice is no
        # cell of the array's own: the index box's acute corners run past a tray's edges
        keep &= ~(~np.isfinite(pres) & _outside_seeds_hull(lat, ij_seeds, box))
        # a cell no template locates is placed by the learned look's centre near it (a tray's
        # rows of unequal pitch); not where the products are told by their shape: the final
        # snap's shape peaks place those, and the look moved a marker or orange onto another
        learned = ev.appearance is not None and ev.appearance.learned is not None
        if ev.shape_ncc is None and learned and np.any(keep):
            free = np.zeros(len(at), dtype=bool)
            free[keep] = ~_onto_products(ev, frame, at[keep], best=True)[1]
            at = _onto_learned(ev, frame, at, free)
        for c, p in zip(box[keep], at[keep], strict=True):
            pos[(int(c[0]), int(c[1]))] = p
        # a cell between the seeds whose image is plain along both axes where every seed's
        # print changes (the shelf's back through an empty slot) holds no product; it still
        # places its neighbours in the fill, as any cell of the box does
        band = keep & _on_band(lat, ev, frame, at, xy_seeds, every=True)
        empty = {(int(c[0]), int(c[1])) for c in box[band]}
        # (a cell the seeds themselves hold says nothing of the colours the clicks left out)
        clicked = {(int(c[0]), int(c[1])) for c in ij_seeds}
        between = keep & ~band & np.array([(int(i), int(j)) not in clicked for i, j in box])
        others = between & ev.off_colour(frame.pixels(at), frame.pixels(xy_seeds))
        one_colour = int(np.sum(between)) >= COLOUR_CELLS and not bool(np.any(others))

    for c, p in zip(ij_seeds, xy_seeds, strict=True):
        pos[(int(c[0]), int(c[1]))] = np.asarray(p, dtype=float)
    located = {(int(c[0]), int(c[1])) for c in ij_seeds}
    placed: set[tuple[int, int]] = set()
    gaps = _gaps_look_empty(lat, warp, ij_seeds, xy_seeds, ev, frame)
    # where the first seed's patch locates the other seeds, it locates every product of the array:
    # a site it does not locate is no product, however much else looks alike there
    # (a share of one other seed is one match: two clicks say nothing of how many products the
    # patch locates; a peach's patch matched its neighbour in the clicked row and 7 of 28 peaches)
    sharp = ev.ncc is not None and len(xy_seeds) > SHARP_SEEDS
    sharp = sharp and float(np.mean(_onto_products(ev, frame, xy_seeds[1:])[1])) >= SHARP_SHARE
    # the rule of the fill past the clicks holds where a template tells this array's products:
    # the seeds' outline (many prints), or the first seed's patch where it matches every seed or
    # where the learned look is fitted beside it (the look then says where a centre is; the
    # patch, of one product's print, need not match every clicked one)
    look = ev.appearance.learned if ev.appearance is not None else None
    learned = look is not None
    # (a look of several groups says "cannot tell" where none of its groups speaks: it does not
    # decide that a site past the clicks holds no product)
    one_look = look is not None and look.groups == 1
    patch_rules = ev.ncc is not None and (
        ev.shape_ncc is not None
        or one_look
        or bool(np.all(ev.outline_matches(frame.pixels(xy_seeds))))
    )
    follow = ev.ncc is not None or (learned and not bool(np.any(np.isfinite(ev.depth_match))))
    accepted = set(pos)
    visited = set(accepted)
    frontier = np.array(sorted(accepted))
    told = False
    for _ in range(MAX_GROW):
        if deadline is not None:
            deadline.check("the array's extent")
        near = (frontier[:, None, :] + _NEIGHBOURS[None]).reshape(-1, 2)
        cand = np.array([c for c in {(int(i), int(j)) for i, j in near} if c not in visited])
        if len(cand) == 0:
            break
        visited.update(map(tuple, cand.tolist()))
        # a flat top face's depth peak is broad: there the lattice alone places the sites; where
        # a template or (on a scan without depth contrast) the learned look places the products,
        # a new site is looked for where the accepted neighbours' products put it
        nominal = warp.apply(lat.at(cand))
        guess = _predicted(lat, warp, cand, pos, located | placed) if follow else nominal
        pres, inside = _site_presence(lat, cand, ev, frame, guess)
        open_ = _unspanned(cand, ij_seeds) & ~np.isfinite(pres)
        if np.any(open_):
            pres[open_] = _repeats_from_accepted(
                pres[open_], cand[open_], guess[open_], pos, ev, frame
            )
        # each new site's product is located by whichever template matches it better
        xy, snapped = _onto_products(ev, frame, guess, best=True)
        # the repetition says a product stands one step on, not where on it: such a site keeps
        # its predicted place and is not "located" (no perspective refit on it)
        by_repeat = open_ & np.isfinite(pres)
        xy[by_repeat], snapped[by_repeat] = guess[by_repeat], False
        # a site no template locates is placed by the learned look's centre near it, so that an
        # array laid by hand (pots, trays of unequal pitch) is followed site by site instead of
        # drifting with the lattice; it is not "located" (the perspective refit stays the template's)
        xy = _onto_learned(ev, frame, xy, ~snapped & ~by_repeat)
        on_look = ~snapped & ~by_repeat
        on_look[on_look] = ev.learned_centre(frame.pixels(xy[on_look]), LEARNED_PLACED)
        told = told or bool(np.any(inside & np.isfinite(pres)))
        ok = inside & np.isfinite(pres) & (pres >= 1.0)
        if ev.ncc is None and ev.appearance is not None and ev.appearance.learned is not None:
            # no template, and depth silent at the site: presence there is the products' look,
            # whose nearest-seed part is a material cue (a white plate's margin is as white as
            # its wells), so a new site must also be a centre of the learned look, as in `_score`
            guv = frame.pixels(guess)
            plain = np.nonzero(ok & ~_depth_tells(ev, guv) & ~by_repeat)[0]
            if len(plain):
                ok[plain] = ev.learned_centre(guv[plain], radius_frac=LEARNED_CENTRE_RADIUS)
        if sharp:  # depth, where it tells, speaks for itself; elsewhere the template must locate
            near = _onto_products(ev, frame, guess, LOCATE_REACH)[1]
            depth = _depth_tells(ev, frame.pixels(guess))
            # beyond the clicks along an axis they do not span, the first seed's patch was cut
            # in the clicked row's light only (a clear plate's wells look otherwise a row on):
            # there a site's product located by an accepted neighbour's own patch counts too
            far = np.nonzero(ok & ~near & ~depth & _unspanned(cand, ij_seeds))[0]
            if len(far):
                like, at = _like_neighbour(cand[far], guess[far], pos, ev, frame)
                xy[far[like]], snapped[far[like]], near[far] = at[like], True, like
                # a site neither locates is looked at again once more of its neighbours are
                # accepted (those in its own row, seen in its own light)
                visited.difference_update(map(tuple, cand[far[~like]].tolist()))
            ok &= near | depth
        past = ok & ~_unspanned(cand, ij_seeds)
        if patch_rules and np.any(past):
            # where a template tells the products, the look alone does not carry the fill past
            # the clicks along an axis they span (unless depth tells there). Where the seeds'
            # outline leads (many prints: it matches the seeds better than the first seed's
            # patch), a site must match it or the first seed's patch: the look is learned on
            # colour and brightness, and a case's clear frame shows the same products lying
            # behind it. Where the first seed's patch leads (the learned look is fitted beside
            # it, or the patch matches every seed), a site must be a centre of the learned look
            # (where it is fitted; else match the patch): the nearest seed's look is a material
            # cue (a shelf's edge or a bottle is as light as a light-blue pack), the patch
            # matches edges and shoulders just above its threshold, and a can's print turns
            # with it. Before, a patch that missed one clicked pack (its print seen otherwise)
            # left presence alone in charge, and the fill ran over the whole shelf.
            # A footprint that runs off the image has no template window: there the learned
            # look must reach its half-way mark within the seeds' reach (`cut_unseen`).
            # Along an axis the clicks do not span (one clicked row says nothing about how many
            # rows there are) the look still carries it: a tray's cells, whose contents vary,
            # do not all match
            at = frame.pixels(xy[past])
            if ev.shape_ncc is None and learned:
                held = ev.learned_centre(at, radius_frac=LEARNED_CENTRE_RADIUS)
            else:  # the outline leads, or no learned look is fitted: the templates decide
                held = ev.outline_matches(at, cut_counts=False)
            held |= ev.cut_unseen(at, radius_frac=LEARNED_CENTRE_RADIUS)
            held |= _depth_tells(ev, at)
            ok[past] = held
        if np.any(ok):
            ok[ok] = ~_on_band(lat, ev, frame, xy[ok], xy_seeds)
        beyond = np.nonzero(ok & ~_unspanned(cand, ij_seeds))[0]
        if one_colour and len(beyond):
            # the cells between the clicks show the array's colours: where all are the seeds'
            # own, a site beyond the clicks of another colour is a product of another kind
            # beside the array (a pack of another brand on the shelf), not a flavour of this one
            at = frame.pixels(xy[beyond])
            ok[beyond] = ~(ev.off_colour(at, frame.pixels(xy_seeds)) & ~_depth_tells(ev, at))
        if np.any(gaps) and np.any(ok):
            ok[ok] = _gaps_clear(cand[ok], xy[ok], pos, ev, frame, gaps)
        new = cand[ok]
        if len(new) == 0:
            break
        if len(accepted) + len(new) > MAX_SITES:
            logger.info("extent: stopped at %d sites", MAX_SITES)
            break
        for c, p, hit, seen in zip(new, xy[ok], snapped[ok], on_look[ok], strict=True):
            pos[(int(c[0]), int(c[1]))] = p
            if hit:
                located.add((int(c[0]), int(c[1])))
            elif seen:
                placed.add((int(c[0]), int(c[1])))
        accepted.update(map(tuple, new.tolist()))
        frontier = new
        if ev.ncc is not None:
            warp = _refit_warp(lat, warp, located, pos)
    seeds = {(int(c[0]), int(c[1])) for c in ij_seeds}
    cells = np.array(sorted(accepted - (empty - seeds)), dtype=int)
    box_out = (
        int(cells[:, 0].min()),
        int(cells[:, 0].max()),
        int(cells[:, 1].min()),
        int(cells[:, 1].max()),
    )
    points = np.array([pos[(int(i), int(j))] for i, j in cells])
    on_product = np.array([(int(i), int(j)) in located for i, j in cells], dtype=bool)
    on_look = np.array([(int(i), int(j)) in placed for i, j in cells], dtype=bool)
    return ij_seeds, cells, box_out, told, points, on_product, on_look


def _outside_seeds_hull(lat: PlaneLattice, ij_seeds: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(K,) bool: lattice `cells` (K, 2) more than HULL_SLACK steps outside the convex hull of the
    seeds' cells `ij_seeds` (N, 2), on a lattice whose index box is no rectangle (axes off
    perpendicular by more than OBLIQUE_COS, or rows staggered) and only where the seeds' hull has
    HULL_CORNERS corners at least (a triangle or a line is no array's outline: all False)."""
    out = np.zeros(len(cells), dtype=bool)
    cos = float(np.dot(lat.A1, lat.A2) / (np.linalg.norm(lat.A1) * np.linalg.norm(lat.A2)))
    if abs(cos) < OBLIQUE_COS and lat.stagger == 0 or len(cells) == 0:
        return out
    step = lat.min_step
    hull = cv2.convexHull((lat.at(ij_seeds) / step).astype(np.float32))
    if len(hull) < HULL_CORNERS or cv2.contourArea(hull) < 0.5:
        return out
    q = lat.at(cells) / step
    d = np.array([cv2.pointPolygonTest(hull, (float(a), float(b)), True) for a, b in q])
    return d < -HULL_SLACK


def _onto_learned(ev: Evidence, frame: _Frame, xy: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Plane points (K, 2) with those marked `free` (K,) bool (no template located them) moved
    onto the learned look's centre within LEARNED_REACH footprints (`Evidence.locate_learned`);
    a copy, the input is left as it is."""
    out = np.array(xy, dtype=float, copy=True)
    if not np.any(free) or ev.appearance is None or ev.appearance.learned is None:
        return out
    moved, on = ev.locate_learned(frame.pixels(out[free]), LEARNED_REACH)
    back = frame.from_pixels(moved[on])
    idx = np.nonzero(free)[0][on]
    fine = np.all(np.isfinite(back), axis=1)
    out[idx[fine]] = back[fine]
    return out


def _unspanned(cand: np.ndarray, ij_seeds: np.ndarray) -> np.ndarray:
    """(K,) bool: whether cells `cand` (K, 2) lie within the seeds' index range along every axis
    the seeds span (two distinct indices or more), i.e. beyond it only along an axis they do not
    span (one row of clicks says nothing about how many rows there are)."""
    out = np.ones(len(cand), dtype=bool)
    for k in (0, 1):
        lo, hi = ij_seeds[:, k].min(), ij_seeds[:, k].max()
        if hi > lo:
            out &= (cand[:, k] >= lo) & (cand[:, k] <= hi)
    return out


def _like_neighbour(
    cand: np.ndarray, xy: np.ndarray, pos: dict, ev: Evidence, frame: _Frame
) -> tuple[np.ndarray, np.ndarray]:
    """Whether the product near each new site `cand` (K, 2) at plane points `xy` (K, 2) looks like
    the product of one of its accepted 4-neighbours (at `pos`): that neighbour's own patch has a
    distinct peak within LOCATE_REACH footprints (NCC >= NEIGHBOUR_NCC) farther than
    DUPLICATE_FRACTION footprints from every accepted product ((K,) bool), and where (K, 2)."""
    owner, src, dst = [], [], []
    for k, (i, j) in enumerate(cand):
        for a, b in _FOUR:
            nb = (int(i + a), int(j + b))
            if nb in pos:
                owner.append(k)
                src.append(pos[nb])
                dst.append(xy[k])
    out, at = np.zeros(len(cand), dtype=bool), np.array(xy, dtype=float, copy=True)
    if not owner:
        return out, at
    uv, ncc = ev.patch_match(frame.pixels(np.array(src)), frame.pixels(np.array(dst)), LOCATE_REACH)
    seen = frame.from_pixels(uv)
    taken = frame.pixels(np.array(list(pos.values())))
    gap = np.linalg.norm(uv[:, None, :] - taken[None], axis=2).min(axis=1)
    apart = gap > DUPLICATE_FRACTION * ev.footprint_px * ev.factor
    good = (np.nan_to_num(ncc, nan=-1.0) >= NEIGHBOUR_NCC) & apart
    good &= np.all(np.isfinite(seen), axis=1)
    for n in np.argsort(-np.nan_to_num(ncc, nan=-1.0)):
        k = owner[n]
        if good[n] and not out[k]:
            out[k], at[k] = True, seen[n]
    return out, at


def _repeats_from_accepted(
    pres: np.ndarray, cand: np.ndarray, xy: np.ndarray, pos: dict, ev: Evidence, frame: _Frame
) -> np.ndarray:
    """Presence (K,) at new sites `cand` (K, 2) at plane points `xy` (K, 2) where the scan told,
    else the best repetition of the image from an accepted 4-neighbour (else 8-neighbour), at
    `pos`, to the site: the array goes on where it looks the way it does one step back."""
    unknown = np.nonzero(~np.isfinite(pres))[0]
    if len(unknown) == 0:
        return pres
    owner, src, dst = [], [], []
    for k in unknown:
        i, j = int(cand[k, 0]), int(cand[k, 1])
        nbs = [(i + a, j + b) for a, b in _NEIGHBOURS if (i + a, j + b) in pos]
        four = [c for c in nbs if c[0] == i or c[1] == j]
        for c in four or nbs:
            owner.append(k)
            src.append(pos[c])
            dst.append(xy[k])
    out = pres.copy()
    if not owner:
        return out
    step, half = ev.repetition_ncc(frame.pixels(np.array(src)), frame.pixels(np.array(dst)))
    known = np.isfinite(step) & np.isfinite(half)
    if not np.any(known):
        return out
    # the ring's pairs decide together (their mean correlations: a plant or a label varying
    # from cell to cell averages out), and a site whose own pairs all break does not continue it
    ring = repeat_value(np.array([step[known].mean()]), np.array([half[known].mean()]))[0]
    if not ring >= 1.0:
        return out
    owner_a = np.array(owner)
    breaks = np.isfinite(step) & (step < REPEAT_NCC)
    told = np.bincount(owner_a, weights=known, minlength=len(pres)) > 0
    broken = np.bincount(owner_a, weights=breaks, minlength=len(pres)) >= np.bincount(
        owner_a, weights=known, minlength=len(pres)
    )
    out[told & ~broken & ~np.isfinite(pres)] = ring
    return out


def _on_band(
    lat: PlaneLattice,
    ev: Evidence,
    frame: _Frame,
    xy: np.ndarray,
    xy_seeds: np.ndarray,
    every: bool = False,
) -> np.ndarray:
    """(K,) bool: new sites at plane points `xy` (K, 2) whose image is a straight band along
    one of the lattice's axes (`Evidence.banded`: a shelf's edge, a rail), where depth does not
    tell there (a top face is a product whatever its print). every: plain along both axes (a
    hole, `Evidence.banded`)."""
    uv = frame.pixels(xy)
    o = frame.pixels(xy_seeds[:1])
    dirs = np.vstack([frame.pixels(xy_seeds[:1] + a) - o for a in (lat.A1, lat.A2)])
    dirs /= np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-9)
    return ev.banded(uv, dirs, frame.pixels(xy_seeds), every) & ~_depth_tells(ev, uv)


def _depth_tells(ev: Evidence, uv: np.ndarray) -> np.ndarray:
    """(K,) bool: whether depth has contrast at pixels `uv` (K, 2) (its matched filter is known)."""
    s, ok = ev.small_pixels(uv)
    out = np.zeros(len(s), dtype=bool)
    out[ok] = np.isfinite(ev.depth_match[s[ok, 1], s[ok, 0]])
    return out


_FOUR = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)])


def _gaps_look_empty(lat, warp, ij_seeds, xy_seeds, ev: Evidence, frame: _Frame) -> np.ndarray:
    """(2,) bool per lattice axis: whether the scan shows no product half a step from the seeds
    along it (the gap between two neighbouring products, loosely laid: table between peas, floor
    between cases): at least 2 such points tell and 3 in 4 of those show none."""
    out = np.zeros(2, dtype=bool)
    for axis in (0, 1):
        dirs = _FOUR[_FOUR[:, axis] != 0]
        mids = [
            0.5 * (p + warp.apply(lat.at(c[None] + d[None]))[0])
            for c, p in zip(ij_seeds, xy_seeds, strict=True)
            for d in dirs
        ]
        pres = _midpoint_presence(np.array(mids), ev, frame)
        known = np.isfinite(pres)
        out[axis] = bool(known.sum() >= 2 and np.mean(pres[known] < 1.0) >= 0.75)
    return out


def _gaps_clear(
    cand: np.ndarray, xy: np.ndarray, pos: dict, ev: Evidence, frame: _Frame, axes: np.ndarray
) -> np.ndarray:
    """(K,) bool: for new sites `cand` (K, 2) at plane points `xy` (K, 2), whether the gaps to
    their accepted neighbours along the `axes` (2,) bool whose gaps look empty at the seeds mostly
    show no product too. A pile of lookalikes next to the array has products in its gaps."""
    out = np.ones(len(cand), dtype=bool)
    dirs = _FOUR[axes[np.abs(_FOUR[:, 1])]]
    owner, mids = [], []
    for k, (i, j) in enumerate(cand):
        for a, b in dirs:
            nb = (int(i + a), int(j + b))
            if nb in pos:
                owner.append(k)
                mids.append(0.5 * (xy[k] + pos[nb]))
    if not mids:
        return out
    owner_a = np.array(owner)
    pres = _midpoint_presence(np.array(mids), ev, frame)
    full = np.bincount(owner_a, weights=np.isfinite(pres) & (pres >= 1.0), minlength=len(cand))
    count = np.bincount(owner_a, minlength=len(cand))
    return ~(full > 0.5 * np.maximum(count, 1)) | (count == 0)


def _midpoint_presence(xy: np.ndarray, ev: Evidence, frame: _Frame) -> np.ndarray:
    """Presence (N,) at plane points `xy` (N, 2) within 0.15 footprints, from the image alone
    (NaN: cannot tell, and where depth has contrast: its top face may run on between products
    (tilt, holes filled), and a heap of lookalikes is a matter of the image)."""
    if len(xy) == 0:
        return np.zeros(0)
    uv = frame.pixels(xy)
    H, W = frame.shape
    inside = np.all(np.isfinite(uv), axis=1) & (uv[:, 0] >= 0) & (uv[:, 0] < W)
    inside &= (uv[:, 1] >= 0) & (uv[:, 1] < H)
    out = np.full(len(xy), np.nan)
    inside &= ~_depth_tells(ev, uv)
    if np.any(inside):
        out[inside] = ev.presence(uv[inside], radius_frac=0.15, material=True)
    return out


def _refit_warp(lat: PlaneLattice, warp: PlaneWarp, located: set, pos: dict) -> PlaneWarp:
    """The perspective correction refitted on the located sites (their cells and where their
    products were seen) when that fits them better than `warp` does, else `warp`."""
    cells = np.array(sorted(located), dtype=int)
    nominal = lat.at(cells)
    if len(cells) < 6 or len(np.unique(cells[:, 0])) < 2 or len(np.unique(cells[:, 1])) < 2:
        return warp
    seen = np.array([pos[(int(i), int(j))] for i, j in cells])
    new = fit_homography(nominal, seen)
    if new is None:
        return warp
    err_new = np.linalg.norm(new.apply(nominal) - seen, axis=1).mean()
    err_old = np.linalg.norm(warp.apply(nominal) - seen, axis=1).mean()
    if err_new >= err_old or err_new > 0.2 * lat.min_step or not _warp_smooth(lat, new, cells):
        return warp
    return new


def _warp_smooth(lat: PlaneLattice, warp: PlaneWarp, cells: np.ndarray) -> bool:
    """Whether `warp` keeps both lattice steps within WARP_SCALE of their length at and one ring
    around `cells` (K, 2), and changes each lattice vector's length from one cell to the next by
    at most WARP_RATE: perspective changes the pitch slowly; a fit that shrinks or stretches it
    more, or faster, is extrapolating a wrong set of sites."""
    ring = np.unique((cells[:, None, :] + _NEIGHBOURS[None]).reshape(-1, 2), axis=0)
    nominal = lat.at(ring)
    here = warp.apply(nominal)
    for step, vec in ((np.array([1, 0]), lat.A1), (np.array([0, 1]), lat.A2)):
        d = np.linalg.norm(warp.apply(lat.at(ring + step)) - here, axis=1)
        ratio = d / np.linalg.norm(lat.at(step[None])[0] - lat.at(np.zeros((1, 2)))[0])
        one, two = warp.apply(nominal + vec), warp.apply(nominal + 2 * vec)
        rate = np.linalg.norm(two - one, axis=1) / np.linalg.norm(one - here, axis=1)
        if (
            not np.all(np.isfinite(ratio))
            or not np.all(np.isfinite(rate))
            or ratio.min() < 1 / WARP_SCALE
            or ratio.max() > WARP_SCALE
            or rate.min() < 1 / WARP_RATE
            or rate.max() > WARP_RATE
        ):
            return False
    return True


def _predicted(
    lat: PlaneLattice,
    warp: PlaneWarp,
    cand: np.ndarray,
    pos: dict,
    found: set[tuple[int, int]] | None = None,
) -> np.ndarray:
    """Plane points (K, 2) for cells `cand` (K, 2): the mean over their accepted 4-neighbours (else
    8-neighbours) of the neighbour's point plus the step to the cell: the (warped) lattice's offset
    between the two cells, or, where the neighbour and its own neighbour on the far side are both
    in `found` (cells located on their products), the step between those two products, when it is
    within WARP_SCALE of the lattice's (the pitch where the fill is: perspective widens it towards
    the camera, and a tray's pitch varies more than one homography follows)."""
    here = warp.apply(lat.at(cand))
    out = here.copy()
    nbs = (cand[:, None, :] + _NEIGHBOURS[None]).reshape(len(cand), len(_NEIGHBOURS), 2)
    there = warp.apply(lat.at(nbs.reshape(-1, 2))).reshape(len(cand), len(_NEIGHBOURS), 2)
    four = _NEIGHBOURS.min(axis=1) * _NEIGHBOURS.max(axis=1) == 0
    found = set() if found is None else found
    for k in range(len(cand)):
        have = np.array([(int(a), int(b)) in pos for a, b in nbs[k]])
        use = have & four if np.any(have & four) else have
        if not np.any(use):
            continue
        guesses = []
        for (a, b), at in zip(nbs[k][use], there[k][use], strict=True):
            nb = (int(a), int(b))
            step = here[k] - at
            back = (2 * nb[0] - int(cand[k, 0]), 2 * nb[1] - int(cand[k, 1]))
            if nb in found and back in found:
                seen = pos[nb] - pos[back]
                ratio = np.linalg.norm(seen) / max(float(np.linalg.norm(step)), 1e-12)
                if 1 / WARP_SCALE <= ratio <= WARP_SCALE:
                    step = seen
            guesses.append(pos[nb] + step)
        out[k] = np.mean(guesses, axis=0)
    # drift from the lattice stays bounded, so that one wrong snap cannot lead the fill astray
    limit = DRIFT_MAX * min(np.linalg.norm(lat.A1), np.linalg.norm(lat.A2))
    drift = out - here
    norm = np.linalg.norm(drift, axis=1)
    scale = np.minimum(1.0, limit / np.maximum(norm, 1e-12))
    return here + drift * scale[:, None]


def _onto_products(
    ev: Evidence, frame: _Frame, xy: np.ndarray, radius_frac: float = 0.18, best: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Plane points (K, 2) moved onto a distinct product centre seen within `radius_frac`
    footprints, and whether each was (K,) bool."""
    uv = frame.pixels(xy)
    moved, peak = ev.locate_best(uv, radius_frac) if best else ev.locate(uv, radius_frac)
    good = np.isfinite(peak) & (peak >= SNAP_LOCAL)
    hit = np.zeros(len(xy), dtype=bool)
    if not np.any(good):
        return xy, hit
    out = xy.copy()
    back = frame.from_pixels(moved[good])
    fine = np.all(np.isfinite(back), axis=1)
    idx = np.nonzero(good)[0][fine]
    out[idx] = back[fine]
    hit[idx] = True
    return out, hit


_NEIGHBOURS = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0)])


def _site_presence(
    lat: PlaneLattice, cells: np.ndarray, ev: Evidence, frame: _Frame, xy: np.ndarray | None = None
):
    """Presence (K,) at lattice cells (K, 2) (or at plane points `xy` (K, 2) found for them) and
    whether each projects inside the scan (K,)."""
    uv = frame.pixels(lat.at(cells) if xy is None else xy)
    H, W = frame.shape
    inside = (
        np.all(np.isfinite(uv), axis=1)
        & (uv[:, 0] >= 0)
        & (uv[:, 0] < W)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] < H)
    )
    pres = np.full(len(cells), np.nan)
    if np.any(inside):
        pres[inside] = ev.presence(uv[inside], radius_frac=0.25, peaked=True)
    return pres, inside


def _to_grid(lat: PlaneLattice, box, frame: _Frame, yaw: float, size) -> Grid:
    i0, i1, j0, j1 = box
    stagger = lat.stagger if j0 % 2 == 0 else -lat.stagger
    origin2 = lat.at(np.array([[i0, j0]]))[0]
    A1, A2 = lat.A1 @ frame.basis, lat.A2 @ frame.basis
    return Grid(
        origin=frame.to3(origin2)[0],
        axes=np.stack([A1 / np.linalg.norm(A1), A2 / np.linalg.norm(A2)]),
        steps=np.array([np.linalg.norm(A1), np.linalg.norm(A2)]),
        counts=(i1 - i0 + 1, j1 - j0 + 1),
        plane=frame.plane,
        stagger=stagger,
        yaw=yaw,
        object_size=tuple(size),
        method="ours",
    )


def snap_cells(
    grid: Grid,
    ev: Evidence | None,
    camera: CameraModel,
    keep: np.ndarray | None = None,
    cells: np.ndarray | None = None,
    clicks: np.ndarray | None = None,
    start: np.ndarray | None = None,
    located: np.ndarray | None = None,
    placed: np.ndarray | None = None,
):
    """Cells (K, 2), their pixels (K, 2) moved onto the product seen, and presence (K,).

    start : (K, 2) pixels to start from, one per cell of `cells` (default: the grid's projections).

    located : (K,) bool, with `start`: the cells whose start the fill already moved onto their
    product's localisation peak. Where depth tells there, such a cell stays: the localisation is
    half depth's broad top-face peak, and the wider search of the final snap finds the print or
    label on the same top face (a case's barcode) as often as anything better. (Where the
    template alone locates, its sharp peak within the wider search is the better one.)

    placed : (K,) bool, with `start`: the cells the fill placed on the learned look's centre (no
    template located them). Such a cell stays: the wider search would take it to a template peak,
    and a template that did not locate the product in the fill's narrower search peaks on a part
    of it that resembles the first seed's print (a peach's blush), or on its neighbour.

    cells : (K, 2) the grid's cells to consider (default: every cell of its box). Cells where the scan
    shows no product are dropped, except those listed in `keep` (M, 2) (the seeds). A suggestion moves
    at most SNAP_MAX of the footprint (SNAP_MAX_TEMPLATE with a template); with `clicks` (M, 2) (the seeds' pixels, one per `keep` cell)
    a seed's suggestion starts at the click and stays within SEED_SNAP of it.
    """
    ij = grid.indices() if cells is None else np.asarray(cells, dtype=int).reshape(-1, 2)
    if start is None:
        uv = camera.project_world(grid.positions(ij))
    else:
        uv = np.array(start, dtype=float).reshape(-1, 2)
    keep = np.zeros((0, 2), int) if keep is None else np.asarray(keep, dtype=int).reshape(-1, 2)
    row_of = {(int(i), int(j)): n for n, (i, j) in enumerate(keep)}
    seed_row = np.array([row_of.get((int(i), int(j)), -1) for i, j in ij], dtype=int)
    if clicks is not None:
        clicks = np.asarray(clicks, dtype=float).reshape(-1, 2)
        uv[seed_row >= 0] = clicks[seed_row[seed_row >= 0]]
    if ev is None:
        return ij, uv, np.full(len(ij), np.nan)
    pres = ev.presence(uv, radius_frac=0.25)
    fp = min(grid.object_size[:2]) if grid.object_size else 0.9 * min(grid.steps)
    # a flat top face's depth peak is broad, a template's is sharp: that one may pull further
    reach = SNAP_MAX if ev.ncc is None else SNAP_MAX_TEMPLATE
    radius = min(0.3 * min(grid.steps), reach * fp) / fp
    moved, score = ev.locate_best(uv, radius)
    good = np.nan_to_num(score, nan=-1.0) >= (SNAP_NCC if ev.ncc is not None else SNAP_DEPTH)
    if clicks is not None and np.any(seed_row >= 0):
        moved = _limit_seed_moves(grid, camera, uv, moved, seed_row >= 0)
    if located is not None and start is not None:
        stay = np.asarray(located, dtype=bool) & (seed_row < 0) & _depth_tells(ev, uv)
        good &= ~stay
    if placed is not None and start is not None:
        good &= ~(np.asarray(placed, dtype=bool) & (seed_row < 0))
    uv = np.where(good[:, None], moved, uv)
    seen = ~(np.isfinite(pres) & (pres < 1.0)) | (seed_row >= 0)
    if start is not None:  # the fill's own sites (a grid the UI edited keeps every cell)
        seen &= ~_duplicates(grid, camera, uv, pres, seed_row >= 0, seen)
    return ij[seen], uv[seen], pres[seen]


def _duplicates(
    grid: Grid,
    camera: CameraModel,
    uv: np.ndarray,
    pres: np.ndarray,
    is_seed: np.ndarray,
    alive: np.ndarray,
) -> np.ndarray:
    """(K,) bool: the suggestions at pixels `uv` (K, 2) among those `alive` (K,) bool that lie on
    the pick face within DUPLICATE_FRACTION of the smaller footprint side of one kept before
    them (the seeds first, then by presence `pres` (K,), highest first): one product, reached
    from two cells (two sites snapped onto one peach, or a site placed on its neighbour's
    centre). A seed is never one."""
    out = np.zeros(len(uv), dtype=bool)
    if len(uv) < 2:
        return out
    origin, dirs = camera.rays_world(uv)
    p = grid.plane.intersect(origin, dirs)
    fp = min(grid.object_size[:2]) if grid.object_size else 0.9 * min(grid.steps)
    limit = DUPLICATE_FRACTION * fp
    kept: list[int] = []
    for k in np.lexsort((-np.nan_to_num(pres, nan=-1.0), ~np.asarray(is_seed, dtype=bool))):
        if not alive[k] or not np.all(np.isfinite(p[k])):
            continue
        if kept and not is_seed[k] and np.linalg.norm(p[kept] - p[k], axis=1).min() < limit:
            out[k] = True
            continue
        kept.append(int(k))
    return out


def _limit_seed_moves(grid: Grid, camera: CameraModel, uv, moved, is_seed) -> np.ndarray:
    """`moved` (N, 2) with the seeds' rows pulled back to within SEED_SNAP (on the plane) of `uv`."""
    out = moved.copy()
    o, d0 = camera.rays_world(uv[is_seed])
    _, d1 = camera.rays_world(moved[is_seed])
    p0, p1 = grid.plane.intersect(o, d0), grid.plane.intersect(o, d1)
    dist = np.linalg.norm(p1 - p0, axis=1)
    scale = np.where(dist > SEED_SNAP, SEED_SNAP / np.maximum(dist, 1e-12), 1.0)
    scale = np.where(np.isfinite(scale), scale, 0.0)
    out[is_seed] = uv[is_seed] + scale[:, None] * (moved[is_seed] - uv[is_seed])
    return out


def suggest_ours(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    seeds: np.ndarray,
    object_size: tuple[float, float, float] | None,
    snap: bool = True,
    previous: Grid | None = None,
    time_budget: float | None = TIME_BUDGET,
) -> GridResult:
    """Our method on checked inputs (see the module docstring). time_budget : seconds, or None.

    Without depth, where the sites located on the camera-facing plane show it tilted
    (`plane_tilt`), the method runs again on the tilted plane, and that result is kept where it
    locates more products (and there is time left for it)."""
    deadline = Deadline(time_budget)
    result, located, normal = _suggest_on(
        rgb, depth_m, camera, seeds, object_size, snap, previous, deadline, None
    )
    if normal is None:
        return result
    try:
        again, more, _ = _suggest_on(
            rgb, depth_m, camera, seeds, object_size, snap, previous, deadline, normal
        )
    except GridBudgetError:  # the second run is a refinement: out of time, the first one stands
        logger.info("tilted plane: no time left for the second run")
        return result
    return again if more > located else result


def _suggest_on(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    seeds: np.ndarray,
    object_size: tuple[float, float, float] | None,
    snap: bool,
    previous: Grid | None,
    deadline: Deadline,
    tilt: np.ndarray | None,
) -> tuple[GridResult, int, np.ndarray | None]:
    """One run of the method: its result, how many sites it located on their products (placed
    on a template's peak or the learned look's centre), and, on a scan without depth and a
    camera-facing plane (`tilt` None), the tilted pick face's world normal (3,) the located sites
    show, else None. `tilt` : the pick face's world normal (3,) where depth is missing (through
    the first seed's point on the posed plane), or None for the posed plane."""
    uv = seeds[:, :2]
    warnings: list[str] = []
    notice = None
    size0 = object_size or (previous.object_size if previous is not None else None)
    if has_depth_near(depth_m, uv):
        ppm = pixels_per_metre(camera, typical_depth(depth_m, camera, uv))
        half = WINDOW_FRACTION * min(size0[:2]) * ppm if size0 else 10.0
        plane = ours_plane(depth_m, camera, uv, half)
        pts = seeds_on_plane(camera, plane, uv)
    else:
        if size0 is None:
            raise ObjectSizeError(
                "object: the scan has no depth at the seeds, so the product's size (width, length, "
                "height) is needed to place the pick face; give it or name the product"
            )
        plane = pose_plane(camera, size0[2])
        if tilt is not None:
            plane = tilted_plane(camera, plane, uv[0], tilt)
        pts = seeds_on_plane(camera, plane, uv)
        z = (pts - camera.T_world_camera[:3, 3]) @ camera.T_world_camera[:3, 2]
        ppm = pixels_per_metre(camera, float(np.median(z)))
        notice = NO_DEPTH
    size = size0
    if size is None:
        measured = measure_size(depth_m, camera, plane, uv[0], ppm)
        size = measured or infer_size(pts)
        how = "measured on the first seed's top face" if measured else "from the seed spacing"
        warnings.append(
            f"object size unknown: {size[0] * 1000:.0f} x {size[1] * 1000:.0f} mm footprint {how}"
        )
    _check_scale(size, ppm, depth_m.shape)
    _check_duplicates(pts, size)
    u_dir = previous.axes[0] if previous is not None else pts[1] - pts[0]
    frame = _Frame(pts[0], plane.basis(u_dir), plane, camera, depth_m.shape)
    orders = [footprints(frame, float(seeds[0, 2]), size)]
    if abs(size[0] - size[1]) > 0.1 * max(size[:2]):  # the seed's yaw may not follow the width axis
        orders.append(orders[0][::-1])
    tol = float(np.clip(0.3 * size[2], 0.004, 0.015))
    xy_seeds = frame.to2(pts)
    best, look = None, None
    # the evidence and its detections by the box in use: a squarish product's two orders give
    # the same evidence, hence the same anchor offset and detections
    built: dict[tuple[float, float, float] | None, tuple[Evidence, np.ndarray]] = {}
    for order in orders[:1] if previous is not None else orders:
        deadline.check("the evidence")
        box_px = _footprint_box(frame, order, ppm)
        key = footprint_box_in_use(box_px, depth_m.shape)
        if key not in built:
            ev = build_evidence(
                rgb, depth_m, camera, plane, min(size[:2]) * ppm, uv[0], tol, uv, box_px, look
            )
            ev.offset = anchor_offset(ev, uv)
            built[key] = (ev, _detections(ev, frame))
        ev, xy_det = built[key]
        look = ev.appearance
        xy = np.vstack([xy_seeds, xy_det])
        w = np.concatenate([np.full(len(xy_seeds), 2.0), np.ones(len(xy_det))])
        found = _best_lattice(xy, w, len(xy_seeds), [order], ev, frame, previous, deadline)
        if best is None or found[0] > best[0][0]:
            best = (found, ev)
    assert best is not None  # orders is never empty
    (_, lat, sources, frame, ij_seeds, cells, box, told, points, on_product, on_look), ev = best
    keep = ~_empty_sites(ev, frame, cells, ij_seeds, points)
    cells, points, on_product, on_look = cells[keep], points[keep], on_product[keep], on_look[keep]
    found = on_product | on_look
    normal = None
    if notice == NO_DEPTH and tilt is None:
        normal = plane_tilt(camera, frame.pixels(points[found]), cells[found], lat.stagger)
    if notice is None and ev.depth_contrast < 0.05:
        notice = FLAT_DEPTH
    if not told:
        warnings.append(
            "extent: neither depth nor the products' look can tell where the array ends, so the "
            "suggestions stop at the seeds' extent; click the products at the array's corners"
        )
    grid = _to_grid(lat, box, frame, float(seeds[0, 2]), size)
    origin_ij = np.array([box[0], box[2]])
    if snap:
        ij, uv_s, pres = snap_cells(
            grid,
            ev,
            camera,
            keep=ij_seeds - origin_ij,
            cells=cells - origin_ij,
            clicks=uv,
            start=frame.pixels(points),
            located=on_product,
            placed=on_look,
        )
        suggestions = suggestion_dicts(
            grid, camera, depth_m.shape, ij=ij, uv=uv_s, extras={"score": pres}
        )
    else:
        suggestions = suggestion_dicts(grid, camera, depth_m.shape, ij=cells - origin_ij)
    support, more = axis_support(ij_seeds, sources)
    result = GridResult(
        grid=grid,
        suggestions=suggestions,
        axis_support=support,
        warnings=warnings + more,
        method="ours",
        notice=notice,
        evidence={
            "depth": "none" if notice == NO_DEPTH else round(ev.depth_contrast, 3),
            "appearance": ev.appearance is not None,
            "extent_from_scan": told,
        },
    )
    return result, int(found.sum()), normal


def _empty_sites(
    ev: Evidence, frame: _Frame, cells: np.ndarray, ij_seeds: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """(K,) bool: the extent's sites (cells (K, 2), plane points (K, 2)) that are empty cells
    looking alike, or a few of a colour unlike the whole array's (`pickgrid.grid.empties`);
    never a seed, nor a site where depth tells, nor anything without a learned look."""
    if ev.appearance is None or ev.appearance.learned is None or len(cells) == 0:
        return np.zeros(len(cells), dtype=bool)
    uv = frame.pixels(points)
    z = ev.look_descriptors(uv)
    assert z is not None
    is_seed = (cells[:, None, :] == ij_seeds[None]).all(axis=2).any(axis=1)
    centre = ev.learned_centre(uv, radius_frac=LEARNED_CENTRE_RADIUS)
    # depth, where it tells, speaks for itself (a top face there is a product, whatever its look)
    score = ev.learned_score(uv, radius_frac=LEARNED_CENTRE_RADIUS)
    borrowed = ev.look_borrowed(uv, radius_frac=LEARNED_CENTRE_RADIUS)
    empty = empty_lookalikes(z, is_seed, centre, score, borrowed)
    # a lone empty cup or two the learned look calls centres, of a colour unlike the array's
    suspect = centre & borrowed & ~is_seed
    if np.any(suspect):
        ratio = ev.colour_ratio(uv, radius_frac=LEARNED_CENTRE_RADIUS)
        empty |= colour_outliers(ratio, is_seed, suspect)
    return empty & ~is_seed & ~_depth_tells(ev, uv)


def _check_scale(size, ppm: float, shape: tuple[int, int]) -> None:
    """ObjectSizeError when the product is too small or too large for this scan to show it."""
    small, large = min(size[:2]) * ppm, max(size[:2]) * ppm
    if small < MIN_FOOTPRINT_PX:
        raise ObjectSizeError(
            f"object: a {min(size[:2]) * 1000:.3g} mm side spans {small:.2g} px on this scan, "
            f"fewer than {MIN_FOOTPRINT_PX:.0f}; check the product size (metres)"
        )
    if large > 2 * max(shape):
        raise ObjectSizeError(
            f"object: a {max(size[:2]) * 1000:.0f} mm side spans {large:.0f} px, more than twice "
            f"the {shape[1]}x{shape[0]} scan; check the product size (metres)"
        )


def _best_lattice(
    xy,
    w,
    n_seeds: int,
    orders,
    ev: Evidence,
    frame: _Frame,
    previous: Grid | None,
    deadline: Deadline | None = None,
):
    """(score, lattice, step sources, frame, seed cells, occupied cells, index box, whether the scan
    told the extent): estimated for each footprint order (width or length along u), refined and grown; the one
    whose cells the scan confirms best wins. With `previous` its basis is kept and only origin,
    steps and extent are refitted."""
    fixed = previous is not None
    best = None
    for fp_u, fp_v in orders[:1] if fixed else orders:
        if previous is not None:
            lat, sources, fr, pts = (
                _from_previous(previous, frame, xy[:n_seeds]),
                ("previous",) * 2,
                frame,
                xy,
            )
        else:
            lat, sources, fr, pts = _estimate(xy, w, n_seeds, fp_u, fp_v, ev, frame, deadline)
        lat0 = lat
        for _ in range(2):
            lat = refine(lat, pts, w, fixed=fixed)
        warp = PlaneWarp.identity()
        if ev.ncc is not None:
            warp = initial_warp(lat, pts, w, n_seeds)
        elif ev.appearance is not None and ev.appearance.learned is not None and not fixed:
            # no template locates the products: the seeds alone fix a warp of the lattice as
            # estimated (the least-squares refit rounds a seed that perspective puts between
            # two cells onto one of them, and then fits it there), and the learned look's
            # centres at the warped cells of the seeds' index box choose between the seeds'
            # homographies and the refitted affine lattice
            judge0 = _box_judge(lat0, pts[:n_seeds], ev, fr)
            warp0 = initial_warp(lat0, pts, w, n_seeds, judge0)
            affine = _box_judge(lat, pts[:n_seeds], ev, fr)(PlaneWarp.identity())
            if not warp0.is_identity and judge0(warp0) > affine:
                lat, warp = lat0, warp0
        ij_seeds, cells, box, told, points, on_product, on_look = extent(
            lat, pts[:n_seeds], ev, fr, deadline, warp
        )
        score = _centred(points, ev, fr)
        if best is None or score > best[0]:
            best = (
                score,
                lat,
                sources,
                fr,
                ij_seeds,
                cells,
                box,
                told,
                points,
                on_product,
                on_look,
            )
    assert best is not None  # orders is never empty
    return best


def _box_judge(
    lat: PlaneLattice, xy_seeds: np.ndarray, ev: Evidence, frame: _Frame
) -> Callable[[PlaneWarp], float]:
    """A warp's score: `_centred` over the warped cells of the seeds' index box under it."""

    def judge(warp: PlaneWarp) -> float:
        ij = lat.cells(warp.inverse().apply(xy_seeds))
        (i0, j0), (i1, j1) = ij.min(axis=0), ij.max(axis=0)
        if (i1 - i0 + 1) * (j1 - j0 + 1) > MAX_SITES:
            return -np.inf
        box = np.array([(i, j) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)])
        return _centred(warp.apply(lat.at(box)), ev, frame)

    return judge


def _footprint_box(frame: _Frame, order: tuple[float, float], ppm: float):
    """(side along e1, side along e2) in pixels and the image angle of e1, for the matched filter."""
    uv = frame.pixels(np.array([[0.0, 0.0], [0.05, 0.0]]))
    d = uv[1] - uv[0]
    return (order[0] * ppm, order[1] * ppm, float(np.arctan2(d[1], d[0])))


def _centred(points: np.ndarray, ev: Evidence, frame: _Frame) -> float:
    """Sites (plane points (K, 2)) that sit on a distinct product centre (+1) minus half of those
    that do not (-0.5); sites on flat evidence abstain. Unlike presence, this tells a lattice with
    nodes at the ends of long boxes from the right one. Where the localisation map is flat (no
    template, no depth: a plain well or cup), a site the learned look calls a product's centre
    counts +1: that look is centre-specific (its negatives are the footprint's outline and its
    "a centre" stands above the outline around it), so it too tells a centred node from an
    off-centre one. Without it such a scan has penalties only, and the lattice with the fewest
    sites wins (one clicked row of wells and nothing beyond it)."""
    uv = frame.pixels(points)
    moved, peak = ev.locate(uv, 0.25)
    pres = ev.presence(uv, radius_frac=0.15)
    r_px = 0.25 * ev.footprint_px * ev.factor
    on = (
        np.isfinite(peak) & (peak >= SNAP_LOCAL) & (np.linalg.norm(moved - uv, axis=1) < 0.5 * r_px)
    )
    on |= ~np.isfinite(peak) & ev.learned_centre(uv, radius_frac=0.15)
    off = (np.isfinite(peak) & ~on) | (np.isfinite(pres) & (pres < 0.5))
    return float(np.sum(on) - 0.5 * np.sum(off))


def _check_duplicates(pts: np.ndarray, size) -> None:
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts)) * 1e9
    a, b = np.unravel_index(int(np.argmin(d)), d.shape)
    limit = DUPLICATE_FRACTION * min(size[:2])
    if d[a, b] < limit:
        raise SeedError(
            f"seeds: seeds {min(a, b)} and {max(a, b)} are {d[a, b] * 1000:.0f} mm apart on the tray, less than "
            f"{limit * 1000:.0f} mm: both on one product (duplicates); click each product once"
        )


def _detections(ev: Evidence, frame: _Frame) -> np.ndarray:
    """Plane points (M, 2) of product-like peaks on the pick face: the localisation map's (the
    first seed's template, depth), or where neither exists (a plain product on an RGB-only or
    flat scan) the learned look's centres (`_learned_peaks`)."""
    threshold = DETECT_NCC if ev.ncc is not None else DETECT_DEPTH
    uv, _ = ev.detect(threshold)
    if ev.ncc is None and not np.any(np.isfinite(ev.depth_match)):
        uv = _learned_peaks(ev)
    if len(uv) == 0:
        return np.zeros((0, 2))
    p = ev.presence(uv, radius_frac=0.15)
    uv = uv[~(np.isfinite(p) & (p < 1.0))]
    if len(uv) == 0:
        return np.zeros((0, 2))
    xy = frame.from_pixels(uv)
    return xy[np.all(np.isfinite(xy), axis=1)]


def _learned_peaks(ev: Evidence) -> np.ndarray:
    """Full-resolution pixels (M, 2) where the learned look calls a product's centre: local
    maxima (over 0.6 footprints, or an elongated product's footprint) of its score that reach
    the half-way mark between the held-out seeds and their negatives and stand above the
    footprint's outline around them (`LearnedLook.isolated`); none without a learned look.

    Without a template or depth nothing else detects a plain product (a well, a cup), so the
    steps came from the seeds alone: one clicked row said nothing of the row spacing, and a far
    corner that perspective puts 11.99 near pitches along its row was given column 12. The
    wells in between, detected, carry the periodogram and the least-squares lattice across the
    array (black 96-well plate seen obliquely, a corner's neighbours clicked: F1 0.50 -> 0.99)."""
    look = ev.appearance
    if look is None or look.learned is None:
        return np.zeros((0, 2))
    learned = look.learned
    score = learned.score_map()
    if learned.box is not None:
        a, b, angle = learned.box
        kernel = _rotated_rect(0.8 * a, 0.8 * b, angle)
    else:
        k = max(3, int(round(0.6 * learned.fp)) | 1)
        kernel = np.ones((k, k), np.uint8)
    peak = (cv2.dilate(score, kernel) <= score) & (score >= 0.0) & learned.isolated()
    peak &= learned.within_reach()
    v, u = np.nonzero(peak)
    # the look's map is `scale` times coarser than the evidence maps (INTER_AREA downscaling)
    small = np.column_stack([u, v]).astype(float) * look.scale + (look.scale - 1) / 2.0
    return ev.to_full(small)


def _estimate(
    xy, w, n_seeds, fp_u, fp_v, ev, frame, deadline: Deadline | None = None
) -> tuple[PlaneLattice, tuple[str, str], _Frame, np.ndarray]:
    """Row step, row direction, then the second axis. Returns the lattice, step sources, and the
    frame (turned onto the fitted row direction) with the points in it."""
    band = np.where(np.arange(len(xy)) < n_seeds, 0.35, 0.25) * fp_v
    in_row = np.abs(xy[:, 1]) < band
    pairs = _pairs_in_rows(xy[:n_seeds], 0.35 * fp_v, PAIR_STEPS * fp_u)
    s1, a1, src_u = row_step(xy[in_row, 0], w[in_row], fp_u, ev, frame, 0.002, deadline, pairs)
    # the first two seeds fix u only roughly: the row's line is refitted on the row's points. On
    # a long clicked row a line through the first two clicks strays from the row by the click
    # noise times the distance along it, and the band then holds the next row's detections at
    # the row's far end: there the clicks alone are followed outwards, the line refitted on the
    # clicks taken in so far until it takes in no more. The line that takes in more clicks wins
    # (a tie: the one through the seeds and detections, as before)
    seeds = np.arange(len(xy)) < n_seeds
    fr, pts, rows = frame, xy, in_row & seeds
    frame, xy = _align_to_row(frame, xy, in_row, w, s1, a1)
    for _ in range(ALIGN_ROUNDS):
        if np.sum(rows) < 3 or len(np.unique(np.round((pts[rows, 0] - a1) / s1))) < 2:
            break
        fr, pts = _align_to_row(fr, pts, rows, w, s1, a1)
        grown = seeds & (np.abs(pts[:, 1]) < band)
        if not np.any(grown & ~rows):
            break
        rows = grown
    if np.sum(seeds & (np.abs(pts[:, 1]) < band)) > np.sum(seeds & (np.abs(xy[:, 1]) < band)):
        frame, xy = fr, pts
    in_row = np.abs(xy[:, 1]) < band
    k = np.round((xy[in_row, 0] - a1) / s1)
    if len(np.unique(k)) >= 2:
        a1, s1 = fit_step(xy[in_row, 0], k, w[in_row])
    gap = max(s1 - fp_u, 0.0)
    lat, src_v = second_axis(xy, w, s1, a1, fp_v, gap, ev, frame, deadline)
    return lat, (src_u, src_v), frame, xy


def _align_to_row(frame: _Frame, xy, in_row, w, s1, a1) -> tuple[_Frame, np.ndarray]:
    """Turn the frame so that e1 follows the least-squares line of the row's points (`in_row`:
    seeds and detections, or the seeds alone, at their integer indices)."""
    k = np.round((xy[in_row, 0] - a1) / s1)
    if len(np.unique(k)) < 2 or np.sum(in_row) < 3:
        return frame, xy
    A = np.column_stack([np.ones(int(np.sum(in_row))), k]) * np.sqrt(w[in_row])[:, None]
    sol, *_ = np.linalg.lstsq(A, xy[in_row] * np.sqrt(w[in_row])[:, None], rcond=None)
    angle = float(np.arctan2(sol[1, 1], sol[1, 0]))
    c, s = np.cos(angle), np.sin(angle)
    e1 = c * frame.basis[0] + s * frame.basis[1]
    e2 = -s * frame.basis[0] + c * frame.basis[1]
    turned = _Frame(frame.origin, np.stack([e1, e2]), frame.plane, frame.camera, frame.shape)
    return turned, turned.to2(frame.to3(xy))


def _from_previous(previous: Grid, frame: _Frame, xy_seeds: np.ndarray) -> PlaneLattice:
    A1 = frame.basis @ (previous.axes[0] * previous.steps[0])
    A2 = frame.basis @ (previous.axes[1] * previous.steps[1])
    o = frame.to2(previous.origin[None])[0]
    lat = PlaneLattice(o, A1, A2, previous.stagger)
    ij0 = lat.cells(xy_seeds[:1])
    lat.o = lat.o + (xy_seeds[0] - lat.at(ij0)[0])  # re-anchor on the first seed, basis unchanged
    return lat


def axis_support(ij_seeds: np.ndarray, sources: tuple[str, str]) -> tuple[dict, list[str]]:
    """Per-axis distinct seed rows/columns and where each step came from, with warnings below 3."""
    support, warnings = {}, []
    for k, (name, what) in enumerate((("u", "columns"), ("v", "rows"))):
        n = int(len(np.unique(ij_seeds[:, k])))
        support[name] = {"distinct": n, "step_from": sources[k], "enough": n >= 3}
        if n < 3:
            warnings.append(
                f"axis {name}: only {n} distinct {what} among the seeds; the step came from the "
                f"{'scan and the product size' if sources[k] != 'seeds' else 'seeds alone'} - click one more product along this axis to confirm"
            )
    return support, warnings
