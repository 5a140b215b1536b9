"""The ring view (thesis section 4.2.5): the product's sides unrolled into one large ring.

The ring reads like the product seen from above with its sides folded out: the image angle
atan2(y - cy, x - cx) of a ring pixel *is* the canonical polar azimuth (about the product axis) of the
surface drawn there, its radius the height (the product's top at the inner edge, its bottom at the
outer edge). To make that true the ring is not the thesis's concatenation of view crops (a crop shows
about +-60 degrees of a can's side, so a column -> angle map linear between view centres is off by
tens of degrees away from a crop's centre): `pickgrid.orient.panorama` takes the object scan's
cameras from the model (re-estimated for old models that do not keep them) and fits the side surface,
and every strip column is sampled from the surface at its own azimuth, each from the view that faces
it most squarely (a true panorama with an exact, linear column -> azimuth map).

`ring_angle_at` turns a click into the canonical azimuth of the clicked face, the product's requested
rotation: on a cylinder the polar azimuth itself, on a box the azimuth of the clicked face's outward
normal (a click anywhere on a face asks for that face). `ring_point_at` is the inverse, for drawing a
marker (a box face's normal azimuth lands on the face's centre).

An old model (no stored cameras) whose crops cannot be matched back to its keypoints (a featureless
print: too few matches) falls back to the thesis's concatenated crops with the linear map, which is
only exact at crop centres; it is logged as a warning. For such products the face hardly matters.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np

from pickgrid.geometry import wrap_angle
from pickgrid.orient.errors import RingError
from pickgrid.orient.model import ObjectModel, require_model
from pickgrid.orient.panorama import SidePanorama, SideSurface, model_panorama

logger = logging.getLogger(__name__)

DEFAULT_SIZE = 1000  # pixels, side of the square ring image ("too small" in the thesis's study)
MARGIN = 10  # pixels between the ring and the image border
MIN_INNER = 0.2  # inner radius at least this share of the outer radius (concatenated fall-back)
INNER_SHARE = 0.36  # inner radius of the panorama ring, share of the outer radius
BACKGROUND = (245, 245, 245)


@dataclass(frozen=True)
class RingView:
    """The ring image and its geometry.

    image : (S, S, 3) uint8 RGB. centre : (x, y) pixels. r_inner, r_outer : pixels.
    column_angles : (Ws,) radians, canonical azimuth shown by each strip column (unwrapped, monotonic).
    theta_start : ring angle (image atan2(y - cy, x - cx), radians) of strip column 0.
    turn : +1 or -1, the sense in which ring angle grows with the strip column.
    surface : the fitted side surface (panorama rings); None for the concatenated fall-back.
    """

    image: np.ndarray
    centre: tuple[float, float]
    r_inner: float
    r_outer: float
    column_angles: np.ndarray
    theta_start: float
    turn: float
    surface: SideSurface | None = None

    @property
    def strip_width(self) -> int:
        return int(len(self.column_angles))

    def to_png(self) -> bytes:
        ok, buf = cv2.imencode(".png", cv2.cvtColor(self.image, cv2.COLOR_RGB2BGR))
        if not ok:
            raise RingError("could not encode the ring image as PNG")
        return buf.tobytes()

    def column_at(self, x: float, y: float) -> float:
        """Fractional strip column under image pixel (x, y); RingError outside the annulus."""
        dx, dy = float(x) - self.centre[0], float(y) - self.centre[1]
        r = np.hypot(dx, dy)
        if not self.r_inner - 1.0 <= r <= self.r_outer + 1.0:
            raise RingError(
                f"({x:.0f}, {y:.0f}) is off the ring: radius {r:.0f} px, ring spans {self.r_inner:.0f}..{self.r_outer:.0f} px"
            )
        frac = np.mod(self.turn * (np.arctan2(dy, dx) - self.theta_start), 2 * np.pi) / (2 * np.pi)
        return float(frac * self.strip_width)


def column_angle_map(face_azimuths: np.ndarray, crop_width: int) -> np.ndarray:
    """(n * crop_width,) canonical azimuth of every strip column, linear between crop centres."""
    phi = np.asarray(face_azimuths, float)
    n = len(phi)
    if n == 0 or crop_width <= 0:
        raise RingError("a ring needs at least one view with a non-empty crop")
    steps = np.asarray(wrap_angle(np.diff(phi))) if n > 1 else np.array([2 * np.pi])
    unwrapped = phi[0] + np.concatenate([[0.0], np.cumsum(steps)])
    first, last = steps[0], steps[-1]
    centres = (np.arange(-1, n + 1) + 0.5) * crop_width
    knots = np.concatenate([[unwrapped[0] - first], unwrapped, [unwrapped[-1] + last]])
    return np.interp(np.arange(n * crop_width) + 0.5, centres, knots)


def render_ring(model: ObjectModel, size: int = DEFAULT_SIZE) -> RingView:
    """The model's sides as a ring image of `size` x `size` pixels (see the module docstring)."""
    model = require_model(model)
    crops = model.crops
    if crops.ndim != 4 or len(crops) == 0:
        raise RingError(f"the model holds no view crops (shape {crops.shape})")
    if not isinstance(size, int | np.integer) or not 64 <= size <= 8000:
        raise RingError(f"size: expected 64..8000 pixels, got {size!r}")
    panorama = model.matcher("ring_panorama", lambda _: model_panorama(model))
    if panorama is None:
        logger.warning("ring: no panorama for this model, drawing the concatenated crops")
        return _render_concatenated(model, int(size))
    return render_panorama_ring(panorama, crops, int(size))


