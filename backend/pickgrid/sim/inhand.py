"""Rendered in-hand scans with known yaw: a textured product hanging from a vacuum gripper.

The scene (world frame, z up, metres): the gripper's tool centre point (TCP) at ``(0, 0, 0.30)`` with
its z axis pointing down; the product hangs below the suction cup, its top face on the TCP; the
gripper shaft is in view above it; a cluttered wall stands behind at ``y = 0.25``; a conveyor belt runs
below with an identical product on it, its top a few centimetres under the held product's bottom.
The camera (640 x 480, fx = fy = 600) looks along world +y from ``(0, -0.30, 0.24)``.

Frames: the product body frame B has its origin at the centre of the top face and z pointing down
into the product (like the gripper's z). The canonical frame is the gripper frame of the object scan,
so ``p_canonical = T_gripper_body_scan p_body``. An in-hand view holds the product as
``p_gripper = R_tilt Rz(true_yaw) p_canonical + t``: a yaw about the gripper z axis, a tilt of a few
degrees and a grasp offset of a few millimetres.

Errors::

    SimError (ValueError)   an unknown product kind or print, a bad view count or size
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from pickgrid.geometry import CameraModel, make_rigid, rot_z
from pickgrid.sim import inhand_textures as textures
from pickgrid.sim.inhand_render import Plane, Solid, cast, dot3

logger = logging.getLogger(__name__)

IMAGE_SIZE = (640, 480)  # (width, height) pixels
FOCAL = 600.0  # pixels
DEPTH_SCALE = 0.001  # metres per depth unit
TCP_WORLD = np.array([0.0, 0.0, 0.30])  # metres
CAMERA_WORLD = np.array([0.0, -0.30, 0.24])  # metres
WALL_Y = 0.25  # metres
GAP_TO_CONVEYOR_PRODUCT = (
    0.025  # metres between the held product's bottom and the next product's top
)
LIGHT_DIR = np.array([-0.4, -1.0, 0.6]) / np.linalg.norm([-0.4, -1.0, 0.6])
R_GRIPPER_DOWN = np.diag(
    [1.0, -1.0, -1.0]
)  # gripper z pointing down, x along world x at wrist yaw 0

PRINTS = ("label", "plain", "half_turn")
SURFACES = {"none": -1, "held": 0, "next_product": 1, "cup": 2, "gripper": 3, "wall": 4, "belt": 5}
KINDS = ("cylinder", "box")


class SimError(ValueError):
    """A simulator request that makes no sense: an unknown product kind or print, a bad view count."""


@dataclass(frozen=True)
class SimProduct:
    """A product to render. size = (width, length, height) metres (a cylinder: width = length = diameter).

    texture : (H, W, 3) uint8 RGB print wrapped once around the sides, row 0 at the top face.
    print_kind : "label" (unambiguous), "plain" (featureless) or "half_turn" (repeats every half turn).
    """

    name: str
    kind: str
    size: tuple[float, float, float]
    texture: np.ndarray = field(repr=False)
    print_kind: str = "label"
    cap_colour: tuple[float, float, float] = (210.0, 210.0, 205.0)

    @property
    def unambiguous(self) -> bool:
        return self.print_kind == "label"


@dataclass(frozen=True)
class Conditions:
    """Imaging and grasp conditions of one rendered view.

    light : brightness factor (1 = well lit). blur_sigma, noise_sigma : pixels, grey levels.
    depth_noise : metres (1 sigma at 0.3 m, growing with range squared). dropout : share of depth holes.
    grasp_offset : metres, the largest xy shift of the product in the gripper relative to the object scan.
    tilt_deg : degrees, the largest tilt of the product's axis from the gripper z axis.
    """

    light: float = 1.0
    blur_sigma: float = 0.7
    noise_sigma: float = 2.0
    depth_noise: float = 0.0012
    dropout: float = 0.01
    grasp_offset: float = 0.004
    tilt_deg: float = 3.0


STEADY = Conditions(
    grasp_offset=0.0, tilt_deg=0.0
)  # the object scan: the product does not move in the gripper
HARD = Conditions(
    light=0.45,
    blur_sigma=1.4,
    noise_sigma=4.0,
    depth_noise=0.002,
    dropout=0.03,
    grasp_offset=0.008,
    tilt_deg=5.0,
)


@dataclass
class ObjectScanViews:
    """An object scan: views[i] = (rgb (H, W, 3) uint8, depth_raw (H, W) uint16, T_world_gripper (4, 4))."""

    camera: CameraModel
    views: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    product: SimProduct
    T_gripper_body: (
        np.ndarray
    )  # (4, 4) the product's pose in the gripper during the scan (canonical)


@dataclass
class InHandView:
    """One in-hand scan with ground truth: p_gripper = R_tilt Rz(true_yaw) p_canonical + t."""

    rgb: np.ndarray  # (H, W, 3) uint8 RGB
    depth_raw: np.ndarray  # (H, W) uint16, metres = value * camera.depth_scale
    camera: CameraModel
    T_world_gripper: np.ndarray  # (4, 4)
    true_yaw: float  # radians, wrapped to (-pi, pi]
    T_gripper_body: np.ndarray  # (4, 4) the product's pose in the gripper in this view
    product: SimProduct
    surfaces: np.ndarray  # (H, W) int8: which surface each pixel shows, see SURFACES


def make_product(
    kind: str = "cylinder",
    print_kind: str = "label",
    size: tuple[float, float, float] | None = None,
    seed: int = 0,
) -> SimProduct:
    """A seeded product: a soup-can-sized cylinder (66 x 66 x 110 mm) or a box (80 x 55 x 110 mm) by default."""
    if kind not in KINDS:
        raise SimError(f"kind: expected one of {KINDS}, got {kind!r}")
    if print_kind not in PRINTS:
        raise SimError(f"print_kind: expected one of {PRINTS}, got {print_kind!r}")
    if size is None:
        size = (0.066, 0.066, 0.11) if kind == "cylinder" else (0.08, 0.055, 0.11)
    if len(size) != 3 or min(size) <= 0 or size[2] > 0.14 or max(size[:2]) > 0.12:
        raise SimError(f"size: expected (w, l, h) metres, w and l <= 0.12, h <= 0.14, got {size}")
    make = {
        "label": textures.label_print,
        "plain": textures.plain_print,
        "half_turn": textures.half_turn_print,
    }[print_kind]
    texture = make(seed)
    return SimProduct(
        f"{kind}-{print_kind}-{seed}",
        kind,
        (float(size[0]), float(size[1]), float(size[2])),
        texture,
        print_kind,
    )


def sim_camera() -> CameraModel:
    """The in-hand camera: 640 x 480, looking along world +y at the held product."""
    w, h = IMAGE_SIZE
    K = np.array([[FOCAL, 0.0, (w - 1) / 2], [0.0, FOCAL, (h - 1) / 2], [0.0, 0.0, 1.0]])
    R_world_camera = np.column_stack([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    return CameraModel(
        K=K, depth_scale=DEPTH_SCALE, T_world_camera=make_rigid(R_world_camera, CAMERA_WORLD)
    )


def gripper_pose(wrist_yaw: float) -> np.ndarray:
    """T_world_gripper (4, 4) at the scan position with the wrist turned by `wrist_yaw` radians."""
    return make_rigid(rot_z(wrist_yaw) @ R_GRIPPER_DOWN, TCP_WORLD)


def render_object_scan(
    product: SimProduct, n_views: int = 12, seed: int = 0, conditions: Conditions = STEADY
) -> ObjectScanViews:
    """The object scan: `n_views` views while the wrist turns a full circle in equal steps."""
    if not 2 <= int(n_views) <= 64:
        raise SimError(f"n_views: expected 2..64, got {n_views}")
    rng = np.random.default_rng(seed)
    offset = rng.uniform(-0.002, 0.002, size=2)
    T_gripper_body = make_rigid(
        rot_z(rng.uniform(-np.pi, np.pi)), np.array([offset[0], offset[1], 0.0])
    )
    camera = sim_camera()
    start = rng.uniform(-np.pi, np.pi)
    views = []
    for k in range(int(n_views)):
        T_world_gripper = gripper_pose(start + 2 * np.pi * k / n_views)
        rgb, depth, _ = _render(product, camera, T_world_gripper, T_gripper_body, conditions, rng)
        views.append((rgb, depth, T_world_gripper))
    return ObjectScanViews(camera, views, product, T_gripper_body)


def render_inhand_view(
    product: SimProduct,
    object_yaw: float,
    seed: int = 0,
    conditions: Conditions = Conditions(),
    T_gripper_body_scan: np.ndarray | None = None,
    wrist_yaw: float | None = None,
) -> InHandView:
    """One in-hand scan of `product` held with yaw `object_yaw` (radians) relative to the object scan.

    T_gripper_body_scan : (4, 4) the canonical grasp (`ObjectScanViews.T_gripper_body`); identity if None.
    wrist_yaw : radians; random when None.
    """
    rng = np.random.default_rng(seed)
    T_scan = np.eye(4) if T_gripper_body_scan is None else np.asarray(T_gripper_body_scan, float)
    tilt_axis = rng.uniform(-np.pi, np.pi)
    R_tilt = cv2.Rodrigues(
        np.array([np.cos(tilt_axis), np.sin(tilt_axis), 0.0])
        * np.deg2rad(rng.uniform(0, conditions.tilt_deg))
    )[0]
    shift = rng.uniform(-1.0, 1.0, size=2) * conditions.grasp_offset
    R = R_tilt @ rot_z(object_yaw) @ T_scan[:3, :3]
    t = R_tilt @ rot_z(object_yaw) @ T_scan[:3, 3] + np.array([shift[0], shift[1], 0.0])
    T_gripper_body = make_rigid(R, t)
    wrist = rng.uniform(-np.pi, np.pi) if wrist_yaw is None else float(wrist_yaw)
    camera = sim_camera()
    T_world_gripper = gripper_pose(wrist)
    rgb, depth, surfaces = _render(
        product, camera, T_world_gripper, T_gripper_body, conditions, rng
    )
    true_yaw = float(np.pi - np.mod(np.pi - object_yaw, 2 * np.pi))
    return InHandView(
        rgb, depth, camera, T_world_gripper, true_yaw, T_gripper_body, product, surfaces
    )


# -- the scene -----------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _rays() -> tuple[np.ndarray, np.ndarray]:
    """The sim camera's ray origin (3,) and unit directions (H * W, 3), world frame, row-major pixels."""
    camera = sim_camera()
    w, h = IMAGE_SIZE
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    return camera.rays_world(np.column_stack([u.ravel(), v.ravel()]))


