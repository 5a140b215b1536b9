"""Products, their object-scan model, in-hand orientation, the ring view and the requested face."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response
from starlette.concurrency import run_in_threadpool

from pickgrid.api import schemas
from pickgrid.api.deps import AnyRole, IdPath, Labeller, Robot, SessionDep, StateDep
from pickgrid.api.forms import read_form
from pickgrid.api.views import product_out
from pickgrid.services import products as service
from pickgrid.store import products

router = APIRouter(prefix="/api/products", tags=["products"])
PNG: dict[int | str, dict[str, Any]] = {200: {"content": {"image/png": {}}}}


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


@router.post("/{product_id}/model", status_code=201, response_model=schemas.ModelBuilt)
async def upload_model(
    request: Request, state: StateDep, _user: Robot, product_id: IdPath
) -> schemas.ModelBuilt:
    """Build the product's object model from an object scan (views while the wrist turns)."""
    await run_in_threadpool(service.require_product, state, product_id)  # before reading the upload
    form = await read_form(request)
    return await run_in_threadpool(service.build_model, state, product_id, form)


@router.post("/{product_id}/orient", response_model=schemas.Orientation)
async def orient(
    request: Request, state: StateDep, _user: Robot, product_id: IdPath
) -> schemas.Orientation:
    """How the held product is turned in the gripper: p_gripper = Rz(object_yaw) p_canonical + t."""
    sha = await run_in_threadpool(service.model_of, state, product_id)
    form = await read_form(request)
    return await run_in_threadpool(service.orient, state, sha, form)


@router.get("/{product_id}/ring.png", response_class=Response, responses=PNG)
def ring_png(state: StateDep, session: SessionDep, _user: AnyRole, product_id: IdPath) -> Response:
    """The flattened ring view of the product's sides."""
    return Response(service.ring_png(state, session, product_id), media_type="image/png")


@router.get("/{product_id}/reference.png", response_class=Response, responses=PNG)
def reference_png(
    state: StateDep, session: SessionDep, _user: AnyRole, product_id: IdPath
) -> Response:
    data = service.reference_photo(state, session, product_id)
    return Response(data, media_type="image/png" if data[:4] == b"\x89PNG" else "image/jpeg")


@router.put("/{product_id}/face", response_model=schemas.ProductOut)
def set_face(
    state: StateDep, session: SessionDep, _user: Labeller, product_id: IdPath, body: schemas.FaceIn
) -> schemas.ProductOut:
    """Store the requested rotation: an angle, or a click (ring_x, ring_y) on ring.png."""
    return service.set_face(state, session, product_id, body)