def render_panorama_ring(panorama: SidePanorama, crops: np.ndarray, size: int) -> RingView:
    """Ring of `size` px whose image angle is the canonical azimuth; crops (n, hc, wc, 3) in strip order."""
    r_outer = size / 2 - MARGIN
    r_inner = INNER_SHARE * r_outer
    width = int(np.ceil(2 * np.pi * r_outer))  # strip columns: one per pixel on the outer edge
    height = int(np.ceil(r_outer - r_inner))
    turn = panorama.sense()  # the strip reads like the scan images, not mirrored
    theta_start = float(panorama.face_azimuths[0])
    angles = theta_start + turn * 2 * np.pi * (np.arange(width) + 0.5) / width
    z = (np.arange(height) + 0.5) / height * panorama.surface.height
    strip = panorama.sample(crops, angles, z)
    centre = ((size - 1) / 2, (size - 1) / 2)
    image = _warp(strip, size, centre, r_inner, r_outer, theta_start, turn)
    return RingView(
        image, centre, float(r_inner), float(r_outer), angles, theta_start, turn, panorama.surface
    )


def _render_concatenated(model: ObjectModel, size: int) -> RingView:
    """The thesis's ring: crops side by side, column -> angle linear between crop centres."""
    n, hc, wc, _ = model.crops.shape
    strip = np.concatenate(list(model.crops), axis=1)
    angles = column_angle_map(model.face_azimuths, wc)
    span = angles[-1] - angles[0]
    turn = 1.0 if span >= 0 else -1.0
    r_outer = size / 2 - MARGIN
    k = r_outer / (strip.shape[1] / (2 * np.pi) + hc / 2)
    r_inner = max(r_outer - hc * k, MIN_INNER * r_outer)
    theta_start = float(angles[0])
    centre = ((size - 1) / 2, (size - 1) / 2)
    image = _warp(strip, size, centre, r_inner, r_outer, theta_start, turn)
    return RingView(image, centre, float(r_inner), float(r_outer), angles, theta_start, turn)


def _warp(strip, size, centre, r_inner, r_outer, theta_start, turn) -> np.ndarray:
    hs, ws = strip.shape[:2]
    y, x = np.mgrid[0:size, 0:size].astype(np.float32)
    dx, dy = x - centre[0], y - centre[1]
    r = np.hypot(dx, dy)
    frac = np.mod(turn * (np.arctan2(dy, dx) - theta_start), 2 * np.pi) / (2 * np.pi)
    map_x = (frac * ws + 0.5).astype(np.float32)  # + 1 for the wrapped column padded on the left
    map_y = ((r - r_inner) / (r_outer - r_inner) * hs - 0.5).astype(np.float32)
    # the strip's ends meet on the ring: pad each end with the other's column so that no seam shows
    wrapped = np.concatenate([strip[:, -1:], strip, strip[:, :1]], axis=1)
    # a strip wider than SHRT_MAX cannot be remapped; rings up to 8000 px stay below that
    out = cv2.remap(
        wrapped,
        map_x,
        map_y,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=BACKGROUND,
    )
    outside = (r < r_inner) | (r > r_outer)
    out[outside] = BACKGROUND
    return out


def _as_ring(ring: RingView | ObjectModel) -> RingView:
    """The ring itself, or the model's default ring (rendered once and kept with the model)."""
    if isinstance(ring, RingView):
        return ring
    model = require_model(ring)
    return model.matcher("ring", lambda _: render_ring(model))


def ring_angle_at(ring: RingView | ObjectModel, x: float, y: float) -> float:
    """Canonical azimuth (radians, (-pi, pi]) of the face shown at ring image pixel (x, y).

    On a cylinder that is the polar azimuth of the surface drawn there; on a box, the azimuth of the
    outward normal of the face drawn there. `ring` may be the model itself: its default-size ring
    (what `render_ring(model)` draws) is used.
    """
    view = _as_ring(ring)
    col = view.column_at(x, y)
    if view.surface is not None:  # a panorama: the map is exactly linear
        theta = view.theta_start + view.turn * 2 * np.pi * col / view.strip_width
        return view.surface.normal_azimuth(theta)
    cols = np.arange(view.strip_width) + 0.5
    return float(wrap_angle(np.interp(col, cols, view.column_angles)))


def ring_point_at(
    ring: RingView | ObjectModel, angle: float, radius_share: float = 0.5
) -> tuple[float, float]:
    """Ring image pixel (x, y) showing the face at canonical azimuth `angle`, at `radius_share` across the ring.

    On a box that is a point of the face whose normal is `angle` when it is one (its centre line).
    """
    view = _as_ring(ring)
    if not np.isfinite(angle):
        raise RingError(f"angle: expected a finite number of radians, got {angle}")
    if view.surface is not None:  # a panorama: image angle = canonical azimuth
        theta = float(angle)
        r = view.r_inner + radius_share * (view.r_outer - view.r_inner)
        return float(view.centre[0] + r * np.cos(theta)), float(view.centre[1] + r * np.sin(theta))
    a = np.asarray(view.column_angles)
    lo = min(a[0], a[-1])
    target = lo + np.mod(float(angle) - lo, 2 * np.pi)
    cols = np.arange(view.strip_width) + 0.5
    order = np.argsort(a)
    col = float(np.interp(target, a[order], cols[order]))
    theta = view.theta_start + view.turn * 2 * np.pi * col / view.strip_width
    r = view.r_inner + radius_share * (view.r_outer - view.r_inner)
    return float(view.centre[0] + r * np.cos(theta)), float(view.centre[1] + r * np.sin(theta))
