"""Every instance of a learned product on a new scan, and one suggestion per lattice site with a product.

1. Top-face plane: the earlier scans' top-face height, moved to where this scan's depth puts the
   most surface within a small window of it (a tray on another table).
2. A metric top view of that plane (`pickgrid.repeat.topview`).
3. Appearance: masked normalised cross-correlation of the template turned to ROTATIONS angles; per
   view pixel the best angle and its score, rescaled so that a true instance (as well matched as the
   earlier picks matched their own template) scores about 1.
4. Depth contrast, where the scan has depth: the share of the face's core that lies on the plane.
   A product of another height fails it, however alike its print. The evidence is
   appearance x (DEPTH_FLOOR + (1 - DEPTH_FLOOR) x depth share), or appearance alone without depth.
5. Detections are the local maxima of the evidence; the lattice through them is estimated with the
   grid core's lattice functions (`pickgrid.grid.lattice`: least-squares step and 2-D lattice fits),
   so gaps, hexagonal and oblique packing come with it.
6. One suggestion per lattice site (the detections' index box, grown by a line each side) where the
   evidence shows a product, at the evidence peak near the site; its score is the evidence there
   times how well it sits on the lattice. Strong detections off the lattice are kept at a lower score.
7. Yaw: the best angle's, refined; where the print looks alike at several angles (a plain can, a
   plain box turned by half a turn) the one nearest the labelled yaws of earlier trays.

No site at HIGH_CONFIDENCE or above means the scan does not show this product: status "none"; so
does a tray whose confident instances, taken together, match the template clearly worse than the
earlier picks did, or stand at another height (`looks_like_the_product`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.fft import irfft2, next_fast_len, rfft2

from pickgrid.geometry import CameraModel, wrap_angle
from pickgrid.grid.lattice import PlaneLattice, fit_lattice_2d, fit_step
from pickgrid.repeat.appearance import Appearance
from pickgrid.repeat.errors import SceneError
from pickgrid.repeat.topview import TopView, render_top_view, scene_top_height

logger = logging.getLogger(__name__)

ROTATIONS = 24  # template angles over a full turn (15 degrees apart)
NCC_FLOOR = 0.3  # correlation that counts as no resemblance at all
TRAY_GAP = 0.2  # a tray whose instances' median correlation is this far below self NCC: not ours
MIN_STD = 3.0 / 255.0  # grey std (0..1) under the mask below which NCC is not trusted
UNSEEN_MAX = 0.1  # share of the mask outside the camera's view above which no match is made
DEPTH_FLOOR = 0.3  # evidence kept by a perfect look whose depth shows no top face
DEPTH_CORE = 0.35  # of the shorter side: radius of the core whose depth is checked
DEPTH_KNOWN = 0.3  # share of valid depth in the core below which depth abstains
CANDIDATE = 0.35  # evidence of a detection
SITE_MIN = 0.4  # evidence of a product at a lattice site
MIN_SCORE = 0.25  # suggestions scored lower are not offered at all
HIGH_CONFIDENCE = 0.6  # score of a suggestion offered with zero clicks
OFF_LATTICE = 0.6  # score factor of a detection no lattice site explains
YAW_TIE = 0.04  # rotation scores this close to the best are alike: the labelled yaw decides
NEIGHBOURS = 6  # neighbour vectors per detection that vote for the lattice vectors
SUPPORT_SHARE = 0.35  # of the best support: a shorter neighbour vector this supported is the step
SECOND_SHARE = 0.6  # the same for the second vector (spurious short slanted vectors are commoner)
PLANE_WINDOW = 0.02  # metres: the top-face height may differ this much from the earlier scans'
UNRELIABLE, RELIABLE = 0.3, 0.8  # self NCC of a look that cannot be trusted at all / fully
NONE_REASON = "the scan does not show this product"
PLAIN_REASON = (
    "the product's top face has too little print to find it again; label this tray from clicks"
)


@dataclass
class RepeatSuggestion:
    """u, v : pixels.  yaw : world radians, wrapped to (-pi, pi].  score : 0..1.
    position : (3,) world metres, the top-face centre.  index : lattice cell (i, j) or None."""

    u: float
    v: float
    yaw: float
    score: float
    position: np.ndarray
    index: tuple[int, int] | None = None


@dataclass
class RepeatResult:
    """status "ready" (suggestions offered) or "none" (with `reason`); suggestions best first.

    top_z : world z (metres) of the top-face plane used.  lattice : {"step_1", "step_2"} metres, the
    lengths of the two lattice vectors through the detections (empty without a lattice).
    """

    status: str
    reason: str | None
    suggestions: list[RepeatSuggestion] = field(default_factory=list)
    top_z: float = float("nan")
    lattice: dict[str, float] = field(default_factory=dict)

    @property
    def confident(self) -> list[RepeatSuggestion]:
        return [s for s in self.suggestions if s.score >= HIGH_CONFIDENCE]


@dataclass
class _Maps:
    evidence: np.ndarray  # (h, w) float32, 0..1
    rotation: np.ndarray  # (R, h, w) float32 correlation per template angle
    angles: np.ndarray  # (R,) radians
    share: np.ndarray  # (h, w) float32 depth share of the face core, NaN without depth


def _check_scene(rgb: object, depth_m: object) -> tuple[np.ndarray, np.ndarray]:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise SceneError(f"rgb: expected an (H, W, 3) uint8 image, got {rgb.shape} {rgb.dtype}")
    depth = np.asarray(depth_m, dtype=float)
    if depth.shape != rgb.shape[:2]:
        raise SceneError(f"depth: expected shape {rgb.shape[:2]}, got {depth.shape}")
    return rgb, np.where(depth > 0, depth, np.nan)


def detect_repeats(
    app: Appearance, rgb: np.ndarray, depth_m: np.ndarray, camera: CameraModel
) -> RepeatResult:
    """Suggestions for every instance of the product `app` on a scan (see the module docstring).

    rgb : (H, W, 3) uint8.  depth_m : (H, W) float metres, NaN or <= 0 = no depth (all NaN: RGB only).
    """
    rgb, depth = _check_scene(rgb, depth_m)
    tol = float(np.clip(0.3 * app.size[2], 0.004, 0.015))
    window = min(PLANE_WINDOW, 0.4 * app.size[2])
    top_z = scene_top_height(depth, camera, app.top_z, window, tol) or app.top_z
    view = render_top_view(rgb, depth, camera, top_z, app.res, tol)
    maps = evidence_maps(app, view)
    peaks = find_peaks(maps.evidence, app.footprint / view.res)
    sites, lattice = lattice_sites(view, maps, peaks, app)
    made = (_suggestion(view, maps, app, cr, score, ij) for cr, score, ij in sites)
    suggestions = [s for s in made if s is not None and s.score >= MIN_SCORE]
    suggestions.sort(key=lambda s: -s.score)
    best = max((s.score for s in suggestions), default=0.0)
    logger.debug("repeat: %d peaks, %d suggestions, best %.2f", len(peaks), len(suggestions), best)
    if best < HIGH_CONFIDENCE:
        reason = PLAIN_REASON if reliability(app) < 1.0 else NONE_REASON
        return RepeatResult("none", reason, [], top_z, lattice)
    if not looks_like_the_product(view, maps, app, suggestions):
        return RepeatResult("none", NONE_REASON, [], top_z, lattice)
    return RepeatResult("ready", None, suggestions, top_z, lattice)


def looks_like_the_product(
    view: TopView, maps: _Maps, app: Appearance, suggestions: list[RepeatSuggestion]
) -> bool:
    """The tray as a whole: its confident instances must match the template about as well as the
    earlier picks did (median correlation within TRAY_GAP of self NCC), and where there is depth,
    most of them must stand at the product's height. One product's look on a tray of another with
    a similar print can pass single sites; it does not pass both."""
    cr = view.to_view(np.array([s.position for s in suggestions if s.score >= HIGH_CONFIDENCE]))
    rows = np.clip(np.round(cr[:, 1]).astype(int), 0, view.shape[0] - 1)
    cols = np.clip(np.round(cr[:, 0]).astype(int), 0, view.shape[1] - 1)
    ncc = maps.rotation[:, rows, cols].max(axis=0)
    if float(np.median(ncc)) < app.self_ncc - TRAY_GAP:
        return False
    share = maps.share[rows, cols]
    known = share[np.isfinite(share)]
    return not (known.size >= 0.5 * len(share) and float(np.median(known)) < 0.5)


def evidence_maps(app: Appearance, view: TopView) -> _Maps:
    """Per view pixel: the evidence (appearance x depth) of a product centred there, and the
    correlation of every template angle (masked NCC, all angles in one batch of FFTs)."""
    h, w = view.shape
    grey = (view.grey - 128.0) / 255.0
    angles = np.arange(ROTATIONS) * (2 * np.pi / ROTATIONS)
    turned = [app.rotated(float(theta)) for theta in angles]
    n_masks = 1 if app.round else ROTATIONS // 2
    masks = np.stack([m for _, m in turned[:n_masks]])
    templates = np.stack([_zero_mean(t, m) for t, m in turned])
    corr = _Correlator(h, w, templates.shape[1])
    grey_f = corr.spectrum(grey)
    mask_f = corr.kernels(masks)
    n_m = masks.reshape(n_masks, -1).sum(axis=1)[:, None, None]
    s1 = corr.apply(grey_f, mask_f)
    s2 = corr.apply(corr.spectrum(grey * grey), mask_f)
    unseen = corr.apply(corr.spectrum((~view.seen).astype(np.float32)), mask_f)
    var = np.maximum(s2 - s1 * s1 / n_m, 0.0)
    bad = (var < n_m * MIN_STD**2) | (unseen > UNSEEN_MAX * n_m)
    sd = np.sqrt(np.maximum(var, 1e-9))
    num = corr.apply(grey_f, corr.kernels(templates))
    which = np.arange(ROTATIONS) % n_masks
    rotation = np.where(bad[which], -1.0, num / sd[which]).astype(np.float32)
    best = rotation.max(axis=0)
    share = depth_share(view, app.footprint)
    evidence = combine(app, best, share)
    return _Maps(np.nan_to_num(evidence, nan=0.0).astype(np.float32), rotation, angles, share)


def combine(app: Appearance, ncc: np.ndarray, share: np.ndarray) -> np.ndarray:
    """Evidence 0..1 from correlations `ncc` and depth shares `share` (NaN: no depth), same shapes."""
    top_ncc = max(app.self_ncc, NCC_FLOOR + 0.2)
    look = np.clip((ncc - NCC_FLOOR) / (top_ncc - NCC_FLOOR), 0.0, 1.0) * reliability(app)
    return np.where(np.isfinite(share), look * (DEPTH_FLOOR + (1 - DEPTH_FLOOR) * share), look)


def verify(view: TopView, maps: _Maps, app: Appearance, cr: np.ndarray) -> float:
    """Evidence at view pixel `cr` with the template turned to the refined pick yaw there rather
    than the nearest of the ROTATIONS angles (a product turned between two of them)."""
    t, m = app.rotated(pick_yaw(maps, cr, app))
    n = t.shape[0]
    patch = cv2.getRectSubPix(view.grey, (n, n), (float(cr[0]), float(cr[1])))
    seen = cv2.getRectSubPix(view.seen.astype(np.float32), (n, n), (float(cr[0]), float(cr[1])))
    sel = m > 0.5
    if float(np.mean(seen[sel] < 0.5)) > UNSEEN_MAX:
        return 0.0
    a = patch[sel] / 255.0 - float(patch[sel].mean()) / 255.0
    b = t[sel] - float(t[sel].mean())
    denom = float(np.sqrt((a * a).sum() * (b * b).sum()))
    if denom < 1e-9 or float(a.std()) < MIN_STD:
        return 0.0
    share = np.array([_sample(maps.share, cr)])
    return float(combine(app, np.array([(a * b).sum() / denom]), share)[0])


def reliability(app: Appearance) -> float:
    """0..1: how far the look can be trusted, from how alike the earlier picks looked (self NCC):
    a plain face whose patches hardly correlate cannot give a confident suggestion."""
    return float(np.clip((app.self_ncc - UNRELIABLE) / (RELIABLE - UNRELIABLE), 0.0, 1.0))


def _zero_mean(t: np.ndarray, m: np.ndarray) -> np.ndarray:
    """The template zero-mean and unit-norm under its mask, zero outside it."""
    sel = m > 0.5
    tz = np.where(sel, t - float(t[sel].mean()), 0.0).astype(np.float32)
    return tz / max(float(np.sqrt((tz * tz).sum())), 1e-6)


class _Correlator:
    """Correlations of (h, w) images with (n, n) kernels centred on each pixel (zeros outside the
    image), through real FFTs: each image and each kernel is transformed once."""

    def __init__(self, h: int, w: int, n: int) -> None:
        self.h, self.w, self.c = h, w, n // 2
        self.shape = (next_fast_len(h + n - 1, real=True), next_fast_len(w + n - 1, real=True))

    def spectrum(self, image: np.ndarray) -> np.ndarray:
        return rfft2(image.astype(np.float32), s=self.shape)

    def kernels(self, stack: np.ndarray) -> np.ndarray:
        """Spectra of kernels (K, n, n), flipped so that the product is a correlation."""
        return rfft2(stack[:, ::-1, ::-1].astype(np.float32), s=self.shape, axes=(1, 2))

    def apply(self, image_f: np.ndarray, kernels_f: np.ndarray) -> np.ndarray:
        full = irfft2(image_f[None] * kernels_f, s=self.shape, axes=(1, 2))
        return full[:, self.c : self.c + self.h, self.c : self.c + self.w].astype(np.float32)


def _corr(image: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Correlation (h, w) of `image` with `kernel` centred on each pixel, zeros outside the image."""
    return cv2.filter2D(image, cv2.CV_32F, kernel, borderType=cv2.BORDER_CONSTANT)