@lru_cache(maxsize=2)
def _static_scene(conveyor_z: float) -> tuple[Plane, Plane]:
    wall = Plane(
        np.array([0.0, 1.0, 0.0]),
        WALL_Y,
        np.array([[1.0, 0, 0], [0, 0, -1.0]]),
        textures.wall_texture(0),
        1800.0,
    )
    belt = Plane(
        np.array([0.0, 0.0, 1.0]),
        conveyor_z,
        np.array([[1.0, 0, 0], [0, 1.0, 0]]),
        textures.belt_texture(0),
        1500.0,
        keep=lambda p: (p[:, 1] < WALL_Y) & (p[:, 1] > -0.2),
    )
    return wall, belt


@lru_cache(maxsize=1)
def _gripper_texture() -> np.ndarray:
    tex = textures.label_print(424242, (128, 512), n_words=10, n_logos=4).astype(float)
    return np.clip(120 + 0.35 * (tex - tex.mean()), 0, 255).astype(np.uint8)


def _product_solid(product: SimProduct, T_world_body: np.ndarray) -> Solid:
    w, length, h = product.size
    return Solid(
        product.kind, (w / 2, length / 2), 0.0, h, T_world_body, product.texture, product.cap_colour
    )


def _gripper_solids(T_world_gripper: np.ndarray) -> list[Solid]:
    T_up = T_world_gripper @ make_rigid(
        np.diag([1.0, -1.0, -1.0]), np.zeros(3)
    )  # local z pointing up the shaft
    cup_tex = np.full((8, 64, 3), 35, np.uint8)
    cup = Solid("cylinder", (0.011, 0.011), 0.0, 0.010, T_up, cup_tex, (35.0, 35.0, 35.0))
    shaft = Solid(
        "cylinder", (0.018, 0.018), 0.010, 0.20, T_up, _gripper_texture(), (150.0, 150.0, 150.0)
    )
    return [cup, shaft]


