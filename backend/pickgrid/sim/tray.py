"""Rendered top-down RGB-D scans of a tray of products, with ground truth.

World frame: z up, the tray floor is the plane z = 0 and products stand on it; the camera looks down
from above. Rendering is analytic numpy ray casting (one ray per pixel; each product only tests the
rays inside its projected bounding box), so a 1280x720 scan takes a fraction of a second.

Products are vertical cylinders (cans, jars) or boxes. Their top faces carry a visible print so that
template matching has something to match: a lid with a rim and an asymmetric mark for cylinders, a
bordered label with an off-centre block for boxes ("label"), a photograph-like print over the whole
lid ("photo", the same picture on every product), or a plain colour ("plain"). The mark turns with the
product's yaw. With `flavours` every product's print colour is drawn from a palette (mixed flavours in
one box). The tray floor has a colour of its own and the table around it another. `light_gradient`
dims one side of the scan against the other, and `depth_mode` gives scans whose depth has no contrast
("flat": the top faces and everything around them at one depth) or none at all ("none": all zero, an
RGB-only camera).

Typical use::

    scan = render_tray_scan(TraySpec(rows=3, cols=4, packing="hex", hole_fraction=0.3))
    seeds = click_seeds(scan, "corners", None, np.random.default_rng(0))   # (N, 3) u, v, yaw
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from pickgrid.geometry import CameraModel, make_rigid, wrap_angle

logger = logging.getLogger(__name__)

SHAPES = ("cylinder", "box")
PACKINGS = ("rect", "hex", "oblique")
TEXTURES = ("label", "plain", "photo")
DEPTH_MODES = ("normal", "flat", "none")
PROTOCOLS = ("corners", "neighbours_far", "row", "random")
ALL_PROTOCOLS = (*PROTOCOLS, "all")  # "all": every product clicked
DEFAULT_GAP = 0.002  # metres between neighbouring products when `pitch` is None
TRAY_MARGIN = 0.03  # metres of tray floor around the array
CLICK_YAW_NOISE = 0.03  # radians, standard deviation of a labeller's yaw
TABLE_RGB = (92, 96, 100)
TRAY_RGB = (168, 128, 82)  # cardboard


@dataclass(frozen=True)
class TraySpec:
    """Everything that defines one simulated tray scan; every field has a sensible default.

    Sizes in metres, angles in radians. The array's column axis (index j) is the tray's x axis turned
    by `yaw`, its row axis (index i) is y turned by `yaw`. A box's width lies along the column axis and
    its length along the row axis; a cylinder's diameter is `width` (its `length` is ignored).
    """

    rows: int = 3
    cols: int = 4
    shape: str = "cylinder"
    width: float = 0.066
    length: float = 0.066
    height: float = 0.10
    pitch: tuple[float, float] | None = None  # centre spacing (along columns, along rows), metres
    packing: str = "rect"  # "rect", "hex" (every other row shifted by half a pitch), "oblique"
    shear: float = 0.0  # oblique packing: shift of each row along the columns, in column pitches
    yaw: float = 0.0  # rotation of the whole array about world z, radians
    offset: tuple[float, float] = (
        0.0,
        0.0,
    )  # metres, the array centre in world xy (camera stays put)
    jitter: float = 0.0  # metres, standard deviation of each product's position noise
    yaw_jitter: float = 0.0  # radians, standard deviation of each product's own yaw noise
    missing: tuple[tuple[int, int], ...] = ()  # (i, j) cells left empty
    camera_height: float = 0.75  # metres above the tray floor
    camera_tilt: float = 0.0  # radians, rotation of the camera about its x axis
    width_px: int = 1280
    height_px: int = 720
    fov_x: float = float(np.deg2rad(69.0))  # horizontal field of view, radians
    distortion: tuple[float, ...] = ()  # OpenCV order, honoured by the renderer
    depth_scale: float = 0.001  # metres per depth unit
    depth_noise: float = 0.001  # metres, standard deviation
    hole_fraction: float = 0.0  # fraction of pixels without depth (clustered blobs)
    texture: str = "label"
    colour: tuple[int, int, int] = (200, 60, 50)  # product print colour, RGB
    flavours: bool = False  # each product's print colour drawn from a palette around `colour`
    light_gradient: float = 0.0  # brightness 1 - g at the left edge of the scan, 1 + g at the right
    depth_mode: str = (
        "normal"  # "normal", "flat" (no contrast: all at the top faces' depth), "none"
    )
    image_noise: float = 2.0  # standard deviation of the RGB noise, 8-bit units
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"rows and cols must be >= 1, got {self.rows} x {self.cols}")
        if self.shape not in SHAPES:
            raise ValueError(f"shape: expected one of {SHAPES}, got {self.shape!r}")
        if self.packing not in PACKINGS:
            raise ValueError(f"packing: expected one of {PACKINGS}, got {self.packing!r}")
        if self.texture not in TEXTURES:
            raise ValueError(f"texture: expected one of {TEXTURES}, got {self.texture!r}")
        if min(self.width, self.length, self.height) <= 0:
            raise ValueError(
                f"product size must be positive, got {self.width, self.length, self.height}"
            )
        if self.depth_mode not in DEPTH_MODES:
            raise ValueError(f"depth_mode: expected one of {DEPTH_MODES}, got {self.depth_mode!r}")
        if not 0.0 <= self.light_gradient < 1.0:
            raise ValueError(f"light_gradient: expected [0, 1), got {self.light_gradient}")
        if not 0.0 <= self.hole_fraction < 1.0:
            raise ValueError(f"hole_fraction: expected [0, 1), got {self.hole_fraction}")

    @property
    def footprint(self) -> tuple[float, float]:
        """Extent (along columns, along rows) of one product, metres."""
        if self.shape == "cylinder":
            return (self.width, self.width)
        return (self.width, self.length)

    @property
    def spacing(self) -> tuple[float, float]:
        """Centre spacing (along columns, along rows), metres: `pitch` or the tight-packing default."""
        if self.pitch is not None:
            return (float(self.pitch[0]), float(self.pitch[1]))
        fw, fl = self.footprint
        px, py = fw + DEFAULT_GAP, fl + DEFAULT_GAP
        if self.packing == "hex" and self.shape == "cylinder":
            py = px * np.sqrt(3.0) / 2.0
        return (px, py)


@dataclass
class ProductTruth:
    """One product as placed: the pick point is the centre of its top face.

    centre_world : (3,) float, metres, world frame (z = product height).
    yaw : radians, the product's x (width) axis about world z.
    index : (i, j) row and column in the array.
    pixel : (2,) float, (u, v) of `centre_world` in the scan.
    """

    centre_world: np.ndarray
    yaw: float
    index: tuple[int, int]
    pixel: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))


@dataclass
class TrayScan:
    """A rendered scan and its ground truth.

    rgb : (H, W, 3) uint8.  depth_raw : (H, W) uint16, metres = value * camera.depth_scale, 0 = none.
    """

    rgb: np.ndarray
    depth_raw: np.ndarray
    camera: CameraModel
    products: list[ProductTruth]
    spec: TraySpec

    @property
    def depth_m(self) -> np.ndarray:
        """(H, W) float metres, NaN where there is no depth."""
        return self.camera.depth_metres(self.depth_raw)


# -- layout ---------------------------------------------------------------------------------------


def nominal_centres(spec: TraySpec) -> np.ndarray:
    """(rows, cols, 2) xy centres of the array's cells in the world frame, metres, before jitter."""
    px, py = spec.spacing
    i, j = np.meshgrid(np.arange(spec.rows), np.arange(spec.cols), indexing="ij")
    x = j * px
    if spec.packing == "hex":
        x = x + 0.5 * px * (i % 2)
    elif spec.packing == "oblique":
        x = x + spec.shear * px * i
    xy = np.stack([x, i * py], axis=-1).astype(float)
    xy -= 0.5 * (xy.reshape(-1, 2).min(axis=0) + xy.reshape(-1, 2).max(axis=0))
    c, s = np.cos(spec.yaw), np.sin(spec.yaw)
    return xy @ np.array([[c, s], [-s, c]]) + np.asarray(spec.offset, dtype=float)


