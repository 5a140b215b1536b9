"""The object model: SIFT keypoints of the object scan in the canonical frame, size, ring crops.

The canonical frame is the gripper frame of the object scan (the product does not move in the gripper
while the wrist turns), so a keypoint's 3D position in the gripper frame of its view is its canonical
position. The model keeps every view's keypoints (points (M, 3) metres, descriptors (M, 128)), the
views cropped by the bounding box of all masks (for the ring view), each view's face azimuth (the
canonical direction from the product's axis towards the camera) and the size measured from the fused
point cloud. It also keeps what it was built from, so the ring can use the exact scan geometry: the
scan camera (K, distortion, depth scale, T_world_camera), every view's T_world_gripper, the crop box
and the strip order. It is serialised to one `.npz` blob that loads without recomputation; blobs of
format 1 (written before the camera and poses were kept) still load, with those fields None.
"""

from __future__ import annotations

import io
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from pickgrid.geometry import CameraModel, invert_rigid, transform_points, wrap_angle
from pickgrid.orient.errors import ModelError, OrientError, ViewsError
from pickgrid.orient.features import Features, extract_features
from pickgrid.orient.segment import segment_held_product
from pickgrid.orient.validate import check_size, check_view

logger = logging.getLogger(__name__)

FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)  # format 1: no scan camera, poses, crop box or strip order
VOXEL = 0.002  # metres, down-sampling of the fused cloud
SIZE_TOLERANCE = (0.01, 0.15)  # a measured side is ok within max(10 mm, 15 %) of the stated side
CLOUD_STRIDE = 2  # pixels: every other mask pixel goes into the fused cloud
MIN_VIEWS, MAX_VIEWS = 2, 64


