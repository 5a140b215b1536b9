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

Products of several looks in one array (two liveries, mixed flavours whose prints differ in
colour and layout) are more than one linear model can tell from their surroundings at once.
Where the one model fails its check, the seeds are split into groups of alike looks (up to
`MAX_GROUPS`, complete-linkage clusters of their features, `look_groups`), the fewest that tell,
and each group gets its own discriminant, against every seed's negatives. A group of two or more must
pass the leave-one-out check within itself, each held-out seed above all of its own negatives
(a group is small: above three in four of them is what two clicks on noise pass); a lone seed,
with nothing to leave out, must rank above all of its own negatives. Each is calibrated on its
own seeds (a fold without one of a few seeds is another model, whose scale says nothing of the
group's). A group that fails is left out; the groups kept must hold two seeds or more in groups
of two or more, else the look says nothing. The score is the best kept group's (a site is a
centre when it looks like the centre of any group's products), only where the site has the
colour of some group of seeds (`group_colours`, `LearnedLook.seed_colour`; elsewhere
`MIXTURE_FLOOR`, "cannot tell"), and floored at `MIXTURE_FLOOR` where two groups or more are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

MIN_PITCH = 0.8  # footprints: no two product centres are closer (hexagonal rows: 0.866)
NEG_CLEARANCE = 0.35  # footprints: a negative lies at least this far from every seed
SHRINK = 0.5  # weight of the diagonal in the shrunk within-class covariance
GAMMAS = (0.75, 1.33)  # contrast factors the positives are repeated at
RANK_QUANTILE = 0.75  # a held-out seed must score above this quantile of its own negatives
LOO_SHARE = 0.75  # share of held-out seeds the model must rank above their negatives
SCAN_SAMPLES = 300  # negatives drawn over the whole scan
# groups of alike seeds, one discriminant each, where one over all does not tell: a few clicks
# split three ways leave lone seeds and pairs, each checked on next to nothing
MAX_GROUPS = 2
MIXTURE_FLOOR = -0.5  # the groups' best score is at least this: L = 4 ** -0.5 = 0.5, "cannot tell"
_N_LOG = 5  # the first _N_LOG features scale with the light's gamma (log-brightness features)
_CHROMA = slice(7, 11)  # the chromaticity features (r, g in disc and ring)
COLOUR_FLOOR = 1.0  # chromaticity distance (scan spreads) within which a site has a group's colour
COLOUR_LOO = 1.5  # ... or within this many times the group's own largest leave-one-out distance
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
    total = img[..., 0] + img[..., 1] + img[..., 2]  # = img.sum(axis=2), 8 times cheaper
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
    stack = np.dstack([log_i, log_i * log_i, mag, chroma]).astype(np.float32, copy=False)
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
    ).astype(np.float32, copy=False)  # float32 already: no second copy of the whole map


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
    """The fitted discriminants over the standardised features z (h, w, F), one per group of
    alike seeds (one group where the seeds share a look): `score_map`, the best group's calibrated
    score (+1 where its held-out seeds score, median; -1 where their negatives do);
    `isolated`, where the score stands above everything on the footprint's outline around it (a
    product centre, not a line or an edge that scores alike).

    w : (G, F) one discriminant per group; centre, half : (G,) each group's calibration;
    colours : with two groups or more, each group's seeds' chromaticity features (K_g, 4) and
    the distance within which a site has that colour (`group_colours`)."""

    def __init__(
        self,
        w: np.ndarray,
        centre: np.ndarray | float,
        half: np.ndarray | float,
        z: np.ndarray,
        fp: float,
        box: tuple[float, float, float] | None = None,
        colours: list[tuple[np.ndarray, float]] | None = None,
        seeds_z: np.ndarray | None = None,
    ) -> None:
        self.w = np.asarray(w, dtype=float).reshape(-1, z.shape[2])
        self.centre = np.asarray(centre, dtype=float).reshape(-1)
        self.half = np.asarray(half, dtype=float).reshape(-1)
        self.z, self.fp, self.box = z, fp, box
        self.colours = colours
        self.seeds_z = np.zeros((0, z.shape[2])) if seeds_z is None else seeds_z
        self._map: np.ndarray | None = None
        self._reach: np.ndarray | None = None

    @property
    def groups(self) -> int:
        """How many discriminants (groups of alike seeds) the look holds."""
        return len(self.w)

    def score_map(self) -> np.ndarray:
        """(h, w) float32 calibrated score: the largest over the groups' discriminants (a site is
        a product's centre when it looks like the centre of any group's products)."""
        if self._map is None:
            maps = [
                (np.einsum("hwf,f->hw", self.z, w.astype(np.float32)) - float(c)) / float(h)
                for w, c, h in zip(self.w, self.centre, self.half, strict=True)
            ]
            out = np.max(maps, axis=0).astype(np.float32)
            if self.colours is not None:
                # the groups speak only where a site has the colour of some group of clicked
                # products (each discriminant gives colour little weight, and a case of a colour
                # no seed has is no product of this array): elsewhere they cannot tell. Where two
                # groups or more speak, each fitted on a few clicks and calibrated on them (a
                # stricter "a centre" than held-out seeds give), a site none of them calls a
                # centre may still be one of their products: "cannot tell" (L = 4 ** score
                # >= 0.5), never "not a centre". One group left speaks as the one look does
                out = np.where(self.seed_colour(), out, np.float32(MIXTURE_FLOOR))
                if len(maps) > 1:
                    out = np.maximum(out, np.float32(MIXTURE_FLOOR))
            self._map = out
        return self._map

    def seed_colour(self) -> np.ndarray:
        """(h, w) bool: where a site's chromaticity features lie within the reach of some group's
        seeds (`group_colours`); True everywhere without groups."""
        if self.colours is None:
            return np.ones(self.z.shape[:2], dtype=bool)
        chroma = self.z[..., _CHROMA]
        out = np.zeros(self.z.shape[:2], dtype=bool)
        for seeds, reach in self.colours:
            for c in seeds:
                out |= ((chroma - c.astype(np.float32)) ** 2).mean(axis=2) <= reach * reach
        return out

    def colour_distance(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, float]:
        """The chromaticity features' RMS distance (scan spreads) from the map's pixels (rows,
        cols: int arrays of one shape, clipped onto the map) to the nearest seed's, and the
        seeds' colour reach (`group_colours` of all seeds as one group): a site farther than the
        reach has a colour none of the clicked products has, whatever their spread of colours."""
        h, w = self.z.shape[:2]
        chroma = self.z[np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)][..., _CHROMA]
        return nearest_colour(chroma, self.seeds_z)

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


