"""The ring view (thesis section 4.2.5): the object scan's views unrolled into one large ring.

Every view is cropped by the bounding box of all views' masks; the crops are concatenated left to
right into a strip (hc, n * wc) and the strip is warped into an annulus: strip column -> ring angle,
strip row -> radius (the product's top at the inner edge, its bottom at the outer edge), so the image
reads like the product seen from above with its sides folded out.

The column -> angle map: the centre column of crop i shows the face whose canonical azimuth is the
view's `face_azimuths[i]`; columns in between are interpolated linearly (the views are taken at
equal wrist steps). `ring_angle_at` turns a click into that canonical azimuth, the product's
requested rotation; `ring_point_at` is the inverse, for drawing a marker.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pickgrid.geometry import wrap_angle
from pickgrid.orient.errors import RingError
from pickgrid.orient.model import ObjectModel, require_model

DEFAULT_SIZE = 1000  # pixels, side of the square ring image ("too small" in the thesis's study)
MARGIN = 10  # pixels between the ring and the image border
MIN_INNER = 0.2  # inner radius at least this share of the outer radius
BACKGROUND = (245, 245, 245)


@dataclass(frozen=True)
class RingView:
    """The ring image and its geometry.

    image : (S, S, 3) uint8 RGB. centre : (x, y) pixels. r_inner, r_outer : pixels.
    column_angles : (Ws,) radians, canonical azimuth shown by each strip column (unwrapped, monotonic).
    theta_start : ring angle (image atan2(y - cy, x - cx), radians) of strip column 0.
    turn : +1 or -1, the sense in which ring angle grows with the strip column.
    """

    image: np.ndarray
    centre: tuple[float, float]
    r_inner: float
    r_outer: float
    column_angles: np.ndarray
    theta_start: float
    turn: float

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
    """Warp the model's view crops into a ring image of `size` x `size` pixels."""
    model = require_model(model)
    crops = model.crops
    if crops.ndim != 4 or len(crops) == 0:
        raise RingError(f"the model holds no view crops (shape {crops.shape})")
    n, hc, wc, _ = crops.shape
    strip = np.concatenate(list(crops), axis=1)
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
    map_x = (frac * ws - 0.5).astype(np.float32)
    map_y = ((r - r_inner) / (r_outer - r_inner) * hs - 0.5).astype(np.float32)
    # strip wider than SHRT_MAX cannot be remapped; crops are small enough in practice
    out = cv2.remap(
        strip,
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

    `ring` may be the model itself: its default-size ring (what `render_ring(model)` draws) is used.
    """
    view = _as_ring(ring)
    col = view.column_at(x, y)
    cols = np.arange(view.strip_width) + 0.5
    return float(wrap_angle(np.interp(col, cols, view.column_angles)))


def ring_point_at(
    ring: RingView | ObjectModel, angle: float, radius_share: float = 0.5
) -> tuple[float, float]:
    """Ring image pixel (x, y) showing the face at canonical azimuth `angle`, at `radius_share` across the ring."""
    view = _as_ring(ring)
    if not np.isfinite(angle):
        raise RingError(f"angle: expected a finite number of radians, got {angle}")
    a = np.asarray(view.column_angles)
    lo = min(a[0], a[-1])
    target = lo + np.mod(float(angle) - lo, 2 * np.pi)
    cols = np.arange(view.strip_width) + 0.5
    order = np.argsort(a)
    col = float(np.interp(target, a[order], cols[order]))
    theta = view.theta_start + view.turn * 2 * np.pi * col / view.strip_width
    r = view.r_inner + radius_share * (view.r_outer - view.r_inner)
    return float(view.centre[0] + r * np.cos(theta)), float(view.centre[1] + r * np.sin(theta))