def tray_camera(spec: TraySpec) -> CameraModel:
    """The scan camera: above the tray centre at `camera_height`, tilted by `camera_tilt` about x."""
    fx = 0.5 * spec.width_px / np.tan(0.5 * spec.fov_x)
    K = np.array(
        [[fx, 0.0, (spec.width_px - 1) / 2.0], [0.0, fx, (spec.height_px - 1) / 2.0], [0, 0, 1.0]]
    )
    R_down = np.diag([1.0, -1.0, -1.0])  # camera x = world x, camera z = world -z
    c, s = np.cos(spec.camera_tilt), np.sin(spec.camera_tilt)
    R = R_down @ np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])
    z_axis = R[:, 2]
    target = np.array([0.0, 0.0, 0.5 * spec.height])
    position = target - z_axis * ((spec.camera_height - target[2]) / -z_axis[2])
    return CameraModel(
        K=K,
        depth_scale=spec.depth_scale,
        T_world_camera=make_rigid(R, position),
        distortion=np.asarray(spec.distortion, dtype=float),
    )


def layout_products(spec: TraySpec, camera: CameraModel) -> list[ProductTruth]:
    """Products of `spec` (missing cells left out) with jitter, yaw and their pixel in `camera`."""
    rng = np.random.default_rng([spec.seed, 11])
    xy = nominal_centres(spec)
    missing = {tuple(int(k) for k in cell) for cell in spec.missing}
    products = []
    for i in range(spec.rows):
        for j in range(spec.cols):
            offset = rng.normal(0.0, spec.jitter, 2) if spec.jitter > 0 else np.zeros(2)
            yaw_noise = rng.normal(0.0, spec.yaw_jitter) if spec.yaw_jitter > 0 else 0.0
            if (i, j) in missing:
                continue
            centre = np.array([*(xy[i, j] + offset), spec.height])
            products.append(ProductTruth(centre, float(wrap_angle(spec.yaw + yaw_noise)), (i, j)))
    if products:
        pixels = camera.project_world(np.array([p.centre_world for p in products]))
        for product, uv in zip(products, pixels, strict=True):
            product.pixel = uv
    return products