@dataclass
class _SeedSets:
    """Each seed's training sets: its click's features (F,), its positives' and its negatives'
    statistics, its negatives' features (M, F), and the negatives shared by all (pair midpoints,
    points over the scan)."""

    click: list[np.ndarray]
    pos_of: list[_Stats]
    neg_of: list[_Stats]
    negs_at: list[np.ndarray]
    extra: _Stats


def _seed_sets(
    z: np.ndarray, seeds: np.ndarray, fp: float, box: tuple[float, float, float] | None
) -> _SeedSets:
    """The training sets of seeds (N, 2) on the map `z` (h, w, F) (see the module docstring)."""
    h, w = z.shape[:2]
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
    return _SeedSets(click, pos_of, neg_of, negs_at, extra)


def look_groups(x: np.ndarray, k: int) -> list[list[int]]:
    """The seeds split into at most `k` groups of alike looks: complete-linkage clusters of their
    features x (N, F) (Euclidean); each group's seed indices ascending, groups by their first."""
    if k <= 1 or len(x) <= 1:
        return [list(range(len(x)))]
    labels = fcluster(linkage(np.asarray(x, dtype=float), method="complete"), k, "maxclust")
    groups = [np.nonzero(labels == lab)[0].tolist() for lab in np.unique(labels)]
    return sorted(groups, key=lambda g: g[0])


