"""What the scan itself says about where products are: top-face depth and the first seed's look.

Everything is computed once per suggestion on a downscaled copy of the scan (products about
`TARGET_PX` pixels across), so that a 1280x720 scan costs a few milliseconds:

- top : pixels whose depth lies on the pick-face plane (within `tol` metres), valid : depth present;
- depth_match : the share of valid pixels that are top face inside a disc of the product's footprint,
  a matched filter that peaks at the centre of every separated product;
- ncc : normalised cross-correlation with the patch around the first seed (when it has texture).

`presence` says whether a product stands at a pixel (NaN: the scan cannot tell), `locate` moves a
pixel onto the product seen nearby, `detect` lists every product-like peak.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from pickgrid.geometry import CameraModel
from pickgrid.geometry.plane import Plane

logger = logging.getLogger(__name__)

TARGET_PX = 18.0  # product footprint in pixels after downscaling
MIN_TEXTURE = 6.0  # 8-bit standard deviation below which the seed patch has no texture to match
NCC_PRESENT = 0.55  # correlation above which the template says "product here"
DEPTH_PRESENT = 0.6  # share of top-face pixels above which depth says "product here"
RING_MARGIN = 0.03  # a detection stands this far above every value half a footprint away
MIN_CONTRAST = 0.1  # a snap target must stand this far above the median of its search window
_RAY_CACHE: dict[tuple, np.ndarray] = {}


@dataclass
class Evidence:
    factor: int
    footprint_px: float  # product footprint (smaller side) in downscaled pixels
    valid: np.ndarray  # (h, w) float32 share of valid depth
    depth_match: np.ndarray  # (h, w) float32, NaN where there is (almost) no depth
    ncc: np.ndarray | None  # (h, w) float32 in [-1, 1], or None without texture
    _localisation: np.ndarray | None = None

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

    def _windows(self, uv: np.ndarray, radius_frac: float):
        """Square windows around pixels `uv` (N, 2): row and column indices (N, k, k) clipped to the
        image, whether each sample is really inside (N, k, k), and whether the centre is (N,)."""
        uvs = np.round(self.to_small(uv)).astype(int).reshape(-1, 2)
        h, w = self.shape
        r = max(1, int(round(radius_frac * self.footprint_px)))
        off = np.arange(-r, r + 1)
        rows, cols = np.broadcast_arrays(
            uvs[:, 1, None, None] + off[None, :, None], uvs[:, 0, None, None] + off[None, None, :]
        )
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        centre = (uvs[:, 0] >= 0) & (uvs[:, 0] < w) & (uvs[:, 1] >= 0) & (uvs[:, 1] < h)
        return np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1), inside, centre

    def presence(self, uv: np.ndarray, radius_frac: float = 0.2) -> np.ndarray:
        """(N,) evidence of a product at pixels `uv` (N, 2), scaled so that >= 1 means "present".

        The best cue within radius_frac * footprint; depth that shows no top face there overrules the
        template. NaN: the scan cannot tell (no depth, no texture, off the image).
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
        out = np.where(np.isfinite(d) & (d < 0.5), d, np.fmax(d, c))
        out[~centre] = np.nan
        return out

    def locate(self, uv: np.ndarray, radius_frac: float) -> tuple[np.ndarray, np.ndarray]:
        """Move pixels `uv` (N, 2) to the localisation peak within radius_frac * footprint.

        Returns the new pixels (N, 2), full resolution, sub-pixel, and the peak values (N,); NaN
        (pixel left as it is) off the image or where the window is flat (nothing distinct to snap to).
        """
        out = np.array(uv, dtype=float, copy=True).reshape(-1, 2)
        score = np.full(len(out), np.nan)
        if len(out) == 0:
            return out, score
        L = self.localisation()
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
        for k in np.nonzero(ok)[0]:
            sub = [pu[k] + _subpixel(L, pv[k], pu[k], 1), pv[k] + _subpixel(L, pv[k], pu[k], 0)]
            out[k] = self.to_full(np.array(sub))
            score[k] = float(peak[k])
        return out, score

    def sample(self, uv: np.ndarray) -> np.ndarray:
        """Localisation values (N,) at pixels `uv` (N, 2), nearest downscaled pixel; NaN off the image."""
        L = self.localisation()
        h, w = L.shape
        uvs = np.round(self.to_small(uv)).astype(int).reshape(-1, 2)
        ok = (
            np.all(np.isfinite(uv), axis=1)
            & (uvs[:, 0] >= 0)
            & (uvs[:, 0] < w)
            & (uvs[:, 1] >= 0)
            & (uvs[:, 1] < h)
        )
        out = np.full(len(uvs), np.nan)
        out[ok] = L[uvs[ok, 1], uvs[ok, 0]]
        return out

    def detect(self, threshold: float) -> tuple[np.ndarray, np.ndarray]:
        """Product-like peaks: pixels (M, 2) full resolution and their values (M,), strongest first."""
        L = self.localisation().astype(np.float32)
        k = max(3, int(round(0.6 * self.footprint_px)) | 1)
        big = max(5, int(round(1.2 * self.footprint_px)) | 1)
        dil = cv2.dilate(L, np.ones((k, k), np.uint8))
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
        for n, (pu, pv) in enumerate(uv_small.astype(int)):
            uv_small[n] += [_subpixel(L, pv, pu, 1), _subpixel(L, pv, pu, 0)]
        return self.to_full(uv_small), vals[order]