# The three products the repeat-tray tests and benchmarks label over and over: 3 x 4 trays of soup
# cans, of soap bars (58 x 135 mm, 30 mm high, blue) and of boxes (80 x 120 mm, 60 mm high, green).
REPEAT_PRODUCTS: dict[str, TraySpec] = {
    "cans": TraySpec(),
    "soap bars": TraySpec(
        shape="box", width=0.058, length=0.135, height=0.03, colour=(60, 140, 200)
    ),
    "boxes": TraySpec(shape="box", width=0.08, length=0.12, height=0.06, colour=(90, 160, 60)),
}


def render_tray_scan(spec: TraySpec | None = None) -> TrayScan:
    """Render the scan described by `spec` (defaults: a 3x4 tray of soup cans) with ground truth."""
    spec = spec or TraySpec()
    camera = tray_camera(spec)
    products = layout_products(spec, camera)
    rgb, depth_raw = render_scene(camera, products, spec)
    logger.debug("rendered %d products, %dx%d", len(products), spec.width_px, spec.height_px)
    return TrayScan(rgb=rgb, depth_raw=depth_raw, camera=camera, products=products, spec=spec)


def without(scan: TrayScan, picked: list[tuple[int, int]]) -> TrayScan:
    """The scan after the products at cells `picked` were taken away (re-rendered, same camera)."""
    gone = {tuple(cell) for cell in picked}
    left = [p for p in scan.products if tuple(p.index) not in gone]
    spec = replace(scan.spec, seed=scan.spec.seed + 1000 * (len(scan.products) - len(left)))
    rgb, depth_raw = render_scene(scan.camera, left, spec)
    return TrayScan(rgb=rgb, depth_raw=depth_raw, camera=scan.camera, products=left, spec=scan.spec)


# -- rendering ------------------------------------------------------------------------------------


@dataclass
class _Hits:
    """Per-pixel nearest hit: ray parameter t (metres), product number (-1 floor), face, local coords."""

    t: np.ndarray
    product: np.ndarray
    top: np.ndarray
    local: np.ndarray
    shade: np.ndarray


