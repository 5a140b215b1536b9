"""A per-scan model of "a product is centred here", learned from the labeller's clicks on this scan.

The clicks say where products are; the lattice's minimum pitch says where they are not. Every
product centre lies at least `MIN_PITCH` footprints from every other, so

- positives : the seed pixels (and the pixels next to them: a click is not exact);
- negatives : points on the outline of each seed's footprint (half a footprint from its centre:
  the product's edge, or the gap to its neighbour), the midpoints of seed pairs closer than
  2 x MIN_PITCH footprints (no product can be centred there) and `SCAN_SAMPLES` points on a
  regular grid over the scan (a point picked without looking is a centre only rarely), none
  nearer than `NEG_CLEARANCE` footprints to a seed.

Features (`feature_maps`) do not change when a product turns or the light changes: means over
squares of the areas of discs and rings (yaw), chromaticity and differences of log-brightness (a
brightness factor cancels): the brightness profile from the centre outwards, the disc against a
wide window (a lighting gradient across the tray), the disc's spread, and the log-gradient
magnitude. Contrast (a gamma of the light) scales the log-brightness features: the positives are
added again at gammas `GAMMAS`. The features are standardised by their spread over the scan.

The model is Fisher's linear discriminant with strong shrinkage of the pooled covariance towards
its diagonal (`SHRINK`): a feature that varies among the clicked products (marker colours, mixed
flavours) gets little weight, since the negatives around each seed share its colour. It tells
only when it separates the seeds it was not trained on: leaving each seed out in turn, at least
`LOO_SHARE` of the held-out seeds must score above `RANK_QUANTILE` of their own negatives; else
the model says nothing (None). Its score is calibrated on those held-out scores: +1 at the
held-out seeds' median, -1 at their negatives' median.
"""

from __future__ import annotations

import cv2
import numpy as np

MIN_PITCH = 0.8  # footprints: no two product centres are closer (hexagonal rows: 0.866)
NEG_CLEARANCE = 0.35  # footprints: a negative lies at least this far from every seed
SHRINK = 0.5  # weight of the diagonal in the shrunk within-class covariance
GAMMAS = (0.75, 1.33)  # contrast factors the positives are repeated at
RANK_QUANTILE = 0.75  # a held-out seed must score above this quantile of its own negatives
LOO_SHARE = 0.75  # share of held-out seeds the model must rank above their negatives
SCAN_SAMPLES = 300  # negatives drawn over the whole scan
_N_LOG = 5  # the first _N_LOG features scale with the light's gamma (log-brightness features)
_N_BRIGHT = 7  # the first _N_BRIGHT features are brightness features, the rest chromaticity
REACH_LOO = 2.0  # x the seeds' largest leave-one-out feature distance: the look's reach
REACH_FLOOR = 1.0  # feature spreads (RMS): the reach is never narrower than this


