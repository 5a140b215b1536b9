"""Products, their object-scan model, in-hand orientation, the ring view and the requested face."""

from __future__ import annotations

import logging
import time
from functools import lru_cache
from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from pickgrid.api import schemas
from pickgrid.api.deps import AnyRole, IdPath, Labeller, Robot, SessionDep, StateDep
from pickgrid.api.errors import UploadError
from pickgrid.api.metrics import ORIENT_LATENCY
from pickgrid.api.uploads import decode_colour, decode_depth, parse_meta, read_upload
from pickgrid.api.views import product_out
from pickgrid.geometry import CameraModel, wrap_angle
from pickgrid.geometry.transforms import as_pose
from pickgrid.orient import (
    ObjectModel,
    build_object_model,
    estimate_orientation,
    render_ring,
    ring_angle_at,
    ring_point_at,
)
from pickgrid.store import products
from pickgrid.store.blobs import BlobStore, BlobWriter
from pickgrid.store.models import ModelStatus, Product

logger = logging.getLogger(__name__)
router = APIRouter(prefix="/api/products", tags=["products"])

CACHED_MODELS = 32  # decoded object models kept in memory
MAX_FORM_FILES = 2 * 64 + 4


@lru_cache(maxsize=CACHED_MODELS)
def _model(blobs: BlobStore, sha: str) -> Any:
    """A stored object model, decoded once (its matcher index stays in memory with it)."""
    return ObjectModel.from_bytes(blobs.read(sha))


@lru_cache(maxsize=CACHED_MODELS)
def _ring(blobs: BlobStore, sha: str) -> Any:
    """The ring view of a stored model: the image served as ring.png and the map its clicks go through."""
    return render_ring(_model(blobs, sha))


@lru_cache(maxsize=CACHED_MODELS)
def _ring_png(blobs: BlobStore, sha: str) -> bytes:
    return bytes(_ring(blobs, sha).to_png())


def _ring_marker(blobs: BlobStore, product: Product) -> list[float] | None:
    """Where the requested face sits on ring.png, or None without a face or a model."""
    if product.requested_rotation is None or product.model_blob is None:
        return None
    x, y = ring_point_at(_ring(blobs, product.model_blob), product.requested_rotation)
    return [round(float(x), 1), round(float(y), 1)]


@router.post("", status_code=201, response_model=schemas.ProductOut)
def create_product(
    session: SessionDep, _user: Robot, body: schemas.ProductIn
) -> schemas.ProductOut:
    product = products.create_product(session, body.name, body.width, body.length, body.height)
    session.commit()
    return product_out(product)


@router.get("", response_model=list[schemas.ProductOut])
def list_products(session: SessionDep, _user: AnyRole) -> list[schemas.ProductOut]:
    return [product_out(p) for p in products.list_products(session)]


@router.get("/{product_id}", response_model=schemas.ProductOut)
def get_product(session: SessionDep, _user: AnyRole, product_id: IdPath) -> schemas.ProductOut:
    return product_out(products.get_product(session, product_id))


def _require_product(state: StateDep, product_id: int) -> None:
    with state.sessions() as session:
        products.get_product(session, product_id)


async def _form(request: Request) -> Any:
    try:
        return await request.form(max_files=MAX_FORM_FILES, max_fields=16)
    except HTTPException:  # the request limits' 413
        raise
    except Exception as exc:  # starlette raises its own MultiPartException for malformed bodies
        raise UploadError(422, f"cannot read the multipart form: {exc}") from exc


def _file(form: Any, name: str) -> UploadFile:
    value = form.get(name)
    if not isinstance(value, UploadFile):
        raise UploadError(422, f"{name}: the file is missing")
    return value


def _read_views(state: StateDep, form: Any, count: int) -> tuple[list[bytes], list[Any], list[Any]]:
    files = {key for key, value in form.multi_items() if isinstance(value, UploadFile)}
    expected = {f"{kind}_{i}" for i in range(count) for kind in ("rgb", "depth")}
    if files != expected:
        extra, missing = sorted(files - expected), sorted(expected - files)
        raise UploadError(
            422,
            f"meta lists {count} views but the files do not match: missing {missing}, "
            f"unexpected {extra}",
        )
    limit, pixels = state.settings.max_upload_bytes, state.settings.max_image_pixels
    rgb_bytes, colours, depths = [], [], []
    for i in range(count):
        data = read_upload(_file(form, f"rgb_{i}"), f"rgb_{i}", limit)
        colour = decode_colour(data, f"rgb_{i}", pixels)
        depth = decode_depth(
            read_upload(_file(form, f"depth_{i}"), f"depth_{i}", limit), f"depth_{i}", pixels
        )
        if colour.shape[:2] != depth.shape:
            raise UploadError(422, f"view {i}: rgb and depth sizes differ")
        rgb_bytes.append(data)
        colours.append(colour)
        depths.append(depth)
    return rgb_bytes, colours, depths