def _subpixel(L: np.ndarray, v: int, u: int, axis: int) -> float:
    """Offset in (-0.5, 0.5) of a parabola through the peak and its two neighbours along `axis`."""
    h, w = L.shape
    if axis == 1 and 0 < u < w - 1:
        a, b, c = L[v, u - 1], L[v, u], L[v, u + 1]
    elif axis == 0 and 0 < v < h - 1:
        a, b, c = L[v - 1, u], L[v, u], L[v + 1, u]
    else:
        return 0.0
    denom = a - 2 * b + c
    if not np.isfinite(denom) or denom >= -1e-9:
        return 0.0
    return float(np.clip(0.5 * (a - c) / denom, -0.5, 0.5))


def build_evidence(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    plane: Plane,
    footprint_px: float,
    template_uv: np.ndarray | None,
    tol: float,
) -> Evidence:
    """Evidence maps for a scan. footprint_px : the product's smaller side in full-resolution pixels;
    template_uv : (2,) the first seed's pixel; tol : metres from the plane that still count as top face.
    """
    f = max(1, int(round(footprint_px / TARGET_PX)))
    H, W = depth_m.shape
    h, w = H // f, W // f
    crop = rgb if (h * f, w * f) == (H, W) else np.ascontiguousarray(rgb[: h * f, : w * f])
    small_rgb = cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32)
    depth = depth_m[f // 2 : h * f : f, f // 2 : w * f : f][:h, :w]
    plane_depth = _plane_depth(camera, plane, (H, W), f, (h, w))
    valid = np.isfinite(depth).astype(np.float32)
    top = (np.abs(np.nan_to_num(depth, nan=-1.0) - plane_depth) < tol).astype(np.float32) * valid
    fp = footprint_px / f
    side = max(3, int(round(0.75 * fp)) | 1)  # a square of the area of a disc of radius 0.42 fp
    cover = cv2.boxFilter(valid, -1, (side, side), normalize=False, borderType=cv2.BORDER_CONSTANT)
    hits = cv2.boxFilter(top, -1, (side, side), normalize=False, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = hits / np.maximum(cover, 1e-6)
    depth_match = np.where(cover > 0.15 * side * side, ratio, np.nan).astype(np.float32)
    centre = None if template_uv is None else (np.asarray(template_uv) - (f - 1) / 2) / f
    ncc = None if centre is None else _template_ncc(small_rgb, centre, fp)
    return Evidence(factor=f, footprint_px=fp, valid=valid, depth_match=depth_match, ncc=ncc)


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


def _template_ncc(small_rgb: np.ndarray, centre: np.ndarray, fp: float) -> np.ndarray | None:
    """NCC map (h, w), centred on each pixel, of the footprint-sized patch at `centre` (small pixels)."""
    h, w = small_rgb.shape[:2]
    half = max(3, int(round(0.5 * fp)))
    u, v = int(round(centre[0])), int(round(centre[1]))
    if u - half < 0 or v - half < 0 or u + half >= w or v + half >= h:
        return None
    patch = small_rgb[v - half : v + half + 1, u - half : u + half + 1]
    inner = max(1, int(round(0.3 * fp)))  # texture must be on the product, not only its outline
    core = small_rgb[v - inner : v + inner + 1, u - inner : u + inner + 1]
    if float(core.reshape(-1, 3).std(axis=0).max()) < MIN_TEXTURE:
        return None
    grey = cv2.cvtColor(small_rgb, cv2.COLOR_RGB2GRAY)
    res = cv2.matchTemplate(
        grey, cv2.cvtColor(np.ascontiguousarray(patch), cv2.COLOR_RGB2GRAY), cv2.TM_CCOEFF_NORMED
    )
    out = np.full((h, w), -1.0, dtype=np.float32)
    out[half : half + res.shape[0], half : half + res.shape[1]] = np.nan_to_num(res, nan=-1.0)
    return out