def render_scene(
    camera: CameraModel, products: list[ProductTruth], spec: TraySpec
) -> tuple[np.ndarray, np.ndarray]:
    """Render `products` (as placed, e.g. what is left after picks) with `camera`.

    Returns rgb (H, W, 3) uint8 and depth_raw (H, W) uint16 (metres = value * camera.depth_scale).
    The tray floor spans the full array of `spec`, so it does not shrink as products are taken.
    """
    H, W = spec.height_px, spec.width_px
    v, u = np.mgrid[0:H, 0:W]
    uv = np.column_stack([u.ravel(), v.ravel()]).astype(float)
    origin, dirs = _rays_world(camera, uv)
    if origin[2] <= spec.height:
        raise ValueError(
            f"camera at z={origin[2]:.3f} m is not above the products ({spec.height} m)"
        )
    hits = _floor_hits(origin, dirs)
    for number, product in enumerate(products):
        _cast_product(hits, number, product, spec, camera, origin, dirs, (H, W))
    rgb = _shade(hits, origin, dirs, products, spec).reshape(H, W, 3)
    depth = hits.t  # directions have unit camera-z component, so t is the z-depth
    if spec.depth_mode == "flat":  # everything at the top faces' depth: a plane z = height
        with np.errstate(divide="ignore"):
            depth = np.where(dirs[:, 2] < -1e-9, (spec.height - origin[2]) / dirs[:, 2], np.inf)
    depth_raw = _depth_image(depth.reshape(H, W), spec)
    if spec.depth_mode == "none":
        depth_raw[:] = 0
    return rgb, depth_raw


def _rays_world(camera: CameraModel, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Like CameraModel.rays_world (unnormalised directions, z_camera = 1) but elementwise, for speed."""
    xy = camera.normalized(uv)
    R = camera.T_world_camera[:3, :3]
    dirs = np.empty((len(xy), 3))
    for k in range(3):
        dirs[:, k] = xy[:, 0] * R[k, 0] + xy[:, 1] * R[k, 1] + R[k, 2]
    return camera.T_world_camera[:3, 3].copy(), dirs


def _floor_hits(origin: np.ndarray, dirs: np.ndarray) -> _Hits:
    with np.errstate(divide="ignore"):
        t = np.where(dirs[:, 2] < -1e-9, -origin[2] / dirs[:, 2], np.inf)
    n = len(dirs)
    return _Hits(
        t=t,
        product=np.full(n, -1, dtype=np.int32),
        top=np.zeros(n, dtype=bool),
        local=np.zeros((n, 2)),
        shade=np.ones(n),
    )


def _bbox_rays(
    product: ProductTruth, spec: TraySpec, camera: CameraModel, shape: tuple[int, int]
) -> np.ndarray:
    """Flat indices of the pixels whose rays can hit `product` (its projected 3D bounding box)."""
    H, W = shape
    r = 0.5 * float(np.hypot(*spec.footprint)) + 0.002
    cx, cy = product.centre_world[:2]
    corners = np.array(
        [[cx + a, cy + b, z] for a in (-r, r) for b in (-r, r) for z in (0.0, spec.height)]
    )
    uv = camera.project_world(corners)
    if not np.all(np.isfinite(uv)):
        return np.zeros(0, dtype=np.int64)
    u0, v0 = np.clip(np.floor(uv.min(axis=0)) - 2, 0, [W - 1, H - 1]).astype(int)
    u1, v1 = np.clip(np.ceil(uv.max(axis=0)) + 2, 0, [W - 1, H - 1]).astype(int)
    if u1 < u0 or v1 < v0:
        return np.zeros(0, dtype=np.int64)
    vv, uu = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
    return (vv * W + uu).ravel()


def _cast_product(hits, number, product, spec, camera, origin, dirs, shape) -> None:
    idx = _bbox_rays(product, spec, camera, shape)
    if idx.size == 0:
        return
    c, s = np.cos(product.yaw), np.sin(product.yaw)
    R_local = np.array([[c, s], [-s, c]])  # world xy -> product xy
    o_local = R_local @ (origin[:2] - product.centre_world[:2])
    d_local = dirs[idx, :2] @ R_local.T
    dz = dirs[idx, 2]
    if spec.shape == "cylinder":
        t, top, normal_xy = _hit_cylinder(
            o_local, origin[2], d_local, dz, 0.5 * spec.width, spec.height
        )
    else:
        t, top, normal_xy = _hit_box(
            o_local, origin[2], d_local, dz, spec.width, spec.length, spec.height
        )
    closer = t < hits.t[idx]
    sel = idx[closer]
    hits.t[sel] = t[closer]
    hits.product[sel] = number
    hits.top[sel] = top[closer]
    hits.local[sel] = o_local + t[closer, None] * d_local[closer]
    light = np.array([0.5, -0.3])  # product-frame xy of a light from the side
    lambert = 0.55 + 0.35 * np.clip(normal_xy[closer] @ light, -1, 1)
    hits.shade[sel] = np.where(top[closer], 1.0, lambert)


def _hit_cylinder(o_xy, o_z, d_xy, dz, radius, height):
    """Nearest hit of rays with a vertical cylinder at the local origin; inf where missed."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_top = (height - o_z) / dz
    p_top = o_xy + t_top[:, None] * d_xy
    top = (np.sum(p_top**2, axis=1) <= radius**2) & (t_top > 0)
    a = np.sum(d_xy**2, axis=1)
    b = 2.0 * d_xy @ o_xy
    c = o_xy @ o_xy - radius**2
    disc = b**2 - 4 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t_side = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
    z_side = o_z + t_side * dz
    side = (disc > 0) & (a > 1e-12) & (z_side >= 0) & (z_side <= height) & (t_side > 0)
    t = np.where(top, t_top, np.where(side, t_side, np.inf))
    normal = o_xy + t_side[:, None] * d_xy
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    return t, top, normal


def _hit_box(o_xy, o_z, d_xy, dz, width, length, height):
    """Nearest hit of rays with an axis-aligned box [-w/2, w/2] x [-l/2, l/2] x [0, h] (slab test)."""
    lo = np.array([-width / 2, -length / 2, 0.0])
    hi = np.array([width / 2, length / 2, height])
    o = np.array([o_xy[0], o_xy[1], o_z])
    d = np.column_stack([d_xy, dz])
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - o) / d
        t1 = (hi - o) / d
    near = np.nan_to_num(np.minimum(t0, t1), nan=-np.inf)
    far = np.nan_to_num(np.maximum(t0, t1), nan=np.inf)
    t_near = near.max(axis=1)
    hit = (t_near <= far.min(axis=1)) & (t_near > 0)
    axis = near.argmax(axis=1)
    t = np.where(hit, t_near, np.inf)
    normal = np.zeros((len(d), 2))
    for k in (0, 1):
        normal[axis == k, k] = -np.sign(d[axis == k, k])
    return t, axis == 2, normal