@router.post("/{product_id}/model", status_code=201)
async def upload_model(
    request: Request, state: StateDep, _user: Robot, product_id: IdPath
) -> dict[str, Any]:
    """Build the product's object model from an object scan (views while the wrist turns)."""
    await run_in_threadpool(_require_product, state, product_id)  # before reading the upload
    form = await _form(request)
    meta = parse_meta(
        form.get("meta") if isinstance(form.get("meta"), str) else None, schemas.ModelMeta
    )
    if len(meta.views) > state.settings.max_views:
        raise UploadError(413, f"at most {state.settings.max_views} views, got {len(meta.views)}")
    camera = CameraModel.from_dict(meta.camera.model_dump())
    poses = [
        as_pose(view.T_world_gripper, f"views[{i}].T_world_gripper")
        for i, view in enumerate(meta.views)
    ]
    rgb_bytes, colours, depths = await run_in_threadpool(_read_views, state, form, len(meta.views))
    return await run_in_threadpool(
        _build_and_store, state, product_id, camera, poses, rgb_bytes, colours, depths
    )


def _build_and_store(
    state: StateDep,
    product_id: int,
    camera: CameraModel,
    poses: list[Any],
    rgb_bytes: list[bytes],
    colours: list[Any],
    depths: list[Any],
) -> dict[str, Any]:
    """Build the model (seconds; progress over the WebSocket), then store it, its ring and photo at once."""
    with state.sessions() as session:
        product = products.get_product(session, product_id)
        size = (product.width, product.length, product.height)

    def progress(done: int, total: int) -> None:
        state.hub.publish("model.progress", product_id=product_id, done=done, total=total)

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
            product.ring_blob = writer.put(_ring_png(state.blobs, product.model_blob), "image/png")
            product.reference_blob = writer.put(rgb_bytes[0], "image/png")
            product.model_summary = model.summary()
            product.model_status = ModelStatus.ready.value
            product.ring_marker = _ring_marker(state.blobs, product)
            writer.commit()
        except BaseException:
            session.rollback()
            writer.rollback_files()
            raise
    state.hub.publish(
        "model.progress", product_id=product_id, done=len(views), total=len(views), status="ready"
    )
    return {"product_id": product_id, **model.summary()}


def _product_with_model(session: Any, product_id: int) -> tuple[Product, str]:
    product = products.get_product(session, product_id)
    return product, products.require_model(product)


@router.post("/{product_id}/orient")
async def orient(
    request: Request, state: StateDep, session: SessionDep, _user: Robot, product_id: IdPath
) -> dict[str, Any]:
    """How the held product is turned in the gripper: p_gripper = Rz(object_yaw) p_canonical + t."""
    _, sha = _product_with_model(session, product_id)
    form = await _form(request)
    meta = parse_meta(
        form.get("meta") if isinstance(form.get("meta"), str) else None, schemas.OrientMeta
    )
    camera = CameraModel.from_dict(meta.camera.model_dump())
    T_world_gripper = as_pose(meta.T_world_gripper, "T_world_gripper")
    limit, pixels = state.settings.max_upload_bytes, state.settings.max_image_pixels
    rgb_file, depth_file = _file(form, "rgb"), _file(form, "depth")

    def estimate() -> dict[str, Any]:

        colour = decode_colour(read_upload(rgb_file, "rgb", limit), "rgb", pixels)
        depth = decode_depth(read_upload(depth_file, "depth", limit), "depth", pixels)
        if colour.shape[:2] != depth.shape:
            raise UploadError(422, "rgb and depth sizes differ")

        started = time.perf_counter()
        result = estimate_orientation(
            _model(state.blobs, sha),
            colour,
            camera.depth_metres(depth),
            camera,
            T_world_gripper,
            method=meta.method,
        )
        ORIENT_LATENCY.observe(time.perf_counter() - started)
        return result.to_dict()

    return await run_in_threadpool(estimate)


@router.get(
    "/{product_id}/ring.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def ring_png(state: StateDep, session: SessionDep, _user: AnyRole, product_id: IdPath) -> Response:
    """The flattened ring view of the product's sides."""
    _, sha = _product_with_model(session, product_id)
    return Response(_ring_png(state.blobs, sha), media_type="image/png")


@router.get(
    "/{product_id}/reference.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def reference_png(
    state: StateDep, session: SessionDep, _user: AnyRole, product_id: IdPath
) -> Response:
    product = products.get_product(session, product_id)
    if product.reference_blob is None:
        raise UploadError(404, f"product {product_id} has no reference photo")
    data = state.blobs.read(product.reference_blob)
    return Response(data, media_type="image/png" if data[:4] == b"\x89PNG" else "image/jpeg")


@router.put("/{product_id}/face", response_model=schemas.ProductOut)
def set_face(
    state: StateDep, session: SessionDep, _user: Labeller, product_id: IdPath, body: schemas.FaceIn
) -> schemas.ProductOut:
    """Store the requested rotation: an angle, or a click (ring_x, ring_y) on ring.png."""
    if body.angle is not None:
        angle = wrap_angle(body.angle)
    elif body.ring_x is not None and body.ring_y is not None:
        _, sha = _product_with_model(session, product_id)
        # RingError (-> 422) when the click is off the ring
        angle = wrap_angle(float(ring_angle_at(_ring(state.blobs, sha), body.ring_x, body.ring_y)))
    else:
        raise UploadError(422, "give either angle, or ring_x and ring_y")
    product = products.get_product(session, product_id)
    product.requested_rotation = angle
    product.ring_marker = _ring_marker(state.blobs, product)
    session.commit()
    state.hub.publish("product.updated", product_id=product.id, requested_rotation=angle)
    return product_out(product)
