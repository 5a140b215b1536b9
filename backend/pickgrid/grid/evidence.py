"""What the scan itself says about where products are: top-face depth, and the products' look.

Everything is computed once per suggestion on a downscaled copy of the scan (products about
`TARGET_PX` pixels across), so that a 1280x720 scan costs a few milliseconds:

- top : pixels whose depth lies on the pick-face plane (within `tol` metres), valid : depth present;
- depth_match : the share of valid pixels that are top face inside a disc of the product's footprint,
  a matched filter that peaks at the centre of every separated product. It is NaN (depth cannot tell)
  where the scan has no depth, and where depth has no contrast: within `CONTRAST_FOOTPRINTS`
  footprints fewer than `MIN_CONTRAST_SHARE` of the valid pixels lie off the pick face (flat items in
  a tray, a tight bin, a flat depth image);
- ncc : normalised cross-correlation with the patch around the first seed (when it has texture);
- shape_ncc : where depth cannot tell at the seeds, NCC with the seeds' mean shape: every seed's
  patch of the contrast-normalised scan (`contrast_normalised`), turned and averaged, so that
  prints that differ from product to product (markers in many colours) average out and the
  outline stays (`shape_template`); kept only where it matches the seeds (each from the others'
  template) better than the first seed's patch does, else None; from SHAPE_SEEDS seeds or more;
- appearance : how much each site looks like one of the clicked products, from a descriptor that
  does not change when a product turns or the light changes across the tray (`appearance_maps`):
  chromaticity r/(r+g+b), g/(r+g+b) inside a disc and in the ring around it, the log-brightness
  contrast of disc against ring, and the mean log-gradient magnitude in disc and ring. Every seed's
  descriptor is kept (mixed flavours); a site's distance is to the nearest seed, in units of each
  feature's spread over the scan, and it looks like a product when that distance is within the
  seeds' own spread (leave-one-out) with a floor. When most of the scan looks like the products
  that distance cannot tell. Beside it, a discriminant learned on the scan from the clicks
  (`pickgrid.grid.learned`: the seeds against points where no product can be centred) tells a
  product's centre from what lies between products; presence combines the two (`presence`), and
  the appearance is left out (NaN) only when neither tells.

- grey : the downscaled grey image, kept only where the cues above cannot tell at most seeds (a
  tray whose whole scan looks like its products): `repetition` says whether the image repeats
  from one site to another one lattice step on, and not under half that step.

`presence` says whether a product stands at a pixel (NaN: the scan cannot tell), `locate` moves a
pixel onto the product seen nearby (`locate_best`: onto the shape's peak where that matches
better), `detect` lists every product-like peak.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field

import cv2
import numpy as np

from pickgrid.geometry import CameraModel
from pickgrid.geometry.plane import Plane
from pickgrid.grid.errors import GridRangeError
from pickgrid.grid.learned import _CHROMA, LearnedLook, feature_maps, learn_look, nearest_colour

logger = logging.getLogger(__name__)

TARGET_PX = 18.0  # product footprint in pixels after downscaling
MIN_TEXTURE = 6.0  # 8-bit standard deviation below which the seed patch has no texture to match
NCC_PRESENT = 0.55  # correlation above which the template says "product here"
ANCHOR_PEAK = 0.5  # a seed's template peak this high tells where the template sits on it
MATCH_CONTRAST = 0.3  # a window whose spread is below this share of the patch's matches nothing
DEPTH_PRESENT = 0.6  # share of top-face pixels above which depth says "product here"
RING_MARGIN = 0.03  # a detection stands this far above every value half a footprint away
SHAPE_SHARE = 0.5  # share of the seeds the mean shape template must locate to count at all
# seeds the mean shape is built from at least: with two, each seed's template is the other's
# patch, no mean, and "it matches the seeds better than the first seed's patch" is one match
SHAPE_SEEDS = 3
LOCATED_PEAK = 0.35  # a template peak this high locates a product (SNAP_LOCAL in ours)
MIN_CONTRAST = 0.1  # a snap target must stand this far above the median of its search window
CONTRAST_FOOTPRINTS = 2.5  # window (in footprints) in which depth must show something off the face
MIN_CONTRAST_SHARE = 0.04  # share of valid pixels off the pick face for depth to tell anything
APPEARANCE_FLOOR = 1.6  # descriptor distance (feature spreads) that always counts as "alike"
APPEARANCE_LOO = 1.5  # times the seeds' leave-one-out distance, the other bound of "alike"
APPEARANCE_PX = 14.0  # product size in pixels at which the appearance map is computed
APPEARANCE_ABSENT = 0.5  # below this a site's look says "no product" whatever else says
PEAK_MARGIN = 0.15  # footprints past a site's window in which the nearest seed's look must not rise
APPEARANCE_TOO_COMMON = (
    0.8  # share of the scan looking like a product above which looks cannot tell
)
BAND_RADIUS = 0.2  # footprints: half the side of the centre square whose gradients `banded` takes
BAND_SHARE = 0.33  # share of the seeds' least gradient along an axis below which a site is a band
REPEAT_NCC = 0.3  # profile correlation below which the image does not repeat under a step
REPEAT_MARGIN = 0.5  # it repeats when the correlation also stands this far above half the step's
REPEAT_SEARCH = 0.1  # steps: the repeat is looked for this far along the step either way
REPEAT_TEXTURE = 3.0  # 8-bit grey spread below which a profile is plain (cannot tell)
REPEAT_SAMPLES = (16, 8)  # profile samples along the step and across the band
_RAY_CACHE: dict[tuple, np.ndarray] = {}


@dataclass
class Evidence:
    factor: int
    footprint_px: float  # product footprint (smaller side) in downscaled pixels
    valid: np.ndarray  # (h, w) float32 share of valid depth
    depth_match: np.ndarray  # (h, w) float32, NaN where there is (almost) no depth
    ncc: np.ndarray | None  # (h, w) float32 in [-1, 1], or None without texture
    shape_ncc: np.ndarray | None = None  # (h, w) float32: the seeds' mean shape template's NCC
    appearance: Appearance | None = None  # >= 1 "looks like a clicked product", computed on demand
    depth_contrast: float = 1.0  # share of the scan where depth can tell (0: flat or no depth)
    nms_kernel: np.ndarray | None = None  # uint8: an elongated product's footprint, for `detect`
    # (h, w) float32 downscaled grey image for `repetition`; None where the other cues tell at
    # the seeds (then a site they are silent on is unlike the clicked products, not unseen)
    grey: np.ndarray | None = None
    # (h, w) float32 downscaled grey image, for `patch_match` (None: it cannot tell)
    image_grey: np.ndarray | None = None
    _localisation: np.ndarray | None = None
    _shape_localisation: np.ndarray | None = None
    _learned_map: tuple[np.ndarray, np.ndarray] | None = None  # learned score, a centre (h, w)
    _gradients: tuple[np.ndarray, np.ndarray] | None = None  # d/du, d/dv of image_grey (h, w)
    # (2,) full-resolution pixels from a localisation peak to the product's centre as the
    # labeller clicks it: the template is cut around the first click, so every peak carries
    # that click's own offset from the product's centre (`anchor_offset`)
    offset: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth_match.shape

    def to_small(self, uv: np.ndarray) -> np.ndarray:
        return (np.asarray(uv, dtype=float) - (self.factor - 1) / 2.0) / self.factor

    def to_full(self, uv_small: np.ndarray) -> np.ndarray:
        return np.asarray(uv_small, dtype=float) * self.factor + (self.factor - 1) / 2.0

    def localisation(self) -> np.ndarray:
        """The map whose peaks are product centres: the template and the depth matched filter
        averaged where both exist (depth keeps rotated prints and jitter located, the template
        locates tight arrays whose depth is flat), else whichever there is."""
        if self._localisation is None:
            depth = self.depth_match
            if self.ncc is None:
                self._localisation = np.nan_to_num(depth, nan=0.0)
            else:
                self._localisation = np.where(
                    np.isfinite(depth), 0.5 * (self.ncc + depth), self.ncc
                ).astype(np.float32)
        return self._localisation

    def small_pixels(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest downscaled pixels (N, 2) int of full-resolution pixels `uv` (N, 2), and (N,) whether
        each lies on the downscaled image. A pixel that is NaN (behind the camera) or far off the scan
        comes back as a pixel well off the image, never as an overflowing cast."""
        h, w = self.shape
        small = self.to_small(uv).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            far = ~np.all(np.isfinite(small) & (np.abs(small) < 4.0 * (h + w)), axis=1)
        uvs = np.round(np.where(far[:, None], -4.0 * (h + w), small)).astype(int)
        ok = (uvs[:, 0] >= 0) & (uvs[:, 0] < w) & (uvs[:, 1] >= 0) & (uvs[:, 1] < h)
        return uvs, ok

    def _windows(self, uv: np.ndarray, radius_frac: float):
        """Square windows around pixels `uv` (N, 2): row and column indices (N, k, k) clipped to the
        image, whether each sample is really inside (N, k, k), and whether the centre is (N,)."""
        h, w = self.shape
        uvs, _ = self.small_pixels(uv)
        r = max(1, int(round(radius_frac * self.footprint_px)))
        off = np.arange(-r, r + 1)
        rows, cols = np.broadcast_arrays(
            uvs[:, 1, None, None] + off[None, :, None], uvs[:, 0, None, None] + off[None, None, :]
        )
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        centre = (uvs[:, 0] >= 0) & (uvs[:, 0] < w) & (uvs[:, 1] >= 0) & (uvs[:, 1] < h)
        return np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1), inside, centre

    def presence(
        self,
        uv: np.ndarray,
        radius_frac: float = 0.2,
        material: bool = False,
        peaked: bool = False,
    ) -> np.ndarray:
        """(N,) evidence of a product at pixels `uv` (N, 2), scaled so that >= 1 means "present".

        The best cue within radius_frac * footprint (depth, template, appearance) says "present";
        depth that shows no top face there, or a look unlike every clicked product, says "absent"
        and overrules it. NaN: the scan cannot tell (no depth contrast, no telling look, off the image).
        material: whether the pixels show what products are made of, centred or not (the gap
        between two products): the nearest seed's look alone, where it tells, not the learned
        look of a product's centre.
        peaked: whether a product must be centred in the window (a site of the array's extent):
        where the nearest seed's look decides alone (the learned look cannot tell), it says
        "present" only where it peaks within the window, i.e. does not rise further on the ring
        out to PEAK_MARGIN footprints past the window's edge; where it does, the look the window
        reaches is a neighbouring product's (an empty cup between fruit, a shelf's edge below
        the packs), and the look cannot tell.
        """
        if len(uv) == 0:
            return np.zeros(0)
        rows, cols, inside, centre = self._windows(uv, radius_frac)
        n = len(rows)
        dm = np.where(inside, self.depth_match[rows, cols], np.nan).reshape(n, -1)
        known = np.isfinite(dm).any(axis=1)
        d = np.full(n, np.nan)
        d[known] = (
            np.max(np.where(np.isfinite(dm[known]), dm[known], -np.inf), axis=1) / DEPTH_PRESENT
        )
        c = np.full(n, np.nan)
        if self.ncc is not None:
            c = (
                np.max(np.where(inside, self.ncc[rows, cols], -1.0).reshape(n, -1), axis=1)
                / NCC_PRESENT
            )
            c[c < 1.0] = np.nan  # a weak match is no evidence of absence: prints and contents vary
        sh = np.full(n, np.nan)
        if self.shape_ncc is not None:  # the seeds' shape, where it locates them better
            sh = (
                np.max(np.where(inside, self.shape_ncc[rows, cols], -1.0).reshape(n, -1), axis=1)
                / NCC_PRESENT
            )
            sh[sh < 1.0] = np.nan
        first = c
        c = np.fmax(c, sh)
        a = np.full(n, np.nan)
        not_centre = np.zeros(n, dtype=bool)  # the learned look says "not a product's centre"
        if self.appearance is not None:
            which = "nearest" if material and self.appearance.distance_tells else "both"
            av = np.where(inside, self.appearance.at(rows, cols, which), np.nan).reshape(n, -1)
            seen = np.isfinite(av).any(axis=1)
            a[seen] = np.max(np.where(np.isfinite(av[seen]), av[seen], -np.inf), axis=1)
            if self.appearance.learned is not None and which == "both":
                # where the learned look can tell neither way, the nearest seed's look decides
                # alone (or, where that cannot tell either, nothing does)
                lv = self.appearance.at(rows, cols, which="learned").reshape(n, -1)
                lv = np.max(np.where(inside.reshape(n, -1), lv, -np.inf), axis=1)
                band = (lv >= APPEARANCE_ABSENT) & (lv < 1.0)
                not_centre = np.isfinite(lv) & (lv < APPEARANCE_ABSENT)
                if self.appearance.distance_tells:
                    nv = self.appearance.at(rows, cols, which="nearest").reshape(n, -1)
                    nv = np.max(np.where(inside.reshape(n, -1), nv, -np.inf), axis=1)
                    a = np.where(band, nv, a)
                    if peaked and np.any(band):
                        ask = np.nonzero(band)[0]
                        a[ask[self._look_rises(uv[ask], radius_frac, nv[ask])]] = np.nan
                else:
                    a[band] = np.nan
        out = np.fmax(np.fmax(d, c), a)
        # a look unlike every seed says "absent" unless a template matches there: the seeds' shape
        # (checked on every seed) always, the first seed's patch (the same tray cell or print with
        # other contents) only where the learned look does not say that no product is centred
        # there (it is learned on this scan to tell centres whatever their colour; one patch also
        # matches a rim, an edge or a shadow); depth showing no top face always says "absent"
        rescued = (np.isfinite(first) & ~not_centre) | np.isfinite(sh)
        unlike = np.isfinite(a) & (a < APPEARANCE_ABSENT) & ~rescued
        out = np.where(unlike, np.fmin(a, out), out)
        out = np.where(np.isfinite(d) & (d < 0.5), d, out)
        out[~centre] = np.nan
        return out

    def _look_rises(self, uv: np.ndarray, radius_frac: float, inner: np.ndarray) -> np.ndarray:
        """(N,) bool: whether the nearest seed's look, at most `inner` (N,) within radius_frac *
        footprint of pixels `uv` (N, 2), stands higher within PEAK_MARGIN footprints more."""
        assert self.appearance is not None
        rows, cols, inside, _ = self._windows(uv, radius_frac + PEAK_MARGIN)
        n = len(rows)
        outer = self.appearance.at(rows, cols, which="nearest").reshape(n, -1)
        outer = np.max(np.where(inside.reshape(n, -1), outer, -np.inf), axis=1)
        return outer > inner

    def look_borrowed(self, uv: np.ndarray, radius_frac: float = 0.25) -> np.ndarray:
        """(N,) bool: whether the nearest seed's look, at its best within radius_frac * footprint
        of pixels `uv` (N, 2), stands higher still past that window (`_look_rises`): the look the
        window shows is a neighbouring product's, not one centred there. False where that look
        cannot tell (not fitted, too common on this scan) or off the image."""
        out = np.zeros(len(uv), dtype=bool)
        look = self.appearance
        if len(uv) == 0 or look is None or not look.distance_tells:
            return out
        rows, cols, inside, centre = self._windows(uv, radius_frac)
        n = len(rows)
        nv = look.at(rows, cols, which="nearest").reshape(n, -1)
        nv = np.max(np.where(inside.reshape(n, -1), nv, -np.inf), axis=1)
        return centre & self._look_rises(uv, radius_frac, nv)

    def learned_centre(self, uv: np.ndarray, radius_frac: float = 0.15) -> np.ndarray:
        """(N,) bool: whether the learned look says "a product's centre" (>= 1, isolated) within
        radius_frac * footprint of pixels `uv` (N, 2); False where it is not fitted or off the image."""
        out = np.zeros(len(uv), dtype=bool)
        if len(uv) == 0 or self.appearance is None or self.appearance.learned is None:
            return out
        rows, cols, inside, centre = self._windows(uv, radius_frac)
        n = len(rows)
        lv = self.appearance.at(rows, cols, which="learned").reshape(n, -1)
        lv = np.max(np.where(inside.reshape(n, -1), lv, -np.inf), axis=1)
        return centre & (lv >= 1.0)

    def learned_score(self, uv: np.ndarray, radius_frac: float = 0.25) -> np.ndarray:
        """(N,) float: the learned look's calibrated score (`LearnedLook.score_map`, 0 half-way
        between the seeds' and the negatives') at its highest within radius_frac * footprint of
        pixels `uv` (N, 2); NaN where it is not fitted or off the image."""
        out = np.full(len(uv), np.nan)
        if len(uv) == 0 or self.appearance is None or self.appearance.learned is None:
            return out
        look = self.appearance
        assert look.learned is not None
        score = look.learned.score_map()
        rows, cols, inside, centre = self._windows(uv, radius_frac)
        h, w = score.shape
        sc = score[np.clip(rows // look.scale, 0, h - 1), np.clip(cols // look.scale, 0, w - 1)]
        best = np.max(np.where(inside, sc, -np.inf).reshape(len(uv), -1), axis=1)
        out[centre] = best[centre]
        return out

    def colour_ratio(self, uv: np.ndarray, radius_frac: float = 0.25) -> np.ndarray:
        """(N,) float: how far the colour nearest to the clicked products' within radius_frac *
        footprint of pixels `uv` (N, 2) lies from it, over the seeds' colour reach
        (`LearnedLook.colour_distance`; > 1: a colour none of them has); NaN where the learned
        look is not fitted or off the image."""
        out = np.full(len(uv), np.nan)
        look = self.appearance
        if len(uv) == 0 or look is None or look.learned is None:
            return out
        rows, cols, inside, centre = self._windows(uv, radius_frac)
        d, reach = look.learned.colour_distance(rows // look.scale, cols // look.scale)
        near = np.where(inside, d, np.inf).reshape(len(uv), -1).min(axis=1)
        out[centre] = near[centre] / reach
        return out

    def axis_gradients(self, uv: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(N, D) mean magnitude of the grey image's derivative along each unit image direction
        of `dirs` (D, 2) over the square of half-side BAND_RADIUS footprints centred at pixels
        `uv` (N, 2) (8-bit grey levels per downscaled pixel); NaN off the image or without it."""
        dirs = np.asarray(dirs, dtype=float).reshape(-1, 2)
        out = np.full((len(uv), len(dirs)), np.nan)
        if self.image_grey is None or len(uv) == 0:
            return out
        if self._gradients is None:
            img = self.image_grey.astype(np.float32)
            self._gradients = (
                cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3) / 8.0,
                cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3) / 8.0,
            )
        gx, gy = self._gradients
        rows, cols, inside, centre = self._windows(uv, BAND_RADIUS)
        n = len(rows)
        ins = inside.reshape(n, -1)
        for k, (dx, dy) in enumerate(dirs):
            g = np.abs(gx[rows, cols] * dx + gy[rows, cols] * dy).reshape(n, -1)
            with np.errstate(invalid="ignore"):
                m = np.where(ins, g, 0.0).sum(axis=1) / ins.sum(axis=1)
            out[:, k] = np.where(centre, m, np.nan)
        return out

    def banded(
        self, uv: np.ndarray, dirs: np.ndarray, seeds_uv: np.ndarray, every: bool = False
    ) -> np.ndarray:
        """(N,) bool: whether the image at pixels `uv` (N, 2) is a straight band along one of the
        lattice's image directions `dirs` (D, 2) (unit vectors): the grey level, over the centre
        square, hardly changes along it (below BAND_SHARE of the least any seed at `seeds_uv`
        (M, 2) shows along it) while the seeds' prints change along every axis. A shelf's edge,
        a rail or a tray's wall runs straight across the array; a product's centre does not.
        every: plain along every direction instead (a hole: the shelf's back through an empty
        slot). False where it cannot be told (off the image, no grey image, no seed on the image)."""
        out = np.zeros(len(uv), dtype=bool)
        if len(uv) == 0:
            return out
        at = self.axis_gradients(uv, dirs)
        ref = self.axis_gradients(seeds_uv, dirs)
        if not np.any(np.isfinite(ref)):
            return out
        low = np.nanmin(ref, axis=0)  # (D,) the seeds' least gradient along each direction
        with np.errstate(invalid="ignore"):
            flat = at < BAND_SHARE * low[None, :]
        flat &= np.isfinite(at)
        return np.all(flat, axis=1) if every else np.any(flat, axis=1)

    def off_colour(self, uv: np.ndarray, seeds_uv: np.ndarray) -> np.ndarray:
        """(N,) bool: whether the chromaticity features at pixels `uv` (N, 2) lie beyond the
        seeds' colour reach (`group_colours` over the seeds at `seeds_uv` (M, 2) as one group:
        RMS distance to the nearest seed's above COLOUR_FLOOR, or COLOUR_LOO x the seeds' own
        largest leave-one-out distance). False where the learned look's features are not
        computed (no fitted look) or fewer than two seeds."""
        out = np.zeros(len(uv), dtype=bool)
        look = self.appearance
        if len(uv) == 0 or len(seeds_uv) < 2 or look is None or look.learned is None:
            return out
        z = look.learned.z

        def chroma(p: np.ndarray) -> np.ndarray:
            s, _ = self.small_pixels(p)
            r = np.clip(s[:, 1] // look.scale, 0, z.shape[0] - 1)
            c = np.clip(s[:, 0] // look.scale, 0, z.shape[1] - 1)
            return z[r, c].astype(float)

        seeds_z = chroma(np.asarray(seeds_uv, dtype=float).reshape(-1, 2))
        at = chroma(np.asarray(uv, dtype=float).reshape(-1, 2))[:, _CHROMA]
        d, reach = nearest_colour(at, seeds_z)
        return d > reach

    def look_descriptors(self, uv: np.ndarray) -> np.ndarray | None:
        """(N, F) float32 appearance descriptors (`Appearance.z`, feature spreads) at pixels `uv`
        (N, 2), clipped onto the image; None without an appearance map."""
        if self.appearance is None:
            return None
        look = self.appearance
        uvs, _ = self.small_pixels(uv)
        h, w = look.z.shape[:2]
        rows = np.clip(uvs[:, 1] // look.scale, 0, h - 1)
        cols = np.clip(uvs[:, 0] // look.scale, 0, w - 1)
        return look.z[rows, cols]

    def cut_unseen(self, uv: np.ndarray, radius_frac: float = 0.25) -> np.ndarray:
        """(N,) bool: whether a footprint centred at pixels `uv` (N, 2) runs off the image (no
        template window: it says nothing against a product there) and, where the learned look
        is fitted, its score reaches the half-way mark within the seeds' reach
        (`LearnedLook.within_reach`) within radius_frac * footprint. The footprint's outline
        runs off the image too, so whether the score is isolated cannot be asked; whether the
        look is a product's at all can."""
        cut = self.footprint_cut(uv)
        look = self.appearance
        if len(uv) == 0 or look is None or look.learned is None:
            return cut
        rows, cols, inside, _ = self._windows(uv, radius_frac)
        reach = look.learned.within_reach()
        r = np.clip(rows // look.scale, 0, reach.shape[0] - 1)
        c = np.clip(cols // look.scale, 0, reach.shape[1] - 1)
        return cut & (inside & reach[r, c]).reshape(len(rows), -1).any(axis=1)

    def outline_matches(
        self, uv: np.ndarray, radius_frac: float = 0.25, cut_counts: bool = True
    ) -> np.ndarray:
        """(N,) bool: whether the seeds' shape template or the first seed's patch matches
        (NCC >= NCC_PRESENT) within radius_frac * footprint of pixels `uv` (N, 2), or cannot be
        matched there (`cut_counts`): a footprint that runs off the image (a product cut by the
        scan's edge) has no template window, and says nothing against a product."""
        out = np.zeros(len(uv), dtype=bool)
        if len(uv) == 0:
            return out
        rows, cols, inside, centre = self._windows(uv, radius_frac)
        n = len(rows)
        for m in (self.ncc, self.shape_ncc):
            if m is not None:
                best = np.max(np.where(inside, m[rows, cols], -1.0).reshape(n, -1), axis=1)
                out |= best >= NCC_PRESENT
        if cut_counts:
            out |= self.footprint_cut(uv)
        return out & centre

    def footprint_cut(self, uv: np.ndarray) -> np.ndarray:
        """(N,) bool: whether a footprint centred at pixels `uv` (N, 2) runs off the image."""
        small, _ = self.small_pixels(uv)
        h, w = self.shape
        half = 0.5 * self.footprint_px
        return (
            (small[:, 0] < half)
            | (small[:, 1] < half)
            | (small[:, 0] > w - 1 - half)
            | (small[:, 1] > h - 1 - half)
        )

    def locate_learned(self, uv: np.ndarray, radius_frac: float) -> tuple[np.ndarray, np.ndarray]:
        """Pixels `uv` (N, 2) moved to the learned look's peak within radius_frac * footprint, and
        whether each was (N,) bool: only onto a peak that says "a product's centre" (score >= 0,
        L >= 1, isolated: above the footprint's outline around it), and only pixels that are not
        on a centre already (score < 0 there: a plant off its pot's centre peaks beside it). Where
        no template locates a product (a plant, a pot's soil) this places it by what a centre
        looks like on this scan."""
        out = np.array(uv, dtype=float, copy=True).reshape(-1, 2)
        hit = np.zeros(len(out), dtype=bool)
        if len(out) == 0 or self.appearance is None or self.appearance.learned is None:
            return out, hit
        if self._learned_map is None:
            ap = self.appearance
            assert ap.learned is not None
            # the score and its ratio (>= 1: a centre, isolated), both cached by the look
            score, centre_map = ap.learned.score_map(), ap.learned_ratio() >= 1.0
            if ap.scale != 1 or score.shape != self.shape:
                h, w = self.shape
                r = np.clip(np.arange(h) // ap.scale, 0, score.shape[0] - 1)
                c = np.clip(np.arange(w) // ap.scale, 0, score.shape[1] - 1)
                score, centre_map = score[np.ix_(r, c)], centre_map[np.ix_(r, c)]
            self._learned_map = (score, centre_map)
        score, iso = self._learned_map
        moved, peak = self._locate_on(score, out, radius_frac, np.zeros(2))
        here, inside = self.small_pixels(out)
        centred = np.zeros(len(out), dtype=bool)  # already on a centre: it stays there
        centred[inside] = score[here[inside, 1], here[inside, 0]] >= 0.0
        at, ok = self.small_pixels(moved)
        good = ok & ~centred & np.isfinite(peak) & (np.nan_to_num(peak, nan=-np.inf) >= 0.0)
        good[good] = iso[at[good, 1], at[good, 0]]
        out[good] = moved[good]
        hit[good] = True
        return out, hit

    def locate(self, uv: np.ndarray, radius_frac: float) -> tuple[np.ndarray, np.ndarray]:
        """Move pixels `uv` (N, 2) to the localisation peak within radius_frac * footprint.

        Returns the new pixels (N, 2), full resolution, sub-pixel, and the peak values (N,); NaN
        (pixel left as it is) off the image or where the window is flat (nothing distinct to snap to).
        """
        return self._locate_on(self.localisation(), uv, radius_frac, self.offset)

    def locate_best(self, uv: np.ndarray, radius_frac: float) -> tuple[np.ndarray, np.ndarray]:
        """`locate`, or where the seeds' shape template is in use (`shape_ncc`) and depth cannot
        tell, the shape's peak when it matches the product there better than the localisation
        map's does: a product whose print is unlike the first seed's is located by its outline."""
        moved, score = self.locate(uv, radius_frac)
        if self.shape_ncc is None:
            return moved, score
        if self._shape_localisation is None:
            depth_tells = np.isfinite(self.depth_match)
            self._shape_localisation = np.where(
                depth_tells, self.localisation(), self.shape_ncc
            ).astype(np.float32)
        # the mean template is centred on the clicks themselves: no anchor offset
        moved_s, score_s = self._locate_on(self._shape_localisation, uv, radius_frac, np.zeros(2))
        better = np.nan_to_num(score_s, nan=-np.inf) > np.nan_to_num(score, nan=-np.inf)
        return np.where(better[:, None], moved_s, moved), np.where(better, score_s, score)

    def _locate_on(
        self, L: np.ndarray, uv: np.ndarray, radius_frac: float, offset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """`locate` on map `L` (h, w), peaks moved by `offset` (2,) full-resolution pixels."""
        out = np.array(uv, dtype=float, copy=True).reshape(-1, 2)
        score = np.full(len(out), np.nan)
        if len(out) == 0:
            return out, score
        rows, cols, inside, centre = self._windows(out, radius_frac)
        n = len(rows)
        vals = np.where(inside, L[rows, cols], np.nan).reshape(n, -1)
        best = np.argmax(np.nan_to_num(vals, nan=-np.inf), axis=1)
        peak = vals[np.arange(n), best]
        if inside.all():
            med = np.median(vals, axis=1)
        else:
            with warnings.catch_warnings():  # windows wholly off the image are skipped below
                warnings.simplefilter("ignore", RuntimeWarning)
                med = np.nanmedian(vals, axis=1)
        ok = centre & np.isfinite(peak) & (peak - med >= MIN_CONTRAST)
        pv = rows.reshape(n, -1)[np.arange(n), best]
        pu = cols.reshape(n, -1)[np.arange(n), best]
        k = np.nonzero(ok)[0]
        if len(k):
            sub = np.column_stack([pu[k], pv[k]]) + _subpixels(L, pv[k], pu[k])
            out[k] = self.to_full(sub) + offset
            score[k] = peak[k]
        return out, score

    def patch_match(
        self, a_uv: np.ndarray, b_uv: np.ndarray, radius_frac: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where the footprint-sized grey patch centred at pixels `a_uv` (N, 2) matches best within
        `radius_frac` footprints of pixels `b_uv` (N, 2) (full resolution; (N, 2), `b` where it
        cannot tell), and that best NCC (N,): whether the product at `b` looks like the one at
        `a`, whatever the first seed looks like. -1 where the best is no distinct peak
        (`_distinct_peak`, as a template's peak must be to locate a product); NaN where it
        cannot tell (no image, a patch or window off the image, a plain patch)."""
        a = np.asarray(a_uv, dtype=float).reshape(-1, 2)
        b = np.asarray(b_uv, dtype=float).reshape(-1, 2)
        out, at = np.full(len(a), np.nan), b.copy()
        img = self.image_grey
        if img is None:
            return at, out
        h, w = img.shape
        half = max(3, int(round(0.5 * self.footprint_px)))
        r = max(1, int(round(radius_frac * self.footprint_px)))
        sa, ok_a = self.small_pixels(a)
        sb, ok_b = self.small_pixels(b)
        for k in np.nonzero(ok_a & ok_b)[0]:
            (ua, va), (ub, vb) = sa[k], sb[k]
            if min(ua - half, va - half) < 0 or ua + half >= w or va + half >= h:
                continue
            if min(ub - half - r, vb - half - r) < 0 or ub + half + r >= w or vb + half + r >= h:
                continue
            tmpl = img[va - half : va + half + 1, ua - half : ua + half + 1]
            if float(tmpl.std()) < MIN_TEXTURE:
                continue
            win = img[vb - half - r : vb + half + r + 1, ub - half - r : ub + half + r + 1]
            res = np.nan_to_num(cv2.matchTemplate(win, tmpl, cv2.TM_CCOEFF_NORMED), nan=-1.0)
            distinct, peak = _distinct_peak(res)
            out[k] = peak if distinct else -1.0
            dv, du = np.unravel_index(int(np.argmax(res)), res.shape)
            at[k] = self.to_full(np.array([ub - r + du, vb - r + dv], dtype=float))
        return at, out

    def repetition(self, a_uv: np.ndarray, b_uv: np.ndarray) -> np.ndarray:
        """(N,) whether the image repeats from pixels `a_uv` (N, 2) to `b_uv` (N, 2) (full resolution),
        scaled like `presence` (>= 1: it repeats, NaN: cannot tell).

        The grey profile along the step e = b - a, one step long and averaged over a band one
        footprint wide across it (a tray's walls, rims and gaps show in it; a plant or a print
        varying inside the cell averages out), is correlated (NCC) with the profile at b (the best
        of shifts within REPEAT_SEARCH steps along e) and with the profile at a + e / 2. A tray of
        cells, pots or products repeats under its lattice step and not under half of it: it
        repeats (value 1 + NCC(b) - NCC(a + e/2)) where NCC(b) >= REPEAT_NCC and stands at least
        REPEAT_MARGIN above NCC(a + e/2); it does not (value NCC(b), below 1) where
        NCC(b) < REPEAT_NCC; NaN in between (the image repeats under half the step nearly as
        well: a mesh, a background finer than the lattice), where
        a profile is plain (REPEAT_TEXTURE: table, a textureless face)
        or leaves the image.
        """
        step, half = self.repetition_ncc(a_uv, b_uv)
        return repeat_value(step, half)

    def repetition_ncc(self, a_uv: np.ndarray, b_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(NCC(b), NCC(a + e/2)) (N,) each as in `repetition`; NaN where it cannot tell (no grey
        image, a plain profile, off the image)."""
        a = np.asarray(a_uv, dtype=float).reshape(-1, 2)
        b = np.asarray(b_uv, dtype=float).reshape(-1, 2)
        if self.grey is None or len(a) == 0:
            return np.full(len(a), np.nan), np.full(len(a), np.nan)
        e = b - a
        shifts = np.linspace(-REPEAT_SEARCH, REPEAT_SEARCH, 5)
        starts = np.stack([a, a + 0.5 * e] + [b + t * e for t in shifts])  # (2 + S, N, 2)
        prof = self._profiles(starts, e)  # (2 + S, N, L)
        with np.errstate(invalid="ignore", divide="ignore"):
            centred = prof - prof.mean(axis=2, keepdims=True)
            unit = centred / np.sqrt((centred**2).sum(axis=2))[..., None]
            spread = prof.std(axis=2)
        plain = np.any(~np.isfinite(spread) | (spread < REPEAT_TEXTURE), axis=0)
        ncc = np.einsum("nl,snl->sn", unit[0], unit[1:])  # half, then the shifts of b
        shifted = np.where(np.isfinite(ncc[1:]), ncc[1:], -np.inf)
        step = shifted.max(axis=0)
        half = ncc[0]
        known = ~plain & np.isfinite(step) & np.isfinite(half)
        return np.where(known, step, np.nan), np.where(known, half, np.nan)

    def _profiles(self, starts: np.ndarray, e: np.ndarray) -> np.ndarray:
        """(S, N, L) grey profiles centred at pixels `starts` (S, N, 2) along steps `e` (N, 2) (full
        resolution), one step long, averaged over a band one footprint wide; NaN off the image."""
        n_along, n_across = REPEAT_SAMPLES
        length = np.linalg.norm(e, axis=1, keepdims=True)
        d = e / np.maximum(length, 1e-9)
        across = np.column_stack([-d[:, 1], d[:, 0]])
        t = (np.arange(n_along) + 0.5) / n_along - 0.5  # (L,) in steps
        q = ((np.arange(n_across) + 0.5) / n_across - 0.5) * self.footprint_px * self.factor
        pts = (
            starts[:, :, None, None, :]
            + t[None, None, :, None, None] * e[None, :, None, None, :]
            + q[None, None, None, :, None] * across[None, :, None, None, :]
        )  # (S, N, L, Q, 2) full resolution
        small = self.to_small(pts.reshape(-1, 2)).astype(np.float32)
        grey = self.grey
        assert grey is not None
        cols = n_along * n_across  # one map row per profile: OpenCV maps stay below 32767 rows
        vals = cv2.remap(
            grey,
            np.ascontiguousarray(small[:, 0].reshape(-1, cols)),
            np.ascontiguousarray(small[:, 1].reshape(-1, cols)),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=np.nan,
        ).reshape(pts.shape[:-1])
        h, w = grey.shape
        off = (small[:, 0] < 0) | (small[:, 0] > w - 1) | (small[:, 1] < 0) | (small[:, 1] > h - 1)
        vals = np.where(off.reshape(pts.shape[:-1]), np.nan, vals)
        return vals.mean(axis=3)

    def sample(self, uv: np.ndarray) -> np.ndarray:
        """Localisation values (N,) at pixels `uv` (N, 2), nearest downscaled pixel; NaN off the image."""
        L = self.localisation()
        uvs, ok = self.small_pixels(uv)
        out = np.full(len(uvs), np.nan)
        out[ok] = L[uvs[ok, 1], uvs[ok, 0]]
        return out

    def detect(self, threshold: float) -> tuple[np.ndarray, np.ndarray]:
        """Product-like peaks: pixels (M, 2) full resolution and their values (M,), strongest first."""
        L = self.localisation().astype(np.float32)
        k = max(3, int(round(0.6 * self.footprint_px)) | 1)
        big = max(5, int(round(1.2 * self.footprint_px)) | 1)
        nms = np.ones((k, k), np.uint8) if self.nms_kernel is None else self.nms_kernel
        dil = cv2.dilate(L, nms)
        ero = cv2.erode(L, np.ones((big, big), np.uint8))
        ring = cv2.dilate(
            L,
            _ring(0.4 * self.footprint_px, 0.6 * self.footprint_px),
            borderType=cv2.BORDER_REPLICATE,
        )
        peak = (dil <= L) & (threshold < L) & (L - ero > 0.25) & (L - ring > RING_MARGIN)
        v, u = np.nonzero(peak)
        vals = L[v, u]
        order = np.argsort(-vals)
        uv_small = np.column_stack([u, v]).astype(float)[order]
        uv_small += _subpixels(L, v[order], u[order])
        return self.to_full(uv_small) + self.offset, vals[order]


def repeat_value(step: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Presence-like values (N,) from repetition correlations (N,) (`Evidence.repetition`): >= 1
    the image repeats under the step and not under half of it, below 1 it does not, NaN
    cannot tell (either NaN, or it repeats under half the step nearly as well)."""
    step, half = np.asarray(step, dtype=float), np.asarray(half, dtype=float)
    out = np.full(step.shape, np.nan)
    known = np.isfinite(step) & np.isfinite(half)
    repeats = known & (step >= REPEAT_NCC) & (step - half >= REPEAT_MARGIN)
    breaks = known & (step < REPEAT_NCC)
    out[repeats] = 1.0 + (step - half)[repeats]
    out[breaks] = step[breaks]
    return out


def anchor_offset(ev: Evidence, clicks: np.ndarray, radius_frac: float = 0.25) -> np.ndarray:
    """(2,) pixels to add to a localisation peak to land where the labeller clicks a product:
    the median, over the seeds after the first (`clicks` (N, 2), the first is the template's own
    centre), of click minus the peak found near it. Zero without a template, where it locates
    fewer than 3 in 4 of the other seeds (peak >= ANCHOR_PEAK; two at least), or where their
    offsets disagree (spread above 0.1 footprint), reach past the square searched, or stay
    below 0.1 footprint (the clicks' own scatter)."""
    if ev.ncc is None or len(clicks) < 3:
        return np.zeros(2)
    saved, ev.offset = ev.offset, np.zeros(2)
    try:
        moved, peak = ev.locate(np.asarray(clicks, dtype=float)[1:], radius_frac)
    finally:
        ev.offset = saved
    ok = np.isfinite(peak) & (peak >= ANCHOR_PEAK)
    if ok.sum() < 2 or ok.mean() < 0.75:
        return np.zeros(2)  # the template does not locate the other products: nothing to learn
    diff = np.asarray(clicks, dtype=float)[1:][ok] - moved[ok]
    med = np.median(diff, axis=0)
    fp_full = ev.footprint_px * ev.factor
    spread = np.median(np.linalg.norm(diff - med, axis=1))
    reach = np.sqrt(2.0) * radius_frac * fp_full  # the corner of the square searched
    if spread > 0.1 * fp_full or np.linalg.norm(med) > reach:
        return np.zeros(2)  # the clicks disagree about where the peak sits on a product
    if np.linalg.norm(med) < 0.1 * fp_full:
        return np.zeros(2)  # within the clicks' own scatter: nothing to correct
    return med


def _subpixels(L: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(N, 2) offsets (du, dv) in (-0.5, 0.5) of parabolas through peaks (v, u) and their neighbours."""
    h, w = L.shape
    out = np.zeros((len(v), 2))
    for axis, (dv, du) in enumerate(((0, 1), (1, 0))):
        ok = (u - du >= 0) & (u + du < w) & (v - dv >= 0) & (v + dv < h)
        a = L[np.clip(v - dv, 0, h - 1), np.clip(u - du, 0, w - 1)].astype(float)
        b = L[v, u].astype(float)
        c = L[np.clip(v + dv, 0, h - 1), np.clip(u + du, 0, w - 1)].astype(float)
        denom = a - 2 * b + c
        good = ok & np.isfinite(denom) & (denom < -1e-9)
        with np.errstate(divide="ignore", invalid="ignore"):
            off = np.where(good, 0.5 * (a - c) / np.where(good, denom, -1.0), 0.0)
        out[:, axis] = np.clip(off, -0.5, 0.5)
    return out


def build_evidence(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    plane: Plane,
    footprint_px: float,
    template_uv: np.ndarray | None,
    tol: float,
    seeds_uv: np.ndarray | None = None,
    footprint_box: tuple[float, float, float] | None = None,
    appearance: Appearance | None = None,
) -> Evidence:
    """Evidence maps for a scan. footprint_px : the product's smaller side in full-resolution pixels;
    template_uv : (2,) the first seed's pixel; tol : metres from the plane that still count as top face;
    seeds_uv : (N, 2) every seed's pixel, whose look the sites are compared with (None: no appearance).
    footprint_box : (a_px, b_px, angle) an elongated product's sides in full-resolution pixels and the
    image angle (radians) of side a; the depth matched filter is then that rectangle, so that it
    peaks at a bar's centre instead of anywhere along it. appearance : the map of an earlier call on
    the same scan, footprint and seeds (`Evidence.appearance`), not computed again.
    """
    H, W = depth_m.shape
    if not np.isfinite(footprint_px) or footprint_px <= 0:
        raise GridRangeError(
            f"product footprint: expected a positive size in pixels, got {footprint_px}"
        )
    # a product larger than the scan is looked for as one the size of the scan
    footprint_px = float(min(footprint_px, max(H, W)))
    footprint_box = footprint_box_in_use(footprint_box, (H, W))
    scale_px = footprint_px
    if footprint_box is not None and max(footprint_box[:2]) > 2.0 * min(footprint_box[:2]):
        # a bar: its area sets the scale, not its width
        scale_px = max(footprint_px, 0.6 * float(np.sqrt(footprint_box[0] * footprint_box[1])))
    # one evidence cell per TARGET_PX of the product, but never fewer than 8 cells across the scan
    # (a template's product can be larger than the scan it is applied to)
    f = int(np.clip(round(scale_px / TARGET_PX), 1, max(1, min(H, W) // 8)))
    h, w = H // f, W // f
    crop = rgb if (h * f, w * f) == (H, W) else np.ascontiguousarray(rgb[: h * f, : w * f])
    small_rgb = cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32)
    depth = depth_m[f // 2 : h * f : f, f // 2 : w * f : f][:h, :w]
    plane_depth = _plane_depth(camera, plane, (H, W), f, (h, w))
    valid = np.isfinite(depth).astype(np.float32)
    top = (np.abs(np.nan_to_num(depth, nan=-1.0) - plane_depth) < tol).astype(np.float32) * valid
    fp = footprint_px / f
    side = max(3, int(round(0.75 * fp)) | 1)  # a square of the area of a disc of radius 0.42 fp
    if footprint_box is not None and max(footprint_box[:2]) > 1.3 * min(footprint_box[:2]):
        a = max(3, int(round(0.75 * footprint_box[0] / f)) | 1)
        b = max(3, int(round(0.75 * footprint_box[1] / f)) | 1)
        cover, hits = _rotated_box_sums(valid, top, (a, b), footprint_box[2])
        area = a * b
    else:
        border = cv2.BORDER_CONSTANT
        cover = cv2.boxFilter(valid, -1, (side, side), normalize=False, borderType=border)
        hits = cv2.boxFilter(top, -1, (side, side), normalize=False, borderType=border)
        area = side * side
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = hits / np.maximum(cover, 1e-6)
    wide = max(3, int(round(CONTRAST_FOOTPRINTS * fp)) | 1)
    off_face = valid - top
    near_valid = cv2.boxFilter(valid, -1, (wide, wide), borderType=cv2.BORDER_REPLICATE)
    near_off = cv2.boxFilter(off_face, -1, (wide, wide), borderType=cv2.BORDER_REPLICATE)
    contrast = near_off > MIN_CONTRAST_SHARE * np.maximum(near_valid, 1e-6)
    depth_match = np.where((cover > 0.15 * area) & contrast, ratio, np.nan).astype(np.float32)
    centre = None if template_uv is None else (np.asarray(template_uv) - (f - 1) / 2) / f
    halves, nms_kernel = None, None
    if footprint_box is not None and max(footprint_box[:2]) > 1.3 * min(footprint_box[:2]):
        c, sn = abs(np.cos(footprint_box[2])), abs(np.sin(footprint_box[2]))
        fa, fb = footprint_box[0] / f, footprint_box[1] / f
        halves = (0.5 * (fa * c + fb * sn), 0.5 * (fa * sn + fb * c))
        nms_kernel = _rotated_rect(0.8 * fa, 0.8 * fb, footprint_box[2])
    ncc = None if centre is None else _template_ncc(small_rgb, centre, fp, halves)
    shape_ncc = None
    if (
        seeds_uv is not None
        and len(seeds_uv) >= SHAPE_SEEDS
        and not _depth_tells_at(depth_match, seeds_uv, f)
    ):
        seeds_small = (np.asarray(seeds_uv, dtype=float) - (f - 1) / 2) / f
        square = footprint_box is None or max(footprint_box[:2]) <= 1.3 * min(footprint_box[:2])
        shape = shape_template(small_rgb, seeds_small, fp, halves, quarter_turns=square)
        r = max(1, int(round(0.18 * fp)))
        first_share = (
            0.0 if ncc is None else float(np.mean(_peaks_near(ncc, seeds_small[1:], r)[0]))
        )
        shape_share = 0.0 if shape is None else float(np.mean(shape.located))
        # the shape speaks only where it finds the seeds (each from the others' template) more
        # often than the first seed's own patch does: prints that differ from product to product
        first_peak = -1.0
        if ncc is not None:
            first_peak = float(np.mean(_peaks_near(ncc, seeds_small[1:], r)[1]))
        shape_peak = -1.0 if shape is None else float(np.mean(shape.peaks))
        # the shape speaks only where it matches the seeds (each from the others' template) better
        # than the first seed's own patch matches them, and locates at least as many: products
        # whose print differs from one to the next (markers in many colours)
        if (
            shape is not None
            and shape_peak > first_peak
            and shape_share >= max(first_share, SHAPE_SHARE)
        ):
            shape_ncc = shape.ncc()
        logger.debug(
            "shape template: locates %.2f of the seeds (peak %.2f), first patch %.2f (%.2f)",
            shape_share,
            shape_peak,
            first_share,
            first_peak,
        )
    if appearance is None and seeds_uv is not None and len(seeds_uv):
        seeds_small = (np.asarray(seeds_uv, dtype=float) - (f - 1) / 2) / f
        box_small = None
        if footprint_box is not None and max(footprint_box[:2]) > 1.3 * min(footprint_box[:2]):
            box_small = (footprint_box[0] / f, footprint_box[1] / f, footprint_box[2])
        appearance = appearance_map(small_rgb, seeds_small, fp, box_small)
    ev = Evidence(
        factor=f,
        footprint_px=fp,
        valid=valid,
        depth_match=depth_match,
        ncc=ncc,
        shape_ncc=shape_ncc,
        appearance=appearance,
        depth_contrast=float(np.mean(np.isfinite(depth_match))),
        nms_kernel=nms_kernel,
    )
    ev.image_grey = cv2.cvtColor(small_rgb, cv2.COLOR_RGB2GRAY)
    if seeds_uv is not None and _blind_at_seeds(ev, np.asarray(seeds_uv, dtype=float)):
        ev.grey = ev.image_grey
    return ev


def footprint_box_in_use(
    footprint_box: tuple[float, float, float] | None, shape: tuple[int, int]
) -> tuple[float, float, float] | None:
    """The footprint box (a_px, b_px, angle) that `build_evidence` works with on a scan of `shape`
    (H, W): scaled down to fit the scan, and None unless one side is more than 1.3 times the other
    (a squarer product's evidence is that of its smaller side alone). Two boxes with the same box
    in use give the same evidence: a squarish product's two orders of its sides need one."""
    if footprint_box is None:
        return None
    a_px, b_px, angle = footprint_box
    scale = min(1.0, max(shape) / max(a_px, b_px, 1e-9))
    a_px, b_px = a_px * scale, b_px * scale
    return (a_px, b_px, angle) if max(a_px, b_px) > 1.3 * min(a_px, b_px) else None


def _blind_at_seeds(ev: Evidence, seeds_uv: np.ndarray) -> bool:
    """Whether depth, template and look cannot tell at most of the clicked products: presence is
    NaN at more than half of the seeds after the first (the template's own). Only then does the
    image's repetition speak (`Evidence.repetition`)."""
    others = seeds_uv.reshape(-1, 2)[1:]
    if len(others) == 0:
        return False
    return float(np.mean(~np.isfinite(ev.presence(others, radius_frac=0.25)))) > 0.5


def _depth_tells_at(depth_match: np.ndarray, seeds_uv: np.ndarray, f: int) -> bool:
    """Whether depth has contrast (its matched filter is known) at most of the seeds (full-resolution
    pixels (N, 2)) on evidence maps downscaled by `f`: depth then locates the products' top faces
    whatever their print, and the seeds' shape is not needed."""
    h, w = depth_match.shape
    idx = np.round((np.asarray(seeds_uv, dtype=float) - (f - 1) / 2) / f).astype(int)
    idx = np.clip(idx, 0, [w - 1, h - 1])
    return bool(np.mean(np.isfinite(depth_match[idx[:, 1], idx[:, 0]])) > 0.5)


def _rotated_rect(a: float, b: float, angle: float) -> np.ndarray:
    """uint8 kernel of a rectangle with sides `a` (at image angle `angle`) and `b` pixels."""
    r = int(np.ceil(0.5 * np.hypot(a, b))) + 1
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    c, s = np.cos(angle), np.sin(angle)
    along, across = x * c + y * s, -x * s + y * c
    return ((np.abs(along) <= 0.5 * a) & (np.abs(across) <= 0.5 * b)).astype(np.uint8)


def _rotated_box_sums(valid: np.ndarray, top: np.ndarray, sides: tuple[int, int], angle: float):
    """Sums of `valid` and `top` (h, w) over a rectangle of `sides` (along, across) pixels whose first
    side points at image angle `angle`: both images turned by -angle on a canvas that holds them,
    box-filtered, and turned back."""
    h, w = valid.shape
    diag = int(np.ceil(np.hypot(h, w))) + 2
    centre = (diag / 2.0, diag / 2.0)
    shift = np.array([[1.0, 0.0, (diag - w) / 2.0], [0.0, 1.0, (diag - h) / 2.0]])
    rot = cv2.getRotationMatrix2D(centre, float(np.degrees(angle)), 1.0)
    fwd = np.vstack([rot, [0, 0, 1]]) @ np.vstack([shift, [0, 0, 1]])
    inv = np.linalg.inv(fwd)[:2]
    out = []
    for img in (valid, top):
        turned = cv2.warpAffine(img, fwd[:2], (diag, diag), flags=cv2.INTER_NEAREST)
        summed = cv2.boxFilter(turned, -1, sides, normalize=False, borderType=cv2.BORDER_CONSTANT)
        out.append(cv2.warpAffine(summed, inv, (w, h), flags=cv2.INTER_LINEAR))
    return out[0], out[1]


def appearance_maps(small_rgb: np.ndarray, fp: float) -> np.ndarray:
    """(h, w, 7) float32 descriptor at every pixel of a downscaled image whose products are `fp` px
    across: chromaticity (2) in the disc of radius ~0.3 fp and in the ring out to ~0.5 fp, the disc's
    log-brightness against the ring's, and the mean log-gradient magnitude in disc and ring. Means
    over squares of the disc's and ring's areas (box filters): nearly the same at any yaw."""
    rgb = small_rgb.astype(np.float32) + 1.0
    total = _channel_sum(rgb)
    chroma = rgb[..., :2] / total[..., None]
    log_i = np.log(total)
    gx = cv2.Sobel(log_i, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(log_i, cv2.CV_32F, 0, 1, ksize=3)
    grad = np.sqrt(gx * gx + gy * gy)
    inner = max(3, int(round(0.55 * fp)) | 1)
    outer = max(inner + 2, int(round(0.9 * fp)) | 1)
    stack = np.dstack([chroma, log_i, grad]).astype(np.float32, copy=False)
    a_in = cv2.boxFilter(stack, -1, (inner, inner), borderType=cv2.BORDER_REPLICATE)
    s_out = cv2.boxFilter(
        stack, -1, (outer, outer), normalize=False, borderType=cv2.BORDER_REPLICATE
    )
    ring = (s_out - a_in * inner * inner) / float(outer * outer - inner * inner)
    return np.dstack(
        [a_in[..., :2], ring[..., :2], a_in[..., 2] - ring[..., 2], a_in[..., 3], ring[..., 3]]
    ).astype(np.float32, copy=False)  # float32 already: no second copy of the whole map


@dataclass
class Appearance:
    """How much sites look like the clicked products, computed only where asked (`at`).

    z : (h', w', F) float32 descriptors in units of each feature's spread over the scan, on an image
    `scale` times coarser than the evidence maps; seeds : (K, F) one descriptor per distinct look among
    the seeds; bound : the distance within which a site looks like a product.
    """

    z: np.ndarray
    seeds: np.ndarray
    bound: float
    scale: int = 1

    learned: LearnedLook | None = None  # the scan's own discriminant, when it tells
    distance_tells: bool = True  # whether the nearest-seed distance tells (not too common)
    _ratio: np.ndarray | None = None  # (h', w') float32 `at` of every pixel, computed once
    _near: np.ndarray | None = None
    _learned: np.ndarray | None = None

    def ratio_map(self) -> np.ndarray:
        """(h', w') float32 evidence of the look at every pixel, >= 1 alike, < APPEARANCE_ABSENT
        unlike: the geometric mean of `learned_ratio` and `distance_ratio`, or whichever of the
        two tells (the nearest-seed look does not when most of the scan is alike). One pass over
        the map per suggestion, so that each `at` is a lookup."""
        if self._ratio is None:
            near = self.distance_ratio() if self.distance_tells else None
            if self.learned is None:
                self._ratio = near
            else:
                learned = self.learned_ratio()
                self._ratio = learned if near is None else np.sqrt(learned * near)
        assert self._ratio is not None
        return self._ratio

    def learned_ratio(self) -> np.ndarray:
        """(h', w') float32 4 ** score of the learned look (`LearnedLook.score_map`): >= 1 from
        half-way between the held-out seeds' and their negatives' medians, < 0.5 a quarter of the
        way from the negatives'; "present" only where the score is isolated (a line or an edge
        that scores alike is no product centre)."""
        if self._learned is None:
            assert self.learned is not None
            r = np.exp2(np.clip(2.0 * self.learned.score_map(), -8.0, 8.0))
            centre = self.learned.isolated() & self.learned.within_reach()
            r = np.where(centre, r, np.minimum(r, 0.99))
            self._learned = r.astype(np.float32)
        return self._learned

    def distance_ratio(self) -> np.ndarray:
        """(h', w') float32 bound / distance to the nearest seed's look at every pixel."""
        if self._near is None:
            h, w, f = self.z.shape
            flat = self.z.reshape(-1, f)
            seeds = self.seeds.astype(np.float32)
            # |z - s|^2 = |z|^2 - 2 z.s + |s|^2: every pixel against every seed in one product
            # (einsum, not a BLAS product: OpenBLAS threads spinning on this small a job cost more
            # than they save, 70 ms wall per suggestion against 30)
            cross = np.einsum("kf,nf->kn", -2.0 * seeds, flat)  # (K, N)
            cross += np.einsum("ij,ij->i", seeds, seeds)[:, None]
            d2 = cross[0]
            for row in cross[1:]:
                np.minimum(d2, row, out=d2)
            d2 = np.maximum(d2 + np.einsum("ij,ij->i", flat, flat), 0.0)
            dist = np.sqrt(d2 / f)
            self._near = (self.bound / np.maximum(dist, 1e-6)).astype(np.float32).reshape(h, w)
        return self._near

    def at(self, rows: np.ndarray, cols: np.ndarray, which: str = "both") -> np.ndarray:
        """The look's evidence at evidence-map pixels (float32, same shape as `rows`), >= 1 alike:
        `ratio_map` ("both"), `distance_ratio` ("nearest") or `learned_ratio` ("learned")."""
        if which == "nearest":
            ratio = self.distance_ratio()
        elif which == "learned":
            ratio = self.learned_ratio()
        else:
            ratio = self.ratio_map()
        h, w = ratio.shape
        r = np.clip(np.asarray(rows) // self.scale, 0, h - 1)
        c = np.clip(np.asarray(cols) // self.scale, 0, w - 1)
        return ratio[r, c]


def appearance_map(
    small_rgb: np.ndarray,
    seeds_small: np.ndarray,
    fp: float,
    box: tuple[float, float, float] | None = None,
) -> Appearance | None:
    """The seeds' look over a downscaled image whose products are `fp` px across (`Appearance`, with
    products about APPEARANCE_PX across); None when most of the scan looks alike or no seed is on it.
    The bound is the larger of APPEARANCE_FLOOR and APPEARANCE_LOO x the seeds' largest
    leave-one-out distance (mixed flavours widen it)."""
    k = max(1, int(round(fp / APPEARANCE_PX)))
    img = small_rgb
    if k > 1:
        img = cv2.resize(
            small_rgb,
            (small_rgb.shape[1] // k, small_rgb.shape[0] // k),
            interpolation=cv2.INTER_AREA,
        )
        seeds_small = (seeds_small - (k - 1) / 2) / k
    learned = _learned(
        img, seeds_small, fp / k, None if box is None else (box[0] / k, box[1] / k, box[2])
    )
    desc = appearance_maps(img, fp / k)
    h, w = desc.shape[:2]
    idx = np.round(seeds_small).astype(int)
    inside = (idx[:, 0] >= 0) & (idx[:, 0] < w) & (idx[:, 1] >= 0) & (idx[:, 1] < h)
    if not np.any(inside):
        return None
    idx = idx[inside]
    sample = desc[::3, ::3].reshape(-1, desc.shape[2])
    spread = 1.4826 * np.median(np.abs(sample - np.median(sample, axis=0)), axis=0)
    spread = np.maximum(spread, [0.004, 0.004, 0.004, 0.004, 0.03, 0.02, 0.02])
    z = (desc / spread).astype(np.float32)
    seeds = z[idx[:, 1], idx[:, 0]]
    gaps = np.sqrt(((seeds[:, None] - seeds[None]) ** 2).sum(axis=2) / z.shape[2])
    bound = APPEARANCE_FLOOR
    if len(seeds) >= 2:
        bound = max(
            bound, APPEARANCE_LOO * float(np.max((gaps + np.eye(len(seeds)) * 1e9).min(axis=1)))
        )
    # seeds that look alike give the same distances: one stands for each group
    keep = [n for n in range(len(seeds)) if not np.any(gaps[n, :n] < 0.25)]
    look = Appearance(z=z, seeds=seeds[keep], bound=bound, scale=k, learned=learned)
    near = look.distance_ratio()[::3, ::3]
    look.distance_tells = float(np.mean(near >= 1.0)) <= APPEARANCE_TOO_COMMON
    if not look.distance_tells and learned is None:
        return None
    return look


def _learned(img, seeds, fp: float, box) -> LearnedLook | None:
    """The scan's own discriminant (`pickgrid.grid.learned`) over its standardised features."""
    feats = feature_maps(img, fp)
    stride = max(1, int(np.sqrt(feats.shape[0] * feats.shape[1] / 1500.0)))
    sample = feats[::stride, ::stride].reshape(-1, feats.shape[2])
    spread = 1.4826 * np.median(np.abs(sample - np.median(sample, axis=0)), axis=0)
    z = (feats / np.maximum(spread, 1e-3)).astype(np.float32)
    return learn_look(z, seeds, fp, box)


def _ring(inner: float, outer: float) -> np.ndarray:
    """uint8 kernel of the pixels between `inner` and `outer` pixels from the centre."""
    r = max(1, int(np.ceil(outer)))
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    d = np.hypot(x, y)
    return ((d >= inner) & (d <= max(outer, inner + 1))).astype(np.uint8)


def _plane_depth(
    camera: CameraModel, plane: Plane, full: tuple[int, int], f: int, small: tuple[int, int]
) -> np.ndarray:
    """(h, w) z-depth (metres) at which each downscaled pixel's ray meets `plane`."""
    key = (camera.K.tobytes(), camera.distortion.tobytes(), full, f)
    xy = _RAY_CACHE.get(key)
    if xy is None:
        h, w = small
        v, u = np.mgrid[0:h, 0:w]
        uv = np.column_stack([u.ravel(), v.ravel()]) * f + (f - 1) / 2.0
        xy = camera.normalized(uv).reshape(h, w, 2)
        if len(_RAY_CACHE) > 16:
            _RAY_CACHE.clear()
        _RAY_CACHE[key] = xy
    R, t = camera.T_world_camera[:3, :3], camera.T_world_camera[:3, 3]
    n_c = R.T @ plane.normal
    offset = float(n_c @ (R.T @ (plane.point - t)))
    denom = xy[..., 0] * n_c[0] + xy[..., 1] * n_c[1] + n_c[2]
    with np.errstate(divide="ignore"):
        z = offset / denom
    return np.where(z > 0, z, np.nan)


def _template_ncc(
    small_rgb: np.ndarray,
    centre: np.ndarray,
    fp: float,
    halves: tuple[float, float] | None = None,
) -> np.ndarray | None:
    """NCC map (h, w), centred on each pixel, of the footprint-sized patch at `centre` (small pixels);
    halves : (x, y) half-sizes of an elongated product's bounding box (default: the smaller side)."""
    h, w = small_rgb.shape[:2]
    half = max(3, int(round(0.5 * fp)))
    hx, hy = (
        (half, half) if halves is None else (max(3, round(halves[0])), max(3, round(halves[1])))
    )
    u, v = int(round(centre[0])), int(round(centre[1]))
    if u - hx < 0 or v - hy < 0 or u + hx >= w or v + hy >= h:
        return None
    patch = small_rgb[v - hy : v + hy + 1, u - hx : u + hx + 1]
    inner = max(1, int(round(0.3 * fp)))  # texture must be on the product, not only its outline
    core = small_rgb[v - inner : v + inner + 1, u - inner : u + inner + 1]
    if float(core.reshape(-1, 3).std(axis=0).max()) < MIN_TEXTURE:
        return None
    grey = cv2.cvtColor(small_rgb, cv2.COLOR_RGB2GRAY)
    tmpl = cv2.cvtColor(np.ascontiguousarray(patch), cv2.COLOR_RGB2GRAY)
    res = cv2.matchTemplate(grey, tmpl, cv2.TM_CCOEFF_NORMED)
    res = np.nan_to_num(res, nan=-1.0)
    # NCC normalises contrast away: on a nearly plain window (table, background, shadow) it
    # correlates noise. A window with less than MATCH_CONTRAST of the patch's spread is no match.
    win = (2 * hx + 1, 2 * hy + 1)
    mean = cv2.boxFilter(grey, cv2.CV_32F, win, borderType=cv2.BORDER_REPLICATE)
    sq = cv2.boxFilter(grey * grey, cv2.CV_32F, win, borderType=cv2.BORDER_REPLICATE)
    spread = np.sqrt(np.maximum(sq - mean * mean, 0.0))
    plain = spread[hy : hy + res.shape[0], hx : hx + res.shape[1]] < MATCH_CONTRAST * float(
        tmpl.std()
    )
    res = np.where(plain, -1.0, res)
    out = np.full((h, w), -1.0, dtype=np.float32)
    out[hy : hy + res.shape[0], hx : hx + res.shape[1]] = res
    return out


def _channel_sum(img: np.ndarray) -> np.ndarray:
    """(h, w) sum over the 3 channels of an image (h, w, 3): the values of img.sum(axis=2), added
    in the same order, but one pass per channel (a reduction over a last axis this short costs
    about 8 times as much: 10 ms against 1.3 on a 600 x 800 image)."""
    return img[..., 0] + img[..., 1] + img[..., 2]


def _channel_max(img: np.ndarray) -> np.ndarray:
    """(h, w) largest of the 3 channels of an image (h, w, 3), NaN where one is: the values of
    img.max(axis=2) at a fifteenth of its cost (17 ms against 1 on a 600 x 800 image)."""
    return np.maximum(np.maximum(img[..., 0], img[..., 1]), img[..., 2])


def contrast_normalised(small_rgb: np.ndarray, fp: float) -> np.ndarray:
    """(h, w) float32: each colour channel minus its local mean over its local spread (squares of
    about two footprints), the largest of the three. A product's outline, the gaps around it and
    its highlights come out alike whatever its colour; the print's hue does not count."""
    side = max(3, int(round(2.0 * fp)) | 1)
    img = small_rgb.astype(np.float32)
    mean = cv2.boxFilter(img, -1, (side, side), borderType=cv2.BORDER_REFLECT)
    sq = cv2.boxFilter(img * img, -1, (side, side), borderType=cv2.BORDER_REFLECT)
    spread = np.sqrt(np.maximum(sq - mean * mean, 1.0))
    return _channel_max((img - mean) / spread).astype(np.float32)


@dataclass
class ShapeTemplate:
    """The seeds' mean shape (`shape_template`): img (h, w) the contrast-normalised scan, tmpl the
    template (2 hy + 1, 2 hx + 1), and per seed on the image whether the template of the other
    seeds locates it (located (K,) bool) and its peak there (peaks (K,)); plain (h, w) bool where
    the scan's own contrast over the template's window is below MATCH_CONTRAST of the seeds'."""

    img: np.ndarray
    tmpl: np.ndarray
    located: np.ndarray
    peaks: np.ndarray
    plain: np.ndarray

    def ncc(self) -> np.ndarray:
        """(h, w) float32 NCC of the template centred on every pixel; -1 where it does not fit and
        on plain windows (contrast normalisation would make noise on a plain frame look like an
        outline)."""
        return np.where(self.plain, -1.0, _ncc_map(self.img, self.tmpl)).astype(np.float32)


def _shape_patches(
    img: np.ndarray, seeds_small: np.ndarray, hx: int, hy: int, turns: tuple[int, ...]
) -> list[list[np.ndarray]]:
    """Per seed (seeds_small (N, 2), small pixels) its standardised (2 hy + 1, 2 hx + 1) patches of
    `img`, one per quarter turn in `turns`; an empty list for a seed too near the border."""
    h, w = img.shape
    out: list[list[np.ndarray]] = []
    for u, v in np.round(np.asarray(seeds_small, dtype=float)).astype(int):
        if u - hx < 0 or v - hy < 0 or u + hx >= w or v + hy >= h:
            out.append([])
            continue
        p = img[v - hy : v + hy + 1, u - hx : u + hx + 1]
        p = (p - p.mean()) / max(float(p.std()), 1e-6)
        out.append([np.rot90(p, k) for k in turns])
    return out


def _ncc_map(img: np.ndarray, tmpl: np.ndarray) -> np.ndarray:
    """(h, w) float32 NCC of `tmpl` centred on each pixel of `img`, -1 where it does not fit."""
    h, w = img.shape
    hy, hx = tmpl.shape[0] // 2, tmpl.shape[1] // 2
    out = np.full((h, w), -1.0, dtype=np.float32)
    if h < tmpl.shape[0] or w < tmpl.shape[1]:
        return out
    res = np.nan_to_num(
        cv2.matchTemplate(img, tmpl.astype(np.float32), cv2.TM_CCOEFF_NORMED), nan=-1.0
    )
    out[hy : hy + res.shape[0], hx : hx + res.shape[1]] = res
    return out


def _distinct_peak(win: np.ndarray) -> tuple[bool, float]:
    """Whether a window of a template map holds a distinct peak (>= LOCATED_PEAK, MIN_CONTRAST
    above the window's median), and that peak."""
    peak = float(win.max())
    return peak >= LOCATED_PEAK and peak - float(np.median(win)) >= MIN_CONTRAST, peak


def _peaks_near(m: np.ndarray, uv: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool: whether map `m` (h, w) has a distinct peak within `r` small pixels of each of `uv`
    (N, 2) small pixels (`_distinct_peak`), and (N,) those peaks (-1 off the map)."""
    out, peaks = np.zeros(len(uv), dtype=bool), np.full(len(uv), -1.0)
    for k, (u, v) in enumerate(np.round(np.asarray(uv, dtype=float)).astype(int)):
        win = m[max(v - r, 0) : v + r + 1, max(u - r, 0) : u + r + 1]
        if win.size:
            out[k], peaks[k] = _distinct_peak(win)
    return out, peaks


def shape_template(
    small_rgb: np.ndarray,
    seeds_small: np.ndarray,
    fp: float,
    halves: tuple[float, float] | None = None,
    quarter_turns: bool = True,
) -> ShapeTemplate | None:
    """The seeds' mean shape template, checked leave-one-out on the seeds; None with fewer than 2
    seeds on the image.

    Every seed's patch (seeds_small (N, 2), small pixels; footprint-sized, `halves` as in
    `_template_ncc`) of the contrast-normalised image (`contrast_normalised`) is standardised,
    turned by 0 and 180 degrees (and 90, 270 with `quarter_turns`: a square or round footprint
    turns freely) and averaged: one print's colour and pattern average out, the product's outline
    and the gaps around it stay. Each seed is then looked for with the template of the others
    only (a peak within 0.18 footprints), on a window around it, not over the whole scan."""
    half = max(3, int(round(0.5 * fp)))
    hx, hy = (
        (half, half) if halves is None else (max(3, round(halves[0])), max(3, round(halves[1])))
    )
    if quarter_turns:
        hx = hy = max(hx, hy)
    img = contrast_normalised(small_rgb, fp)
    patches = _shape_patches(img, seeds_small, hx, hy, (0, 1, 2, 3) if quarter_turns else (0, 2))
    have = [k for k, p in enumerate(patches) if p]
    if len(have) < 2:
        return None
    r = max(1, int(round(0.18 * fp)))
    padded = cv2.copyMakeBorder(img, hy + r, hy + r, hx + r, hx + r, cv2.BORDER_REFLECT)
    located, peaks = np.zeros(len(have), dtype=bool), np.zeros(len(have))
    for n, k in enumerate(have):  # leave-one-out: a template of the others must find this seed
        others = np.mean([q for j in have if j != k for q in patches[j]], axis=0)
        u, v = np.round(np.asarray(seeds_small, dtype=float)[k]).astype(int)
        crop = padded[v : v + 2 * (hy + r) + 1, u : u + 2 * (hx + r) + 1]
        res = cv2.matchTemplate(crop, others.astype(np.float32), cv2.TM_CCOEFF_NORMED)
        located[n], peaks[n] = _distinct_peak(np.nan_to_num(res, nan=-1.0))
    tmpl = np.mean([q for k in have for q in patches[k]], axis=0).astype(np.float32)
    if float(tmpl.std()) < 1e-3:
        return None
    rgb = small_rgb.astype(np.float32)
    win = (2 * hx + 1, 2 * hy + 1)
    mean = cv2.boxFilter(rgb, -1, win, borderType=cv2.BORDER_REFLECT)
    sq = cv2.boxFilter(rgb * rgb, -1, win, borderType=cv2.BORDER_REFLECT)
    spread = _channel_max(np.sqrt(np.maximum(sq - mean * mean, 0.0)))
    idx = np.round(np.asarray(seeds_small, dtype=float)[have]).astype(int)
    seed_spread = float(np.median(spread[idx[:, 1], idx[:, 0]]))
    plain = spread < MATCH_CONTRAST * seed_spread
    return ShapeTemplate(img=img, tmpl=tmpl, located=located, peaks=peaks, plain=plain)