def depth_share(view: TopView, footprint: float) -> np.ndarray:
    """(h, w) share of valid depth on the plane within the face core around each pixel; NaN where
    too little of the core has depth."""
    r = max(1, int(round(DEPTH_CORE * footprint / view.res)))
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    disc = (np.hypot(x, y) <= r).astype(np.float32)
    valid = np.isfinite(view.top).astype(np.float32)
    top = np.nan_to_num(view.top, nan=0.0)
    n_valid = _corr(valid, disc)
    n_top = _corr(top, disc)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = n_top / np.maximum(n_valid, 1e-6)
    return np.where(n_valid >= DEPTH_KNOWN * disc.sum(), share, np.nan).astype(np.float32)


def find_peaks(evidence: np.ndarray, footprint_px: float) -> np.ndarray:
    """Local maxima (M, 2) sub-pixel (column, row) of `evidence` at or above CANDIDATE, strongest first."""
    k = max(3, int(round(0.7 * footprint_px)) | 1)
    dil = cv2.dilate(evidence, np.ones((k, k), np.uint8))
    rows, cols = np.nonzero((evidence >= dil) & (evidence >= CANDIDATE))
    order = np.argsort(-evidence[rows, cols])
    cr = np.column_stack([cols[order], rows[order]]).astype(float)
    kept: list[np.ndarray] = []
    for p in cr:  # plateaus give several equal maxima: keep one
        if all(np.hypot(*(p - q)) >= 0.5 * k for q in kept):
            kept.append(p)
    return np.array([_subpixel(evidence, p) for p in kept]).reshape(-1, 2)