def _shade(hits: _Hits, origin, dirs, products, spec: TraySpec) -> np.ndarray:
    rng = np.random.default_rng([spec.seed, 23, len(products)])
    n = len(hits.t)
    rgb = np.empty((n, 3))
    floor = hits.product < 0
    p_floor = origin[:2] + np.where(np.isfinite(hits.t), hits.t, 0)[:, None] * dirs[:, :2]
    rgb[floor] = _floor_colour(p_floor[floor], spec)
    on_top = ~floor & hits.top
    base = _product_colours(spec, len(products))
    rgb[on_top] = _top_colour(hits.local[on_top], spec, base[hits.product[on_top]])
    side = ~floor & ~hits.top
    rgb[side] = base[hits.product[side]] * 0.8 + 20.0
    rgb[~floor] *= hits.shade[~floor, None]
    if spec.light_gradient > 0:
        u = np.arange(n) % spec.width_px / max(spec.width_px - 1, 1)
        rgb *= (1.0 + spec.light_gradient * (2.0 * u - 1.0))[:, None]
    rgb += rng.standard_normal(rgb.shape, dtype=np.float32) * spec.image_noise
    return np.clip(rgb, 0, 255).astype(np.uint8)


def _floor_colour(p_xy: np.ndarray, spec: TraySpec) -> np.ndarray:
    xy = nominal_centres(spec).reshape(-1, 2)
    c, s = np.cos(spec.yaw), np.sin(spec.yaw)
    R = np.array([[c, s], [-s, c]])
    q = np.column_stack([c * p_xy[:, 0] + s * p_xy[:, 1], c * p_xy[:, 1] - s * p_xy[:, 0]])
    q_cells = xy @ R.T
    half = 0.5 * np.asarray(spec.footprint) + TRAY_MARGIN
    inside = np.all((q >= q_cells.min(axis=0) - half) & (q <= q_cells.max(axis=0) + half), axis=1)
    out = np.where(
        inside[:, None], np.asarray(TRAY_RGB, dtype=float), np.asarray(TABLE_RGB, dtype=float)
    )
    ripple = 6.0 * np.sin(q[:, 0] * 90.0)  # corrugation of the cardboard, a few centimetres
    return out + ripple[:, None]