def _fit_all(sets: _SeedSets) -> tuple[np.ndarray, float, float] | None:
    """(w (F,), centre, half): one discriminant over every seed, calibrated on the held-out
    seeds, or None when fewer than `LOO_SHARE` of them are told from their negatives."""
    all_p, all_n = sum(sets.pos_of[1:], sets.pos_of[0]), sum(sets.neg_of, sets.extra)
    # leave one seed out: the model must rank the held-out seed above its own negatives
    wins, held_p, held_n = 0, [], []
    for n in range(len(sets.click)):
        if len(sets.negs_at[n]) == 0:
            continue
        fit = _fisher(all_p - sets.pos_of[n], all_n - sets.neg_of[n])
        if fit is None:
            continue
        wv, centre, half = fit
        sp = float(sets.click[n] @ wv - centre) / half
        sn = (sets.negs_at[n] @ wv - centre) / half
        wins += sp > float(np.quantile(sn, RANK_QUANTILE))
        held_p.append(sp)
        held_n.append(sn)
    if wins < LOO_SHARE * len(sets.click):
        return None
    fit = _fisher(all_p, all_n)
    if fit is None:
        return None
    wv, centre, half = fit
    # calibrated on the held-out seeds: +1 at their median score, -1 at their negatives' median
    mp, mn = float(np.median(held_p)), float(np.median(np.concatenate(held_n)))
    if mp - mn <= 1e-6:
        return None
    return wv, centre + half * 0.5 * (mp + mn), half * 0.5 * (mp - mn)


def _ranks_above(score: float, negs: np.ndarray) -> bool:
    """Whether a seed's score stands above every one of its own negatives' (M,) scores."""
    return score > float(np.max(negs))


def _fit_group(
    sets: _SeedSets, g: list[int], all_n: _Stats
) -> tuple[np.ndarray, float, float] | None:
    """(w (F,), centre, half): the discriminant of one group of alike seeds `g` (its positives
    against every seed's negatives and the shared ones), or None when it does not tell: leaving
    each of two or more seeds out, `LOO_SHARE` of them must rank above their own negatives; a
    lone seed (nothing to leave out) must at least rank above its own. Calibrated on the group's
    own seeds: a fold without one of a few seeds is another model, whose scale says nothing of
    the group's (and its own seeds score higher than held-out ones would: a stricter "a centre")."""
    with_negs = [n for n in g if len(sets.negs_at[n])]
    if not with_negs:
        return None
    pos = sum((sets.pos_of[n] for n in g[1:]), sets.pos_of[g[0]])
    wins = 0
    for n in with_negs if len(g) >= 2 else []:
        fit = _fisher(pos - sets.pos_of[n], all_n - sets.neg_of[n])
        if fit is not None:
            wv, centre, half = fit
            sp = float(sets.click[n] @ wv - centre) / half
            wins += _ranks_above(sp, (sets.negs_at[n] @ wv - centre) / half)
    fit = _fisher(pos, all_n)
    if fit is None:
        return None
    wv, centre, half = fit
    own_p = [float(sets.click[n] @ wv - centre) / half for n in with_negs]
    own_n = [(sets.negs_at[n] @ wv - centre) / half for n in with_negs]
    if len(g) >= 2 and wins < LOO_SHARE * len(g):
        return None
    if len(g) == 1 and not _ranks_above(own_p[0], own_n[0]):
        return None
    mp, mn = float(np.median(own_p)), float(np.median(np.concatenate(own_n)))
    if mp - mn <= 1e-6:
        return None
    return wv, centre + half * 0.5 * (mp + mn), half * 0.5 * (mp - mn)