@dataclass
class ObjectModel:
    """A built object model (see the module docstring). Arrays: M keypoints over n views.

    points : (M, 3) float metres, canonical frame. descriptors : (M, 128) float32. view_of : (M,) int.
    crops : (n, hc, wc, 3) uint8 RGB. face_azimuths : (n,) radians, canonical frame.
    stated_size, measured_size : (w, l, h) metres. centre_xy : (2,) metres, the product axis (canonical).
    The scan it was built from (None in models loaded from format-1 blobs), all in strip order:
    camera : the object scan's CameraModel. T_world_gripper : (n, 4, 4) each crop's gripper pose.
    crop_box : (4,) int (x0, y0, x1, y1) image pixels, crop pixel (u, v) = image (u + x0, v + y0).
    strip_order : (n,) int, the input view index (as in view_of) of each crop.
    """

    points: np.ndarray
    descriptors: np.ndarray
    view_of: np.ndarray
    crops: np.ndarray
    face_azimuths: np.ndarray
    stated_size: tuple[float, float, float]
    measured_size: tuple[float, float, float]
    centre_xy: np.ndarray
    keypoints_per_view: list[int]
    camera: CameraModel | None = None
    T_world_gripper: np.ndarray | None = None
    crop_box: np.ndarray | None = None
    strip_order: np.ndarray | None = None
    # derived objects, never copied by dataclasses.replace (a replaced model gets its own)
    _matchers: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n_views(self) -> int:
        return int(len(self.crops))

    @property
    def has_scan_geometry(self) -> bool:
        """True when the scan camera, poses and crop box are known (not an old format-1 model)."""
        return (
            self.camera is not None
            and self.T_world_gripper is not None
            and self.crop_box is not None
        )

    @property
    def size_ok(self) -> bool:
        return _size_ok(self.stated_size, self.measured_size)

    def summary(self) -> dict[str, Any]:
        """JSON-ready facts for the API response."""
        return {
            "views": self.n_views,
            "keypoints": int(len(self.points)),
            "keypoints_per_view": [int(k) for k in self.keypoints_per_view],
            "measured_size": [round(float(s), 4) for s in self.measured_size],
            "stated_size": [float(s) for s in self.stated_size],
            "size_ok": bool(self.size_ok),
            "ring_size": list(self.crops.shape[1:3]),
        }

    def to_bytes(self) -> bytes:
        """An uncompressed `.npz` blob (fast to load); the inverse is `ObjectModel.from_bytes`."""
        meta: dict[str, Any] = {
            "version": FORMAT_VERSION,
            "stated_size": list(self.stated_size),
            "measured_size": list(self.measured_size),
            "keypoints_per_view": list(self.keypoints_per_view),
        }
        arrays = {name: getattr(self, name) for name in ARRAYS}
        if self.camera is not None:
            meta["depth_scale"] = self.camera.depth_scale
            arrays |= {
                "camera_K": self.camera.K,
                "camera_distortion": self.camera.distortion,
                "camera_T_world_camera": self.camera.T_world_camera,
            }
        arrays |= {k: getattr(self, k) for k in SCAN_ARRAYS if getattr(self, k) is not None}
        buf = io.BytesIO()
        np.savez(buf, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, blob: bytes) -> ObjectModel:
        """Load a model written by `to_bytes` (format 1 or 2); raises ModelError for anything else.

        A format-1 blob (before the scan camera and poses were kept) loads with camera,
        T_world_gripper, crop_box and strip_order None."""
        try:
            with np.load(io.BytesIO(blob), allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta"]).decode())
                arrays = {k: z[k] for k in ARRAYS}
                scan = {k: z[k] for k in (*CAMERA_ARRAYS, *SCAN_ARRAYS) if k in z.files}
        except (OSError, ValueError, KeyError, EOFError, json.JSONDecodeError) as exc:
            raise ModelError(f"not a serialised object model: {exc}") from exc
        if meta.get("version") not in READABLE_VERSIONS:
            raise ModelError(
                f"object model format {meta.get('version')!r}, expected one of {READABLE_VERSIONS}"
            )
        return cls(
            stated_size=tuple(meta["stated_size"]),
            measured_size=tuple(meta["measured_size"]),
            keypoints_per_view=list(meta["keypoints_per_view"]),
            camera=_camera_from(scan, meta),
            T_world_gripper=scan.get("T_world_gripper"),
            crop_box=scan.get("crop_box"),
            strip_order=scan.get("strip_order"),
            **arrays,
        )

    def matcher(self, kind: str, factory: Callable[[np.ndarray], Any]) -> Any:
        """A derived object (descriptor matcher, default ring) built once from the descriptors and kept."""
        if kind not in self._matchers:
            self._matchers[kind] = factory(self.descriptors)
        return self._matchers[kind]


ARRAYS = ("points", "descriptors", "view_of", "crops", "face_azimuths", "centre_xy")
CAMERA_ARRAYS = ("camera_K", "camera_distortion", "camera_T_world_camera")
SCAN_ARRAYS = ("T_world_gripper", "crop_box", "strip_order")


def _camera_from(scan: dict[str, np.ndarray], meta: dict[str, Any]) -> CameraModel | None:
    """The stored scan camera, or None when the blob has none (format 1)."""
    if not all(k in scan for k in CAMERA_ARRAYS):
        return None
    try:
        return CameraModel(
            K=scan["camera_K"],
            depth_scale=float(meta["depth_scale"]),
            T_world_camera=scan["camera_T_world_camera"],
            distortion=scan["camera_distortion"],
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"object model: bad stored scan camera: {exc}") from exc


def pair_views(
    rgbs: Sequence[np.ndarray], depths_m: Sequence[np.ndarray], poses: Sequence[Any]
) -> list[tuple]:
    """Zip separately uploaded images and poses into views, raising ViewsError when the counts differ."""
    counts = (len(rgbs), len(depths_m), len(poses))
    if len(set(counts)) != 1:
        raise ViewsError(
            f"mismatched view counts: {counts[0]} rgb, {counts[1]} depth, {counts[2]} poses"
        )
    return list(zip(rgbs, depths_m, poses, strict=True))


def build_object_model(
    views: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    camera: CameraModel,
    product_size: tuple[float, float, float],
    progress: Callable[[int, int], None] | None = None,
) -> ObjectModel:
    """Build the model from the object scan.

    views : (rgb (H, W, 3) uint8, depth_m (H, W) float metres NaN = none, T_world_gripper (4, 4)) each.
    product_size : stated (w, l, h) metres. progress : called as progress(done, total) after each view.
    """
    checked = _check_views(views)
    size = check_size(product_size)
    total = len(checked) + 1
    segs, feats = [], []
    for i, (rgb, depth, T) in enumerate(checked):
        seg = segment_held_product(depth, camera, T, size, method="ours")
        segs.append(seg)
        feats.append(extract_features(rgb, depth, seg.mask, seg.box, camera, T, crop=True))
        if progress is not None:
            progress(i + 1, total)
    if sum(len(f) for f in feats) == 0:
        raise ModelError("no SIFT keypoints on the product in any view: the model cannot be built")
    measured, centre = measure_size(checked, segs, camera)
    model = _assemble(checked, segs, feats, camera, size, measured, centre)
    if progress is not None:
        progress(total, total)
    logger.info(
        "object model: %d views, %d keypoints, size %s",
        model.n_views,
        len(model.points),
        model.measured_size,
    )
    return model


def _check_views(views: Sequence) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    if views is None or len(views) == 0:
        raise ViewsError(
            "no views: an object scan needs at least 2 views of the product in the gripper"
        )
    if not MIN_VIEWS <= len(views) <= MAX_VIEWS:
        raise ViewsError(f"expected {MIN_VIEWS}..{MAX_VIEWS} views, got {len(views)}")
    out = []
    for i, view in enumerate(views):
        if len(view) != 3:
            raise ViewsError(
                f"view {i}: expected (rgb, depth_m, T_world_gripper), got {len(view)} items"
            )
        out.append(check_view(view[0], view[1], view[2], index=i))
    shapes = {v[0].shape for v in out}
    if len(shapes) != 1:
        raise ViewsError(f"all views must have the same image size, got {sorted(shapes)}")
    return out


def _assemble(views, segs, feats: list[Features], camera, size, measured, centre) -> ObjectModel:
    x0 = min(s.box[0] for s in segs)
    y0 = min(s.box[1] for s in segs)
    x1 = max(s.box[2] for s in segs)
    y1 = max(s.box[3] for s in segs)
    crops = np.stack([np.ascontiguousarray(v[0][y0:y1, x0:x1]) for v in views])
    azimuths, senses = _face_azimuths(views, camera, centre)
    order = _strip_order(azimuths, senses)
    poses = np.stack([np.asarray(v[2], float) for v in views])
    return ObjectModel(
        points=np.concatenate([f.points_gripper for f in feats]),
        descriptors=np.concatenate([f.descriptors for f in feats]).astype(np.float32),
        view_of=np.concatenate([np.full(len(f), i, np.int32) for i, f in enumerate(feats)]),
        crops=crops[order],
        face_azimuths=azimuths[order],
        stated_size=size,
        measured_size=measured,
        centre_xy=centre,
        keypoints_per_view=[len(f) for f in feats],
        camera=camera,
        T_world_gripper=poses[order],
        crop_box=np.array([x0, y0, x1, y1], np.int64),
        strip_order=order.astype(np.int64),
    )  # crops, face_azimuths and poses are in strip order; view_of indexes the input order


def _face_azimuths(views, camera: CameraModel, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per view: the canonical azimuth facing the camera (n,) and the sense (+1/-1) in which the
    azimuth grows towards the image's right edge (n,)."""
    azimuths, senses = [], []
    for _, _, T in views:
        T_gripper_camera = invert_rigid(T) @ camera.T_world_camera
        c = T_gripper_camera[:3, 3]
        phi = float(np.arctan2(c[1] - centre[1], c[0] - centre[0]))
        tangent = np.array([-np.sin(phi), np.cos(phi), 0.0])
        azimuths.append(phi)
        senses.append(1.0 if tangent @ T_gripper_camera[:3, 0] >= 0 else -1.0)
    return np.array(azimuths), np.array(senses)


def _strip_order(azimuths: np.ndarray, senses: np.ndarray) -> np.ndarray:
    """View order for the ring strip: azimuth must progress across crops the way it does inside a crop."""
    order = np.arange(len(azimuths))
    if len(azimuths) < 2:
        return order
    progression = np.sign(np.sum(np.asarray(wrap_angle(np.diff(azimuths)))))
    return order if progression == np.sign(np.median(senses)) else order[::-1]


def measure_size(views, segs, camera: CameraModel) -> tuple[tuple[float, float, float], np.ndarray]:
    """(w, l, h) metres of the fused, cleaned point cloud (gripper frame) and its axis centre (2,)."""
    import open3d as o3d  # heavy import, only needed when building a model

    clouds = []
    for (_, depth, T), seg in zip(views, segs, strict=True):
        sparse = np.zeros_like(seg.mask)
        sparse[::CLOUD_STRIDE, ::CLOUD_STRIDE] = seg.mask[::CLOUD_STRIDE, ::CLOUD_STRIDE]
        pts_cam, _ = camera.depth_to_points(depth, sparse)
        clouds.append(transform_points(invert_rigid(T) @ camera.T_world_camera, pts_cam))
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.concatenate(clouds)))
    pcd = pcd.voxel_down_sample(VOXEL)
    pcd, _ = pcd.remove_statistical_outlier(nb_neighbors=20, std_ratio=2.0)
    pts = np.asarray(pcd.points)
    if len(pts) < 50:
        raise ModelError(
            f"the fused point cloud has {len(pts)} points after cleaning, expected at least 50"
        )
    (cx, cy), (a, b), _ = cv2.minAreaRect(pts[:, :2].astype(np.float32))
    lo, hi = np.percentile(pts[:, 2], [0.5, 99.5])
    w, length = sorted((float(a), float(b)))
    return (w, length, float(hi - min(lo, 0.0))), np.array([cx, cy], float)


def _size_ok(stated, measured) -> bool:
    abs_tol, rel_tol = SIZE_TOLERANCE
    s_w, s_l = sorted(stated[:2])
    pairs = [(s_w, measured[0]), (s_l, measured[1]), (stated[2], measured[2])]
    return all(abs(m - s) <= max(abs_tol, rel_tol * s) for s, m in pairs)


def require_model(model: object) -> ObjectModel:
    if not isinstance(model, ObjectModel):
        raise OrientError(f"expected an ObjectModel, got {type(model).__name__}")
    return model