def _subpixel(img: np.ndarray, cr: np.ndarray) -> np.ndarray:
    c, r = int(round(cr[0])), int(round(cr[1]))
    h, w = img.shape
    out = np.array([float(c), float(r)])
    for axis, (lo, mid, hi) in enumerate(
        (
            (img[r, c - 1], img[r, c], img[r, c + 1]) if 0 < c < w - 1 else (0, 0, 0),
            (img[r - 1, c], img[r, c], img[r + 1, c]) if 0 < r < h - 1 else (0, 0, 0),
        )
    ):
        denom = lo - 2 * mid + hi
        if denom < -1e-9:
            out[axis] += float(np.clip(0.5 * (lo - hi) / denom, -0.5, 0.5))
    return out


# -- the lattice through the detections ------------------------------------------------------------


def estimate_lattice(xy: np.ndarray, w: np.ndarray, footprint: float) -> PlaneLattice | None:
    """A lattice through detections `xy` (M, 2) metres with weights `w` (M,); None for fewer than 3.

    The first lattice vector is the shortest well-supported neighbour vector (the vectors from each
    detection to its NEIGHBOURS nearest, +-v alike), the second the shortest well-supported one at
    least 25 degrees off it. Hexagonal and oblique packing are lattices with a slanted second vector
    (stagger 0), so one rule covers every packing; `refine_lattice` then fits both vectors.
    """
    if len(xy) < 3:
        return None
    diff = xy[None, :, :] - xy[:, None, :]
    dist = np.linalg.norm(diff, axis=2) + np.eye(len(xy)) * 1e9
    k = min(NEIGHBOURS, len(xy) - 1)
    nearest = np.argsort(dist, axis=1)[:, :k]
    V = diff[np.arange(len(xy))[:, None], nearest].reshape(-1, 2)
    V = V[np.linalg.norm(V, axis=1) > 0.5 * footprint]
    if len(V) < 2:
        return None
    A1 = _dominant(V, 0.25 * footprint, SUPPORT_SHARE)
    d1 = A1 / np.linalg.norm(A1)
    sin = np.abs(V[:, 0] * d1[1] - V[:, 1] * d1[0]) / np.linalg.norm(V, axis=1)
    off = V[sin > np.sin(np.deg2rad(25))]
    if len(off) >= 2:
        A2 = _dominant(off, 0.25 * footprint, SECOND_SHARE)
        if A1[0] * A2[1] - A1[1] * A2[0] < 0:
            A2 = -A2
    else:  # one row: the second vector only bounds the sites across it
        A2 = np.array([-d1[1], d1[0]]) * max(float(np.linalg.norm(A1)), footprint)
    best = int(np.argmax(w))
    return PlaneLattice(xy[best].copy(), A1, A2)