def _product_colours(spec: TraySpec, n: int) -> np.ndarray:
    """(max(n, 1), 3) print colour of each product: `colour`, or with `flavours` one of a palette."""
    base = np.asarray(spec.colour, dtype=float)
    if not spec.flavours:
        return np.tile(base, (max(n, 1), 1))
    rng = np.random.default_rng([spec.seed, 41])
    palette = np.clip(base + rng.uniform(-90.0, 90.0, (5, 3)), 20.0, 235.0)
    palette[0] = base
    return palette[rng.integers(0, len(palette), max(n, 1))]


def _top_colour(q: np.ndarray, spec: TraySpec, base: np.ndarray) -> np.ndarray:
    """Print on the top face at product-frame points `q` (M, 2) metres in each point's product colour
    `base` (M, 3); the mark turns with yaw."""
    if spec.texture == "plain":
        return base.copy()
    if spec.texture == "photo":
        return _photo_colour(q, spec, base)
    if spec.shape == "cylinder":
        return _lid_colour(q, 0.5 * spec.width)
    return _label_colour(q, spec.width, spec.length, base)


_PHOTOS: dict[int, np.ndarray] = {}


def _photo(seed: int) -> np.ndarray:
    """A (64, 64, 3) float picture of soft coloured shapes, the same for every product of a spec."""
    if seed not in _PHOTOS:
        rng = np.random.default_rng([seed, 53])
        y, x = np.mgrid[0:64, 0:64] / 63.0
        img = np.empty((64, 64, 3))
        img[:] = rng.uniform(60, 200, 3)
        img += (x[..., None] - 0.5) * rng.uniform(-80, 80, 3)
        for _ in range(7):
            cx, cy, r = rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.9), rng.uniform(0.06, 0.22)
            blob = np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))
            img += blob[..., None] * (rng.uniform(0, 255, 3) - img)
        if len(_PHOTOS) > 32:
            _PHOTOS.clear()
        _PHOTOS[seed] = np.clip(img, 0, 255)
    return _PHOTOS[seed]


def _photo_colour(q: np.ndarray, spec: TraySpec, base: np.ndarray) -> np.ndarray:
    """The picture stretched over the whole lid, tinted towards the product's colour."""
    half = 0.5 * np.asarray(spec.footprint, dtype=float)
    col = np.clip(np.round((q[:, 0] / half[0] + 1.0) * 31.5), 0, 63).astype(int)
    row = np.clip(np.round((q[:, 1] / half[1] + 1.0) * 31.5), 0, 63).astype(int)
    tint = base - np.asarray(spec.colour, dtype=float)
    return np.clip(_photo(spec.seed)[row, col] + 0.5 * tint, 0, 255)


def _lid_colour(q: np.ndarray, radius: float) -> np.ndarray:
    """A metal lid: a dark rim ring, and an asymmetric 'P' of tape (a bar and a disc) off centre."""
    r = np.linalg.norm(q, axis=1) / radius
    out = np.tile([188.0, 190.0, 196.0], (len(q), 1))
    out[(r > 0.82) & (r < 0.93)] = (110.0, 112.0, 118.0)
    x, y = q[:, 0] / radius, q[:, 1] / radius
    bar = (np.abs(x + 0.2) < 0.12) & (np.abs(y) < 0.5)
    bowl = np.hypot(x - 0.05, y - 0.25) < 0.27
    out[bar | bowl] = (40.0, 40.0, 160.0)
    return out


def _label_colour(q: np.ndarray, width: float, length: float, base: np.ndarray) -> np.ndarray:
    """A printed box label: a white field inside a coloured border and an off-centre dark block;
    base : (3,) or (M, 3) print colour."""
    x, y = 2 * q[:, 0] / width, 2 * q[:, 1] / length
    base = np.broadcast_to(np.asarray(base, dtype=float), (len(q), 3))
    out = base.copy()
    field_ = (np.abs(x) < 0.8) & (np.abs(y) < 0.8)
    out[field_] = (235.0, 232.0, 220.0)
    block = (x > 0.1) & (x < 0.6) & (y > -0.6) & (y < 0.0)
    out[block] = (30.0, 30.0, 30.0)
    stripe = field_ & (np.abs(y - 0.45) < 0.12) & (x < 0.5)
    out[stripe] = base[stripe] * 0.6
    return out


