"""The simulated robot cell: a tray of products, a scan camera, a scan station and a conveyor.

Frames (metres, radians): the cell's world is the robot base frame, z up. The tray renderer's own
frame (`pickgrid.sim.tray`: tray floor z = 0, centred at its origin) sits at `CellSpec.tray_origin`;
the in-hand renderer's scene (`pickgrid.sim.inhand`: TCP at (0, 0, 0.30)) sits at
`CellSpec.station_origin`, so a gripper at `scan_pose()` is seen by the in-hand camera.

Truth and judgement:
- A suction pick seals only when the TCP is within `tolerance` (2 cm for cans) of a product's
  top-face centre in xy and within `Z_TOLERANCE` of its top face in height.
- A held product keeps its pose in the gripper: body yaw in the gripper beta = g - theta
  (g the wrist yaw at the pick, theta the product's yaw), plus the xy grasp offset.
- Released over the conveyor it lands with yaw theta' = g' - beta (g' the wrist yaw at release).
- Orientation is judged on the product's canonical frame (the gripper frame of its object scan,
  `p_gripper = Rz(phi) p_body` there): its landed yaw theta' + phi against the conveyor's yaw plus the
  requested rotation; a half-turn-symmetric print is judged modulo a half turn.

Imports nothing from api, store or worker.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field, replace

import numpy as np

from pickgrid.geometry import CameraModel, make_rigid, transform_points, wrap_angle, yaw_of
from pickgrid.sim import inhand
from pickgrid.sim.tray import ProductTruth, TraySpec, layout_products, render_scene, tray_camera

logger = logging.getLogger(__name__)

Z_TOLERANCE = 0.015  # metres between the suction cup and the product's top face for a seal
CONVEYOR_HALF_WIDTH = 0.15  # metres either side of the conveyor's centre line that count as on it
STATION_TOLERANCE = 0.01  # metres between the TCP and the scan pose for an in-hand view
ACCURATE = np.deg2rad(30.0)  # radians, the study's "accurate orientation" threshold


class CellError(ValueError):
    """A request the cell cannot serve: an in-hand view with nothing held, an unknown cell name."""


@dataclass(frozen=True)
class CellSpec:
    """One simulated cell. Sizes in metres, angles in radians, positions in the robot base frame."""

    name: str = "sim-cans"
    tray: TraySpec = field(
        default_factory=lambda: TraySpec(
            rows=3,
            cols=4,
            shape="cylinder",
            width=0.066,
            length=0.066,
            height=0.11,
            jitter=0.002,
            yaw_jitter=0.6,
            width_px=960,
            height_px=540,
            seed=0,
        )
    )
    product_name: str = "soup can"
    print_kind: str = "label"  # the in-hand print: "label", "plain" or "half_turn"
    tolerance: float = 0.02  # metres, the pick tolerance around the top-face centre
    requested_rotation: float | None = 0.0  # radians, the product's requested yaw on the conveyor
    tray_origin: tuple[float, float, float] = (0.45, 0.0, 0.0)
    station_origin: tuple[float, float, float] = (0.30, 0.40, 0.05)
    conveyor_point: tuple[float, float, float] = (
        0.0,
        -0.45,
        0.02,
    )  # the place point on the belt surface
    conveyor_yaw: float = 0.0  # radians, direction of travel
    model_views: int = 12  # views in the object scan
    seed: int = 0

    @property
    def product_size(self) -> tuple[float, float, float]:
        """(width, length, height) metres."""
        t = self.tray
        return (t.width, t.width if t.shape == "cylinder" else t.length, t.height)


def _cells() -> dict[str, CellSpec]:
    cans = CellSpec()
    boxes = replace(
        cans,
        name="sim-boxes",
        tray=replace(
            cans.tray, shape="box", width=0.08, length=0.055, yaw_jitter=0.03, colour=(40, 90, 170)
        ),
        product_name="cereal box",
        tolerance=0.025,
    )
    return {
        "sim-cans": cans,
        # featureless and half-turn-symmetric prints: the in-hand step cannot (fully) orient them
        "sim-cans-plain": replace(
            cans, name="sim-cans-plain", print_kind="plain", product_name="plain can"
        ),
        "sim-cans-halfturn": replace(
            cans, name="sim-cans-halfturn", print_kind="half_turn", product_name="half-turn can"
        ),
        "sim-boxes": boxes,
    }


CELLS = _cells()


def cell_spec(name: str | None) -> CellSpec:
    """The named cell; None is the default soup-can cell, and any other name gets its layout.

    The name is also what the cell's scans are filed under on the server, so a deployment may call
    its simulated cell anything ("demo-cell"); only the names in CELLS choose another layout.
    """
    if name is None:
        return CELLS["sim-cans"]
    if not isinstance(name, str) or not name.strip():
        raise CellError(f"cell: expected a name, got {name!r}")
    if name not in CELLS:
        logger.info("cell %r: not one of %s, using the sim-cans layout", name, sorted(CELLS))
        return replace(CELLS["sim-cans"], name=name)
    return CELLS[name]


MAX_EMPTY_CELLS = 2  # a varied tray leaves at most this many cells empty
VARIED_YAW = 0.12  # radians, at most this turn of a varied tray's array
VARIED_SHIFT = 0.012  # metres, at most this shift of a varied tray's array in x and in y


def varied_tray(base: TraySpec, seed: int) -> TraySpec:
    """`base` as another tray of the same products might come: up to `MAX_EMPTY_CELLS` cells left
    empty, the array turned by up to `VARIED_YAW` and shifted by up to `VARIED_SHIFT`; `seed` picks
    which (and the products' own jitter)."""
    rng = np.random.default_rng(seed)
    cells = [(i, j) for i in range(base.rows) for j in range(base.cols)]
    empty = int(rng.integers(0, min(MAX_EMPTY_CELLS, len(cells) - 1) + 1))
    picked = rng.choice(len(cells), size=empty, replace=False)
    missing = tuple(sorted({*base.missing, *(cells[int(k)] for k in picked)}))
    dx, dy = rng.uniform(-VARIED_SHIFT, VARIED_SHIFT, size=2)
    return replace(
        base,
        seed=seed,
        missing=missing,
        yaw=float(base.yaw + rng.uniform(-VARIED_YAW, VARIED_YAW)),
        offset=(float(base.offset[0] + dx), float(base.offset[1] + dy)),
    )


@dataclass
class View:
    """What a camera saw: rgb (H, W, 3) uint8, depth_raw (H, W) uint16 and the camera (base frame)."""

    rgb: np.ndarray
    depth_raw: np.ndarray
    camera: CameraModel


@dataclass
class Held:
    """A product in the gripper: beta radians (body yaw in the gripper), offset (2,) metres."""

    truth: ProductTruth
    beta: float
    offset: np.ndarray


@dataclass
class Placement:
    """Where a released product came to rest (base frame): top-face centre (3,) metres, body yaw radians."""

    index: tuple[int, int]
    tray_number: int
    position: np.ndarray
    yaw: float
    on_conveyor: bool


class SimCell:
    """The cell's state: what is left in the tray, what the gripper holds, what reached the belt."""

    def __init__(self, spec: CellSpec | None = None) -> None:
        self.spec = spec or CellSpec()
        self._lock = threading.RLock()
        self.T_base_tray = make_rigid(np.eye(3), np.asarray(self.spec.tray_origin))
        self.T_base_station = make_rigid(np.eye(3), np.asarray(self.spec.station_origin))
        self._tray_camera = tray_camera(self.spec.tray)
        self.product = inhand.make_product(
            self.spec.tray.shape, self.spec.print_kind, self.spec.product_size, seed=self.spec.seed
        )
        self._object_scan: inhand.ObjectScanViews | None = None
        self.tray_number = 0  # the tray in the cell now (1, 2, ...)
        self._trays_made = 0
        self._rack: dict[int, tuple[TraySpec, list[ProductTruth]]] = {}  # every tray, by number
        self.products: list[ProductTruth] = []
        self.held: Held | None = None
        self.placements: list[Placement] = []
        self.failed_seals = 0
        self._views = 0
        self.refill()

    # -- the tray --------------------------------------------------------------------------------

    def refill(self) -> None:
        """A fresh, full tray (a new seed each time, so products sit a little differently)."""
        with self._lock:
            self.load_tray(self._new_tray(vary=False))
            logger.info("tray %d refilled with %d products", self.tray_number, len(self.products))

    def add_tray(self) -> int:
        """A new tray waiting beside the cell (`varied_tray`: some cells empty, the array turned
        and shifted a little); returns its number. The tray in the cell stays where it is."""
        with self._lock:
            number = self._new_tray(vary=True)
            logger.info("tray %d ready with %d products", number, len(self._rack[number][1]))
            return number

    def load_tray(self, number: int) -> None:
        """Bring tray `number` (from `refill` or `add_tray`) into the cell, as it was left."""
        with self._lock:
            if number not in self._rack:
                raise CellError(f"tray {number}: no such tray (made: 1..{self._trays_made})")
            self.tray_number = number
            self._tray_spec, self.products = self._rack[number]

    def _new_tray(self, vary: bool) -> int:
        self._trays_made += 1
        number = self._trays_made
        seed = self.spec.seed * 1000 + number
        base = replace(self.spec.tray, seed=seed)
        spec = varied_tray(base, seed) if vary else base
        self._rack[number] = (spec, layout_products(spec, self._tray_camera))
        return number

    @property
    def camera(self) -> CameraModel:
        """The tray camera in the base frame."""
        cam = self._tray_camera
        return CameraModel(
            cam.K, cam.depth_scale, self.T_base_tray @ cam.T_world_camera, cam.distortion
        )

    def scan(self, tray: int | None = None) -> View:
        """A scan of what is left in the tray in the cell, or in tray number `tray` (camera in the
        base frame)."""
        with self._lock:
            if tray is not None and tray not in self._rack:
                raise CellError(f"tray {tray}: no such tray (made: 1..{self._trays_made})")
            tray_spec, products = (
                (self._tray_spec, self.products) if tray is None else self._rack[tray]
            )
            spec = replace(tray_spec, seed=tray_spec.seed + 7919 * self._views)
            self._views += 1
            rgb, depth_raw = render_scene(self._tray_camera, list(products), spec)
        return View(rgb, depth_raw, self.camera)

    def centres_base(self) -> np.ndarray:
        """(N, 3) top-face centres of the products left, base frame, metres."""
        with self._lock:
            if not self.products:
                return np.zeros((0, 3))
            return transform_points(
                self.T_base_tray, np.array([p.centre_world for p in self.products])
            )

    # -- suction ---------------------------------------------------------------------------------

    def suction(self, on: bool, T_base_gripper: np.ndarray) -> bool:
        """The vacuum switched at the gripper pose (4, 4); returns whether the cup holds a product."""
        with self._lock:
            if on:
                if self.held is None:
                    self.held = self._grasp(np.asarray(T_base_gripper, float))
                    if self.held is None:
                        self.failed_seals += 1
                return self.held is not None
            if self.held is not None:
                self._release(np.asarray(T_base_gripper, float))
            return False

    def _grasp(self, T: np.ndarray) -> Held | None:
        centres = self.centres_base()
        if len(centres) == 0:
            return None
        tcp = T[:3, 3]
        d_xy = np.linalg.norm(centres[:, :2] - tcp[:2], axis=1)
        k = int(np.argmin(d_xy))
        if d_xy[k] > self.spec.tolerance or abs(centres[k, 2] - tcp[2]) > Z_TOLERANCE:
            logger.info(
                "no seal: nearest product %.1f mm off centre, %.1f mm off its top",
                1000 * d_xy[k],
                1000 * abs(centres[k, 2] - tcp[2]),
            )
            return None
        truth = self.products.pop(k)
        theta = wrap_angle(truth.yaw + yaw_of(self.T_base_tray[:3, :3]))
        offset = (T[:3, :3].T @ (centres[k] - tcp))[:2]
        return Held(truth, float(wrap_angle(yaw_of(T[:3, :3]) - theta)), offset)

    def _release(self, T: np.ndarray) -> None:
        held, self.held = self.held, None
        assert held is not None
        g = yaw_of(T[:3, :3])
        position = T[:3, 3] + T[:3, :3] @ np.array([held.offset[0], held.offset[1], 0.0])
        yaw = float(wrap_angle(g - held.beta))
        on_belt = self._over_conveyor(position)
        self.placements.append(
            Placement(held.truth.index, self.tray_number, position, yaw, on_belt)
        )
        logger.info(
            "product %s released %s",
            held.truth.index,
            "on the conveyor" if on_belt else "off the conveyor",
        )

    def _over_conveyor(self, position: np.ndarray) -> bool:
        c = np.asarray(self.spec.conveyor_point)
        across = np.array([-np.sin(self.spec.conveyor_yaw), np.cos(self.spec.conveyor_yaw)])
        return bool(abs((position[:2] - c[:2]) @ across) <= CONVEYOR_HALF_WIDTH)

    def judge(self, placement: Placement) -> dict:
        """A placement with its canonical yaw and orientation error (radians, None if none requested)."""
        canonical = float(wrap_angle(placement.yaw + self.canonical_offset))
        error = None
        if self.spec.requested_rotation is not None:
            requested = self.spec.conveyor_yaw + self.spec.requested_rotation
            error = abs(float(wrap_angle(canonical - requested)))
            if self.spec.print_kind == "half_turn":
                error = min(error, np.pi - error)
        return {
            "index": list(placement.index),
            "tray": placement.tray_number,
            "position": placement.position.tolist(),
            "yaw": placement.yaw,
            "canonical_yaw": canonical,
            "on_conveyor": placement.on_conveyor,
            "orientation_error": error,
            "accurate": None if error is None else bool(error <= ACCURATE),
        }

    # -- the scan station ------------------------------------------------------------------------

    @property
    def object_scan(self) -> inhand.ObjectScanViews:
        """The product's object scan (rendered once), views in the in-hand scene frame."""
        if self._object_scan is None:
            self._object_scan = inhand.render_object_scan(
                self.product, self.spec.model_views, seed=self.spec.seed
            )
        return self._object_scan

    @property
    def canonical_offset(self) -> float:
        """phi, radians: the body's yaw in the canonical frame's gripper (the object scan's grasp)."""
        return float(yaw_of(self.object_scan.T_gripper_body[:3, :3]))

    def model_views(self) -> tuple[CameraModel, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
        """The object scan in the base frame: camera and [(rgb, depth_raw, T_base_gripper)]."""
        scan = self.object_scan
        views = [(rgb, depth, self.T_base_station @ T) for rgb, depth, T in scan.views]
        return self._station_camera(scan.camera), views

    def scan_pose(self, wrist_yaw: float = 0.0) -> np.ndarray:
        """T_base_gripper (4, 4) where the in-hand camera sees the held product."""
        return self.T_base_station @ inhand.gripper_pose(wrist_yaw)

    def inhand_view(self, T_base_gripper: np.ndarray, seed: int | None = None) -> View:
        """The in-hand camera's view of the held product; the gripper must be at the scan pose."""
        T = np.asarray(T_base_gripper, float)
        with self._lock:
            if self.held is None:
                raise CellError("in-hand view: the gripper holds nothing")
            station = self.scan_pose(0.0)[:3, 3]
            if np.linalg.norm(T[:3, 3] - station) > STATION_TOLERANCE:
                raise CellError(
                    f"in-hand view: TCP at {T[:3, 3].round(3).tolist()} is not at the scan station {station.round(3).tolist()}"
                )
            wrist = float(yaw_of((np.linalg.inv(self.T_base_station) @ T)[:3, :3]))
            psi = float(wrap_angle(self.held.beta - self.canonical_offset))
            self._views += 1
            view = inhand.render_inhand_view(
                self.product,
                psi,
                seed=self.spec.seed * 7 + self._views,
                T_gripper_body_scan=self.object_scan.T_gripper_body,
                wrist_yaw=wrist,
            )
        return View(view.rgb, view.depth_raw, self._station_camera(view.camera))

    def held_object_yaw(self) -> float | None:
        """The true psi (radians) of the held product, for tests; None when nothing is held."""
        with self._lock:
            return (
                None
                if self.held is None
                else float(wrap_angle(self.held.beta - self.canonical_offset))
            )

    def _station_camera(self, camera: CameraModel) -> CameraModel:
        return CameraModel(
            camera.K,
            camera.depth_scale,
            self.T_base_station @ camera.T_world_camera,
            camera.distortion,
        )

    # -- the conveyor and the report -------------------------------------------------------------

    def place_pose(self) -> tuple[np.ndarray, float]:
        """The configured place point (3,) metres on the belt surface and its yaw (radians)."""
        return np.asarray(self.spec.conveyor_point, float), float(self.spec.conveyor_yaw)

    def report(self) -> dict:
        """JSON-able summary: trays served, placements with their orientation errors."""
        with self._lock:
            return {
                "cell": self.spec.name,
                "tray": self.tray_number,
                "left_in_tray": len(self.products),
                "holding": self.held is not None,
                "failed_seals": self.failed_seals,
                "placements": [self.judge(p) for p in self.placements],
            }