def _dominant(V: np.ndarray, tol: float, share: float) -> np.ndarray:
    """The mean of the shortest cluster of vectors `V` (N, 2) (v and -v alike, `tol` metres) among
    those supported by at least `share` as many vectors as the best supported."""
    d_pos = np.linalg.norm(V[:, None] - V[None], axis=2)
    d_neg = np.linalg.norm(V[:, None] + V[None], axis=2)
    close = (d_pos < tol) | (d_neg < tol)
    support = close.sum(axis=1)
    ok = np.nonzero(support >= share * support.max())[0]
    k = int(ok[np.argmin(np.linalg.norm(V[ok], axis=1))])
    sign = np.where(d_pos[k] < tol, 1.0, -1.0)
    return (V[close[k]] * sign[close[k], None]).mean(axis=0)


def refine_lattice(
    lat: PlaneLattice, xy: np.ndarray, w: np.ndarray
) -> tuple[PlaneLattice, np.ndarray]:
    """Least-squares lattice (`fit_lattice_2d`) over the detections near their cells; and which
    detections (M,) bool sit on it (within 0.3 of a step)."""
    for _ in range(2):
        ij = lat.cells(xy)
        on = np.linalg.norm(lat.at(ij) - xy, axis=1) < 0.3 * lat.min_step
        if len(np.unique(ij[on, 0])) >= 2 and len(np.unique(ij[on, 1])) >= 2:
            o, A1, A2 = fit_lattice_2d(xy[on], ij[on], lat.stagger, w[on])
            if abs(A1[0] * A2[1] - A1[1] * A2[0]) > 0.3 * np.linalg.norm(A1) * np.linalg.norm(A2):
                lat = PlaneLattice(o, A1, A2, lat.stagger)
        elif len(np.unique(ij[on, 0])) >= 2:  # one row: refit its step along the row
            d1 = lat.A1 / np.linalg.norm(lat.A1)
            a, s = fit_step((xy[on] - lat.o) @ d1, ij[on, 0], w[on])
            lat = PlaneLattice(lat.o + a * d1, s * d1, lat.A2, lat.stagger)
    ij = lat.cells(xy)
    return lat, np.linalg.norm(lat.at(ij) - xy, axis=1) < 0.3 * lat.min_step