def _scene(
    product: SimProduct,
    T_world_gripper: np.ndarray,
    T_gripper_body: np.ndarray,
    rng: np.random.Generator,
) -> list:
    h = product.size[2]
    conveyor_z = round(float(TCP_WORLD[2] - 2 * h - GAP_TO_CONVEYOR_PRODUCT), 6)
    wall, belt = _static_scene(conveyor_z)
    below = make_rigid(
        rot_z(rng.uniform(-np.pi, np.pi)) @ R_GRIPPER_DOWN,
        np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.02, 0.04), conveyor_z + h]),
    )
    held = _product_solid(product, T_world_gripper @ T_gripper_body)
    return [held, _product_solid(product, below), *_gripper_solids(T_world_gripper), wall, belt]


def _render(
    product: SimProduct,
    camera: CameraModel,
    T_world_gripper: np.ndarray,
    T_gripper_body: np.ndarray,
    cond: Conditions,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rgb (H, W, 3) uint8, depth_raw (H, W) uint16 and surface ids (H, W) int8 (SURFACES)."""
    w, h = IMAGE_SIZE
    origin, dirs = _rays()
    t, normals, albedo, ids = cast(
        _scene(product, T_world_gripper, T_gripper_body, rng), origin, dirs
    )
    lambert = np.clip(dot3(normals, LIGHT_DIR), 0.0, None)
    rgb = albedo * cond.light * (0.35 + 0.75 * lambert)[:, None]
    rgb = cv2.GaussianBlur(
        rgb.reshape(h, w, 3).astype(np.float32), (0, 0), max(cond.blur_sigma, 0.01)
    )
    rgb = rgb + rng.normal(0.0, cond.noise_sigma, rgb.shape)
    z_axis = camera.T_world_camera[:3, 2]
    depth = t * dot3(dirs, z_axis)
    depth = depth + rng.normal(0.0, 1.0, depth.shape) * cond.depth_noise * (depth / 0.3) ** 2
    grazing = np.abs(np.einsum("ij,ij->i", normals, dirs)) < 0.15
    holes = (
        (rng.random(depth.shape) < cond.dropout)
        | (grazing & (rng.random(depth.shape) < 0.5))
        | (ids < 0)
        | ~np.isfinite(depth)
    )
    raw = np.where(holes, 0, np.round(np.nan_to_num(depth, posinf=0.0) / camera.depth_scale))
    rgb8 = np.clip(rgb, 0, 255).astype(np.uint8)
    return (
        rgb8,
        np.clip(raw, 0, 65535).astype(np.uint16).reshape(h, w),
        ids.astype(np.int8).reshape(h, w),
    )