def _depth_image(depth: np.ndarray, spec: TraySpec) -> np.ndarray:
    rng = np.random.default_rng([spec.seed, 37])
    noisy = (
        depth + rng.normal(0.0, spec.depth_noise, depth.shape)
        if spec.depth_noise > 0
        else depth.copy()
    )
    raw = np.round(noisy / spec.depth_scale)
    raw[~np.isfinite(raw)] = 0
    raw = np.clip(raw, 0, np.iinfo(np.uint16).max).astype(np.uint16)
    if spec.hole_fraction > 0:
        raw[_hole_mask(depth.shape, spec.hole_fraction, rng)] = 0
    return raw


def _hole_mask(shape: tuple[int, int], fraction: float, rng: np.random.Generator) -> np.ndarray:
    """Clustered blobs covering `fraction` of the image, like a stereo camera's missing depth."""
    H, W = shape
    coarse = rng.normal(size=(max(H // 24, 2), max(W // 24, 2))).astype(np.float32)
    smooth = cv2.resize(coarse, (W, H), interpolation=cv2.INTER_CUBIC)
    smooth = np.asarray(smooth, dtype=np.float32) + 0.3 * rng.normal(size=(H, W)).astype(np.float32)
    return smooth > np.quantile(smooth, 1.0 - fraction)


# -- a labeller's clicks --------------------------------------------------------------------------


def seed_cells(
    scan: TrayScan, protocol: str, n: int | None, rng: np.random.Generator
) -> list[tuple[int, int]]:
    """The (i, j) cells a labeller clicks, in click order; the first two share a row.

    protocol: "corners" (the four corners), "neighbours_far" (a corner, its two neighbours, then the
    far corner), "row" (the whole first row), "random" (`n` products, default 5, the first two in a row),
    "all" (every product, row by row). Cells whose product is missing are replaced by the nearest
    present product.
    """
    if protocol not in ALL_PROTOCOLS:
        raise ValueError(f"protocol: expected one of {ALL_PROTOCOLS}, got {protocol!r}")
    present: list[tuple[int, int]] = [(int(p.index[0]), int(p.index[1])) for p in scan.products]
    if len(present) < 2:
        raise ValueError(f"need at least 2 products to click, the scan has {len(present)}")
    R, C = scan.spec.rows, scan.spec.cols
    if protocol == "corners":
        wanted = [(0, 0), (0, C - 1), (R - 1, C - 1), (R - 1, 0)]
    elif protocol == "neighbours_far":
        wanted = [(0, 0), (0, 1), (1, 0), (R - 1, C - 1)]
    elif protocol == "row":
        wanted = [(0, j) for j in range(C)]
    elif protocol == "all":
        wanted = sorted(present)
    else:
        wanted = _random_cells(present, n or 5, rng)
    cells: list[tuple[int, int]] = []
    for cell in wanted:
        near = min(present, key=lambda c: _cell_distance(c, cell))
        if near not in cells:
            cells.append(near)
    return cells


def _cell_distance(a: tuple[int, int], b: tuple[int, int]) -> tuple[int, tuple[int, int]]:
    return (abs(a[0] - b[0]) + abs(a[1] - b[1]), a)


def _random_cells(present, n, rng):
    rows = sorted({c[0] for c in present if sum(1 for d in present if d[0] == c[0]) >= 2})
    row = rows[int(rng.integers(len(rows)))]
    in_row = [c for c in present if c[0] == row]
    first = [in_row[k] for k in rng.choice(len(in_row), 2, replace=False)]
    rest = [c for c in present if c not in first]
    k = min(max(n - 2, 0), len(rest))
    return first + [rest[m] for m in rng.choice(len(rest), k, replace=False)]


def click_seeds(
    scan: TrayScan, protocol: str, n: int | None, rng: np.random.Generator, noise_px: float = 2.0
) -> np.ndarray:
    """Seeds (N, 3) float [u, v, yaw] (pixels, radians) in click order, with click noise `noise_px`."""
    by_cell = {tuple(p.index): p for p in scan.products}
    cells = seed_cells(scan, protocol, n, rng)
    seeds = []
    for cell in cells:
        product = by_cell[cell]
        u, v = product.pixel + rng.normal(0.0, noise_px, 2)
        seeds.append([u, v, wrap_angle(product.yaw + rng.normal(0.0, CLICK_YAW_NOISE))])
    return np.array(seeds, dtype=float)