def lattice_sites(
    view: TopView, maps: _Maps, peaks: np.ndarray, app: Appearance
) -> tuple[list[tuple[np.ndarray, float, tuple[int, int] | None]], dict[str, float]]:
    """(view pixel (2,), score, cell) per suggested product, and the lattice's steps (metres)."""
    ev = maps.evidence
    if len(peaks) == 0:
        return [], {}
    values = np.array([_sample(ev, p) for p in peaks])
    xy = view.to_world(peaks)[:, :2]
    strong = values >= 0.5
    lat = estimate_lattice(xy[strong], values[strong], app.footprint)
    if lat is None:
        return [(p, OFF_LATTICE * v, None) for p, v in zip(peaks, values, strict=True)], {}
    lat, on = refine_lattice(lat, xy, values)
    ij = lat.cells(xy)
    i0, j0 = ij[on].min(axis=0) - 1 if on.any() else ij.min(axis=0) - 1
    i1, j1 = ij[on].max(axis=0) + 1 if on.any() else ij.max(axis=0) + 1
    cells = np.array([(i, j) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)])
    radius = 0.3 * lat.min_step / view.res
    h, w = ev.shape
    out: list[tuple[np.ndarray, float, tuple[int, int] | None]] = []
    used = np.zeros(len(peaks), bool)
    for cell, site in zip(cells, view.to_view(lat.at(cells)), strict=True):
        if not (0 <= site[0] < w and 0 <= site[1] < h):
            continue
        d = np.linalg.norm(peaks - site, axis=1)
        k = int(np.argmin(d))
        if d[k] <= radius and not used[k]:
            used[k] = True
            at, value = peaks[k], values[k]
        else:
            at, value = _local_peak(ev, site, radius)
        if value >= CANDIDATE - 0.1:
            value = max(value, verify(view, maps, app, at))
        if value < SITE_MIN:
            continue
        off = float(np.linalg.norm(at - site)) / max(radius, 1e-9)
        out.append((at, value * (1.0 - 0.5 * min(off, 1.0) ** 2), (int(cell[0]), int(cell[1]))))
    for n in np.nonzero(~used & (values >= 0.5))[0]:
        if all(np.linalg.norm(peaks[n] - p) > 0.5 * app.footprint / view.res for p, _, _ in out):
            out.append((peaks[n], OFF_LATTICE * values[n], None))
    steps = {"step_1": float(np.linalg.norm(lat.A1)), "step_2": float(np.linalg.norm(lat.A2))}
    return out, steps