def _fit_mixture(
    sets: _SeedSets, groups: list[list[int]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[np.ndarray, float]]] | None:
    """(w (G, F), centre (G,), half (G,), colours (`group_colours`)) of the groups whose
    discriminant tells (`_fit_group`), or None unless those of two seeds or more hold two seeds at least (one lone seed's model is
    checked on nothing but itself)."""
    all_n = sum(sets.neg_of, sets.extra)
    fits = [(g, _fit_group(sets, g, all_n)) for g in groups]
    kept = [(g, f) for g, f in fits if f is not None]
    if sum(len(g) for g, _ in kept if len(g) >= 2) < 2:
        return None
    w, c, h = zip(*(f for _, f in kept), strict=True)
    return np.array(w), np.array(c), np.array(h), group_colours(sets.click, groups)


def group_colours(
    click: list[np.ndarray], groups: list[list[int]]
) -> list[tuple[np.ndarray, float]]:
    """Per group of seeds, their chromaticity features (K_g, 4) (of the click features (F,) each)
    and the distance (root mean square over those features) within which a site has the group's
    colour: the larger of COLOUR_FLOOR and COLOUR_LOO x the group's largest distance from a
    seed to its nearest other seed (a lone seed: the floor)."""
    out = []
    for g in groups:
        c = np.array([click[n][_CHROMA] for n in g])
        reach = COLOUR_FLOOR
        if len(g) >= 2:
            d = np.sqrt(((c[:, None] - c[None]) ** 2).mean(axis=2)) + np.eye(len(g)) * 1e9
            reach = max(reach, COLOUR_LOO * float(d.min(axis=1).max()))
        out.append((c, reach))
    return out


def nearest_colour(chroma: np.ndarray, seeds_z: np.ndarray) -> tuple[np.ndarray, float]:
    """RMS distance of chromaticity features `chroma` (..., C) to the nearest seed's (`seeds_z`
    (M, F), every feature of each seed; computed in `chroma`'s dtype), and the seeds' colour reach
    (`group_colours` of all seeds as one group): a colour farther than the reach is none of theirs."""
    seeds = seeds_z[:, _CHROMA].astype(chroma.dtype)
    _, reach = group_colours(list(seeds_z), [list(range(len(seeds_z)))])[0]
    d2 = ((chroma[..., None, :] - seeds) ** 2).mean(axis=-1).min(axis=-1)
    return np.sqrt(d2), reach


def learn_look(
    z: np.ndarray, seeds: np.ndarray, fp: float, box: tuple[float, float, float] | None = None
) -> LearnedLook | None:
    """The discriminants over standardised features `z` (h, w, F) from seeds (N, 2) (pixels of
    that map) on products `fp` px across (box: see `outline_points`): one over every seed, or
    where that one does not tell, one per group of alike seeds (up to `MAX_GROUPS` groups,
    the fewest that tell); None when fewer than two seeds lie on the map or no grouping's held-out
    seeds are told from their negatives."""
    h, w = z.shape[:2]
    seeds = np.asarray(seeds, dtype=float).reshape(-1, 2)
    on = (seeds[:, 0] >= 0) & (seeds[:, 0] <= w - 1) & (seeds[:, 1] >= 0) & (seeds[:, 1] <= h - 1)
    seeds = seeds[on]
    if len(seeds) < 2:
        return None
    sets = _seed_sets(z, seeds, fp, box)
    one = _fit_all(sets)
    seeds_z = np.array(sets.click)
    if one is not None:
        return LearnedLook(*one, z, fp, box, seeds_z=seeds_z)
    # the seeds show products of several looks (mixed flavours, liveries): one discriminant per
    # group of alike seeds, the fewest groups that tell
    for k in range(2, min(MAX_GROUPS, len(seeds) - 1) + 1):
        fit = _fit_mixture(sets, look_groups(np.array(sets.click), k))
        if fit is not None:
            w, centre, half, colours = fit
            return LearnedLook(w, centre, half, z, fp, box, colours, seeds_z)
    return None
