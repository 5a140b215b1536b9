"""Products: the object model built from an object scan, in-hand orientation, the ring view, the face.

Model building and orientation take seconds of CPU: the routes run these functions in a worker thread
(each opens its own sessions), never on the event loop.
"""

from __future__ import annotations

import logging
import time

from sqlalchemy.orm import Session
from starlette.datastructures import FormData

from pickgrid import contract
from pickgrid.api import schemas
from pickgrid.api.deps import AppState
from pickgrid.api.errors import InvalidRequest, UploadError
from pickgrid.api.forms import check_same_size, form_meta, read_rgbd, read_views
from pickgrid.api.metrics import ORIENT_LATENCY
from pickgrid.api.views import product_out
from pickgrid.geometry import CameraModel, wrap_angle
from pickgrid.geometry.transforms import as_pose
from pickgrid.orient import build_object_model, estimate_orientation, ring_angle_at, ring_point_at
from pickgrid.services import notify
from pickgrid.store import products
from pickgrid.store.blobs import BlobWriter
from pickgrid.store.errors import NotFound
from pickgrid.store.models import ModelStatus, Product

logger = logging.getLogger(__name__)


def ring_marker(state: AppState, product: Product) -> list[float] | None:
    """Where the requested face sits on ring.png, or None without a face or a model."""
    if product.requested_rotation is None or product.model_blob is None:
        return None
    x, y = ring_point_at(state.models.ring(product.model_blob), product.requested_rotation)
    return [round(float(x), 1), round(float(y), 1)]


def require_product(state: AppState, product_id: int) -> None:
    """NotFound unless the product exists: checked before an upload for it is read."""
    with state.sessions() as session:
        products.get_product(session, product_id)


def model_of(state: AppState, product_id: int) -> str:
    """The product's object-model blob (NotFound: no product; Conflict: no model yet)."""
    with state.sessions() as session:
        return products.require_model(products.get_product(session, product_id))


def build_model(state: AppState, product_id: int, form: FormData) -> contract.ModelBuilt:
    """Build the product's object model from the object scan in `form` (views while the wrist turns),
    publishing progress, then store the model, its ring view and a reference photo together."""
    meta = form_meta(form, schemas.ModelMeta)
    if len(meta.views) > state.settings.max_views:
        raise UploadError(413, f"at most {state.settings.max_views} views, got {len(meta.views)}")
    camera = CameraModel.from_dict(meta.camera.model_dump())
    poses = [
        as_pose(view.T_world_gripper, f"views[{i}].T_world_gripper")
        for i, view in enumerate(meta.views)
    ]
    rgb_bytes, colours, depths = read_views(form, len(meta.views), state.settings)
    with state.sessions() as session:
        product = products.get_product(session, product_id)
        size = (product.width, product.length, product.height)

    def progress(done: int, total: int) -> None:
        notify.model_progress(state.hub, product_id, done, total)

    views = [
        (rgb, camera.depth_metres(depth), pose)
        for rgb, depth, pose in zip(colours, depths, poses, strict=True)
    ]
    started = time.perf_counter()
    model = build_object_model(views, camera, product_size=size, progress=progress)
    logger.info(
        "built object model for product %s in %.2fs", product_id, time.perf_counter() - started
    )
    with state.sessions() as session:
        writer = BlobWriter(state.blobs, session)
        try:
            product = products.get_product(session, product_id)
            product.model_blob = writer.put(model.to_bytes(), "application/x-pickgrid-model")
            product.ring_blob = writer.put(state.models.ring_png(product.model_blob), "image/png")
            product.reference_blob = writer.put(rgb_bytes[0], "image/png")
            product.model_summary = model.summary()
            product.model_status = ModelStatus.ready.value
            product.ring_marker = ring_marker(state, product)
            writer.commit()
        except BaseException:
            session.rollback()
            writer.rollback_files()
            raise
    notify.model_progress(state.hub, product_id, len(views), len(views), ready=True)
    return contract.ModelBuilt(product_id=product_id, **model.summary())


def orient(state: AppState, model_sha: str, form: FormData) -> contract.Orientation:
    """How the held product is turned in the gripper: p_gripper = Rz(object_yaw) p_canonical + t."""
    meta = form_meta(form, schemas.OrientMeta)
    camera = CameraModel.from_dict(meta.camera.model_dump())
    T_world_gripper = as_pose(meta.T_world_gripper, "T_world_gripper")
    _, colour, depth = read_rgbd(form, "rgb", "depth", state.settings)
    check_same_size(colour, depth)
    started = time.perf_counter()
    result = estimate_orientation(
        state.models.model(model_sha),
        colour,
        camera.depth_metres(depth),
        camera,
        T_world_gripper,
        method=meta.method,
    )
    ORIENT_LATENCY.observe(time.perf_counter() - started)
    return contract.Orientation(**result.to_dict())


def ring_png(state: AppState, session: Session, product_id: int) -> bytes:
    product = products.get_product(session, product_id)
    return state.models.ring_png(products.require_model(product))


def reference_photo(state: AppState, session: Session, product_id: int) -> bytes:
    product = products.get_product(session, product_id)
    if product.reference_blob is None:
        raise NotFound(f"product {product_id} has no reference photo")
    return state.blobs.read(product.reference_blob)


def set_face(
    state: AppState, session: Session, product_id: int, face: schemas.FaceIn
) -> contract.ProductOut:
    """Store the requested rotation: an angle, or a click (ring_x, ring_y) on ring.png; `clear` forgets it."""
    product = products.get_product(session, product_id)
    angle: float | None
    if face.clear:
        angle = None
    elif face.angle is not None:
        angle = wrap_angle(face.angle)
    elif face.ring_x is not None and face.ring_y is not None:
        sha = products.require_model(product)
        # RingError (-> 422) when the click is off the ring
        angle = wrap_angle(float(ring_angle_at(state.models.ring(sha), face.ring_x, face.ring_y)))
    else:
        raise InvalidRequest("give either angle, or ring_x and ring_y, or clear")
    product.requested_rotation = angle
    product.ring_marker = ring_marker(state, product)
    session.commit()
    notify.product_updated(state.hub, product.id, angle)
    return product_out(product)