def _sample(img: np.ndarray, cr: np.ndarray) -> float:
    c = int(np.clip(round(cr[0]), 0, img.shape[1] - 1))
    r = int(np.clip(round(cr[1]), 0, img.shape[0] - 1))
    return float(img[r, c])


def _local_peak(img: np.ndarray, cr: np.ndarray, radius: float) -> tuple[np.ndarray, float]:
    """The maximum of `img` within `radius` px of `cr` (column, row): its pixel and value."""
    h, w = img.shape
    r = max(1, int(np.ceil(radius)))
    c0, r0 = int(round(cr[0])), int(round(cr[1]))
    ca, cb, ra, rb = max(c0 - r, 0), min(c0 + r + 1, w), max(r0 - r, 0), min(r0 + r + 1, h)
    win = img[ra:rb, ca:cb]
    yy, xx = np.mgrid[ra:rb, ca:cb]
    win = np.where(np.hypot(xx - cr[0], yy - cr[1]) <= radius, win, -np.inf)
    k = int(np.argmax(win))
    pr, pc = np.unravel_index(k, win.shape)
    at = _subpixel(img, np.array([pc + ca, pr + ra], dtype=float))
    return at, float(win[pr, pc])


def pick_yaw(maps: _Maps, cr: np.ndarray, app: Appearance) -> float:
    """World yaw (radians) at view pixel `cr`: the best template angle, refined by a parabola; among
    angles that look alike (the look's symmetry, or scores within YAW_TIE) the one nearest the
    labelled yaws of earlier trays."""
    prior = app.prior_yaw
    if app.symmetry == "full":
        return float(wrap_angle(prior))
    prof = maps.rotation[:, int(round(cr[1])), int(round(cr[0]))].astype(float)
    n = len(prof)
    best = float(prof.max())
    left, right = np.roll(prof, 1), np.roll(prof, -1)
    cands = np.nonzero((prof >= left) & (prof >= right) & (prof >= best - YAW_TIE))[0]
    if len(cands) == 0:
        return float(wrap_angle(prior))
    k = int(min(cands, key=lambda c: abs(wrap_angle(maps.angles[c] - prior))))
    a, b, c = prof[(k - 1) % n], prof[k], prof[(k + 1) % n]
    denom = a - 2 * b + c
    frac = float(np.clip(0.5 * (a - c) / denom, -0.5, 0.5)) if denom < -1e-9 else 0.0
    yaw = float(maps.angles[k] + frac * (2 * np.pi / n))
    if app.symmetry == "half" and abs(wrap_angle(yaw + np.pi - prior)) < abs(
        wrap_angle(yaw - prior)
    ):
        yaw += np.pi
    return float(wrap_angle(yaw))


def _suggestion(
    view: TopView,
    maps: _Maps,
    app: Appearance,
    cr: np.ndarray,
    score: float,
    ij: tuple[int, int] | None,
) -> RepeatSuggestion | None:
    position = view.to_world(cr[None])[0]
    uv = view.camera.project_world(position[None])[0]
    if not np.all(np.isfinite(uv)):
        return None
    return RepeatSuggestion(
        u=float(uv[0]),
        v=float(uv[1]),
        yaw=pick_yaw(maps, cr, app),
        score=float(np.clip(score, 0.0, 1.0)),
        position=position,
        index=ij,
    )