def feature_maps(rgb: np.ndarray, fp: float) -> np.ndarray:
    """(h, w, F) float32 features at every pixel of an image (h, w, 3) whose products are `fp`
    px across, as means over squares of the areas of discs and rings around it (box filters: nearly
    the same at any yaw, a few milliseconds per scan). The first _N_LOG are log-brightness features
    (they scale with the light's gamma): the brightness profile from the centre outwards (core
    against disc, disc against ring, ring against the outer ring: by the divergence theorem, the
    mean radial gradient over each ring), the disc against a window of 2.5 footprints (a lighting
    gradient cancels), and the disc's spread; then the log-gradient magnitude in disc and ring,
    and chromaticity r, g in disc and ring."""
    img = rgb.astype(np.float32) + 1.0
    total = img.sum(axis=2)
    log_i = np.log(total)
    chroma = img[..., :2] / total[..., None]
    gx = cv2.Sobel(log_i, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(log_i, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    mag = np.sqrt(gx * gx + gy * gy)
    border = cv2.BORDER_REFLECT
    # squares of the areas of discs of radius 0.15, 0.3, 0.5 and 0.75 footprints
    sides = [max(1, int(round(1.77 * r * fp)) | 1) for r in (0.15, 0.3, 0.5, 0.75)]
    for k in range(1, len(sides)):
        sides[k] = max(sides[k], sides[k - 1] + 2)
    stack = np.dstack([log_i, log_i * log_i, mag, chroma]).astype(np.float32)
    sums = [cv2.boxFilter(stack, -1, (s, s), normalize=False, borderType=border) for s in sides]

    def ring(k: int) -> np.ndarray:  # mean between squares k - 1 and k
        return (sums[k] - sums[k - 1]) / float(sides[k] ** 2 - sides[k - 1] ** 2)

    core, disc = sums[0] / sides[0] ** 2, sums[1] / sides[1] ** 2
    ring1, ring2 = ring(2), ring(3)
    wide = max(3, int(round(2.5 * fp)) | 1)
    local = cv2.boxFilter(log_i, -1, (wide, wide), borderType=border)
    spread = np.sqrt(np.maximum(disc[..., 1] - disc[..., 0] ** 2, 0.0))
    return np.dstack(
        [
            core[..., 0] - disc[..., 0],
            disc[..., 0] - ring1[..., 0],
            ring1[..., 0] - ring2[..., 0],
            disc[..., 0] - local,
            spread,
            disc[..., 2],
            ring1[..., 2],
            disc[..., 3:5],
            ring1[..., 3:5],
        ]
    ).astype(np.float32)


def outline_points(
    seed: np.ndarray, fp: float, box: tuple[float, float, float] | None = None
) -> np.ndarray:
    """(8, 2) points on the outline of the footprint centred on `seed` (2,): the edge midpoints and
    corners of its rectangle (box: (a, b, angle) an elongated product's sides in px and the image
    angle of side a; default a square of side `fp`)."""
    a, b, ang = (fp, fp, 0.0) if box is None else box
    ea = np.array([np.cos(ang), np.sin(ang)]) * 0.5 * a
    eb = np.array([-np.sin(ang), np.cos(ang)]) * 0.5 * b
    offs = [sa * ea + sb * eb for sa in (-1, 0, 1) for sb in (-1, 0, 1) if (sa, sb) != (0, 0)]
    return np.asarray(seed, dtype=float)[None] + np.array(offs)


def outline_kernel(fp: float, box: tuple[float, float, float] | None = None) -> np.ndarray:
    """uint8 kernel of the pixels 0.8 to 1.2 half-sides from the centre of the footprint (box:
    see `outline_points`; default a disc of diameter `fp`)."""
    a, b, ang = (fp, fp, 0.0) if box is None else box
    r = int(np.ceil(0.6 * np.hypot(a, b))) + 1
    y, x = np.mgrid[-r : r + 1, -r : r + 1].astype(float)
    c, s = np.cos(ang), np.sin(ang)
    along, across = (x * c + y * s) / (0.5 * a), (-x * s + y * c) / (0.5 * b)
    rad = np.hypot(along, across) if box is None else np.maximum(np.abs(along), np.abs(across))
    k = ((rad >= 0.8) & (rad <= 1.2)).astype(np.uint8)
    if not k.any():
        k[0, 0] = 1
    return k


def pair_midpoints(seeds: np.ndarray, fp: float) -> np.ndarray:
    """(M, 2) midpoints of the seed pairs (seeds (N, 2)) closer than 2 x MIN_PITCH footprints:
    a product centred there would be closer than the minimum pitch to both."""
    d = np.linalg.norm(seeds[:, None] - seeds[None], axis=2)
    i, j = np.nonzero(np.triu(d < 2.0 * MIN_PITCH * fp, 1))
    return (0.5 * (seeds[i] + seeds[j])).reshape(-1, 2)


def scan_points(shape: tuple[int, int], count: int = SCAN_SAMPLES) -> np.ndarray:
    """(M, 2) points on a regular grid over a map of `shape` (h, w), about `count` of them: a
    pixel picked without looking is a product centre (within a click's scatter) only rarely."""
    h, w = shape
    step = max(1.0, float(np.sqrt(h * w / max(count, 1))))
    v, u = np.mgrid[step / 2 : h - 0.5 : step, step / 2 : w - 0.5 : step]
    return np.column_stack([u.ravel(), v.ravel()])


def _clear(pts: np.ndarray, seeds: np.ndarray, fp: float) -> np.ndarray:
    """The points (M, 2) at least NEG_CLEARANCE footprints from every seed (N, 2)."""
    if len(pts) == 0:
        return pts
    near = np.linalg.norm(pts[:, None] - seeds[None], axis=2).min(axis=1)
    return pts[near >= NEG_CLEARANCE * fp]


class LearnedLook:
    """The fitted discriminant over the standardised features z (h, w, F): `score_map`, +1 where
    the held-out seeds score (median), -1 where their negatives do; `isolated`, where the score
    stands above everything on the footprint's outline around it (a product centre, not a line or
    an edge that scores alike)."""

    def __init__(
        self,
        w: np.ndarray,
        centre: float,
        half: float,
        z: np.ndarray,
        fp: float,
        box: tuple[float, float, float] | None = None,
        seeds_z: np.ndarray | None = None,
    ) -> None:
        self.w, self.centre, self.half, self.z = w, centre, half, z
        self.fp, self.box = fp, box
        self.seeds_z = np.zeros((0, z.shape[2])) if seeds_z is None else seeds_z
        self._map: np.ndarray | None = None
        self._reach: np.ndarray | None = None

    def score_map(self) -> np.ndarray:
        """(h, w) float32 calibrated score."""
        if self._map is None:
            s = np.einsum("hwf,f->hw", self.z, self.w.astype(np.float32))
            self._map = ((s - self.centre) / self.half).astype(np.float32)
        return self._map

    def within_reach(self) -> np.ndarray:
        """(h, w) bool: where the score reaches the half-way mark (>= 0), whether the features
        lie within the seeds' reach: an RMS distance over the brightness features (profile,
        spread, gradient; not chromaticity, which varies among mixed flavours) to the nearest
        seed's of at most REACH_LOO x the seeds' largest leave-one-out distance, and at least
        REACH_FLOOR; False below the half-way mark (asked only where the look would call a
        centre). The discriminant is linear: far from every seed it extrapolates, and a
        shelf's light edge scored as a centre above the packs themselves."""
        if self._reach is None:
            ask = self.score_map() >= 0.0
            sz = self.seeds_z[:, :_N_BRIGHT].astype(np.float32)
            if len(sz) < 2:
                self._reach = ask
                return self._reach
            gaps = np.sqrt(((sz[:, None] - sz[None]) ** 2).mean(axis=2)) + 1e9 * np.eye(len(sz))
            bound = max(REACH_FLOOR, REACH_LOO * float(gaps.min(axis=1).max()))
            flat = self.z[ask][:, :_N_BRIGHT]  # (M, _N_BRIGHT)
            # |z - s|^2 = |z|^2 - 2 z.s + |s|^2, every pixel against every seed at once (einsum,
            # not BLAS: see `Appearance.distance_ratio`)
            cross = np.einsum("kf,nf->kn", -2.0 * sz, flat)
            cross += np.einsum("kf,kf->k", sz, sz)[:, None]
            d2 = cross.min(axis=0) + np.einsum("nf,nf->n", flat, flat)
            self._reach = np.zeros_like(ask)
            self._reach[ask] = d2 <= bound * bound * _N_BRIGHT
        return self._reach

    def isolated(self) -> np.ndarray:
        """(h, w) bool: the score is above its maximum over the footprint's outline (0.8 to 1.2
        of the half-sides of the rectangle, or of half a footprint)."""
        score = self.score_map()
        ring = outline_kernel(self.fp, self.box)
        around = cv2.dilate(score, ring, borderType=cv2.BORDER_REPLICATE)
        return score > around


class _Stats:
    """Count, sum (F,) and sum of outer products (F, F) of a set of feature vectors: the
    leave-one-seed-out fits subtract one seed's sets from the totals instead of stacking the rest."""

    def __init__(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        # einsum, not a BLAS product: threads spinning on so small a job cost more than they save
        self.n, self.s, self.q = float(len(x)), x.sum(axis=0), np.einsum("ni,nj->ij", x, x)

    def __sub__(self, other: _Stats) -> _Stats:
        out = _Stats.__new__(_Stats)
        out.n, out.s, out.q = self.n - other.n, self.s - other.s, self.q - other.q
        return out

    def __add__(self, other: _Stats) -> _Stats:
        out = _Stats.__new__(_Stats)
        out.n, out.s, out.q = self.n + other.n, self.s + other.s, self.q + other.q
        return out


def _fisher(pos: _Stats, neg: _Stats) -> tuple[np.ndarray, float, float] | None:
    """(w (F,), centre, half) of the shrunk Fisher discriminant of two sets given by their
    statistics, or None if it cannot separate them."""
    if pos.n < 1 or neg.n < 4:
        return None
    mp, mn = pos.s / pos.n, neg.s / neg.n
    scatter = pos.q - pos.n * np.outer(mp, mp) + neg.q - neg.n * np.outer(mn, mn)
    cov = scatter / (pos.n + neg.n)
    diag = np.diag(np.maximum(np.diag(cov), 0.0)) + 0.05 * np.eye(len(mp))
    sw = (1.0 - SHRINK) * cov + SHRINK * diag
    w = np.linalg.solve(sw, mp - mn)
    sp, sn = float(w @ mp), float(w @ mn)
    if not np.isfinite(sp - sn) or sp - sn <= 1e-9:
        return None
    return w, 0.5 * (sp + sn), 0.5 * (sp - sn)


def _sample(z: np.ndarray, uv: np.ndarray) -> np.ndarray:
    h, w = z.shape[:2]
    idx = np.round(uv).astype(int)
    idx[:, 0] = np.clip(idx[:, 0], 0, w - 1)
    idx[:, 1] = np.clip(idx[:, 1], 0, h - 1)
    return z[idx[:, 1], idx[:, 0]].astype(float)


def learn_look(
    z: np.ndarray, seeds: np.ndarray, fp: float, box: tuple[float, float, float] | None = None
) -> LearnedLook | None:
    """The discriminant over standardised features `z` (h, w, F) from seeds (N, 2) (pixels of
    that map) on products `fp` px across (box: see `outline_points`); None when fewer than two
    seeds lie on the map or the held-out seeds are not told from their negatives."""
    h, w = z.shape[:2]
    seeds = np.asarray(seeds, dtype=float).reshape(-1, 2)
    on = (seeds[:, 0] >= 0) & (seeds[:, 0] <= w - 1) & (seeds[:, 1] >= 0) & (seeds[:, 1] <= h - 1)
    seeds = seeds[on]
    if len(seeds) < 2:
        return None
    jitter = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]], float)
    gain = np.ones(z.shape[2])
    gain[:_N_LOG] = 0.0
    click, pos_of, neg_of, negs_at = [], [], [], []
    for s in seeds:
        p = _sample(z, s + jitter)
        # the same products under a light of other contrast: the log-brightness features scale
        pos_of.append(_Stats(np.vstack([p] + [p * (gain + g * (1 - gain)) for g in GAMMAS])))
        click.append(p[0])
        negs = _clear(outline_points(s, fp, box), seeds, fp)
        inside = (negs[:, 0] >= 0) & (negs[:, 0] <= w - 1) & (negs[:, 1] >= 0)
        negs = negs[inside & (negs[:, 1] <= h - 1)]
        x = _sample(z, negs) if len(negs) else np.zeros((0, z.shape[2]))
        negs_at.append(x)
        neg_of.append(_Stats(x))
    pairs = _clear(np.vstack([pair_midpoints(seeds, fp), scan_points((h, w))]), seeds, fp)
    extra = _Stats(_sample(z, pairs) if len(pairs) else np.zeros((0, z.shape[2])))
    all_p, all_n = sum(pos_of[1:], pos_of[0]), sum(neg_of, extra)
    # leave one seed out: the model must rank the held-out seed above its own negatives
    wins, held_p, held_n = 0, [], []
    for n in range(len(seeds)):
        if len(negs_at[n]) == 0:
            continue
        fit = _fisher(all_p - pos_of[n], all_n - neg_of[n])
        if fit is None:
            continue
        wv, centre, half = fit
        sp = float(click[n] @ wv - centre) / half
        sn = (negs_at[n] @ wv - centre) / half
        wins += sp > float(np.quantile(sn, RANK_QUANTILE))
        held_p.append(sp)
        held_n.append(sn)
    if wins < LOO_SHARE * len(seeds):
        return None
    fit = _fisher(all_p, all_n)
    if fit is None:
        return None
    wv, centre, half = fit
    # calibrated on the held-out seeds: +1 at their median score, -1 at their negatives' median
    mp, mn = float(np.median(held_p)), float(np.median(np.concatenate(held_n)))
    if mp - mn <= 1e-6:
        return None
    return LearnedLook(
        wv, centre + half * 0.5 * (mp + mn), half * 0.5 * (mp - mn), z, fp, box, np.array(click)
    )
