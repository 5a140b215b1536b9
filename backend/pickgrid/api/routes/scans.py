"""Scans: upload, listing, images, the labeller queue, and the shown/left/tools event log."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Form, Query, Response, UploadFile

from pickgrid.api import schemas
from pickgrid.api.deps import AnyRole, IdPath, Labeller, Robot, SessionDep, StateDep
from pickgrid.api.errors import UploadError
from pickgrid.api.scan_data import colourised_depth
from pickgrid.api.uploads import decode_colour, decode_depth, encode_png, parse_meta, read_upload
from pickgrid.api.views import scan_out, scans_out
from pickgrid.geometry import CameraModel
from pickgrid.store import events, scans
from pickgrid.store.blobs import BlobWriter

router = APIRouter(prefix="/api", tags=["scans"])


def _product_id(raw: int | str | None) -> int | None:
    if raw is None or isinstance(raw, int):
        return raw
    if raw.isdigit():
        return int(raw)
    raise UploadError(422, f"meta.product_id: expected a product id, got {raw!r}")


@router.post("/scans", status_code=201, response_model=schemas.ScanCreated)
def upload_scan(
    state: StateDep,
    session: SessionDep,
    user: Robot,
    rgb: Annotated[UploadFile, File(description="colour image, 8-bit PNG or JPEG, 3 channels")],
    depth: Annotated[UploadFile, File(description="depth image, 16-bit single-channel PNG")],
    meta: Annotated[str, Form(description="JSON: camera, kind, product_id, cell")],
) -> schemas.ScanCreated:
    settings = state.settings
    parsed = parse_meta(meta, schemas.ScanMeta)
    camera = CameraModel.from_dict(parsed.camera.model_dump())
    rgb_bytes = read_upload(rgb, "rgb", settings.max_upload_bytes)
    depth_bytes = read_upload(depth, "depth", settings.max_upload_bytes)
    colour = decode_colour(rgb_bytes, "rgb", settings.max_image_pixels)
    depth_raw = decode_depth(depth_bytes, "depth", settings.max_image_pixels)
    if colour.shape[:2] != depth_raw.shape:
        raise UploadError(
            422,
            f"rgb is {colour.shape[1]}x{colour.shape[0]} but depth is "
            f"{depth_raw.shape[1]}x{depth_raw.shape[0]}; they must be equal",
        )
    writer = BlobWriter(state.blobs, session)
    try:
        scan = scans.create_scan(
            session,
            width=colour.shape[1],
            height=colour.shape[0],
            camera=camera.to_dict(),
            rgb_blob=writer.put(
                rgb_bytes, "image/png" if rgb_bytes[:4] == b"\x89PNG" else "image/jpeg"
            ),
            depth_blob=writer.put(depth_bytes, "image/png"),
            kind=parsed.kind,
            product_id=_product_id(parsed.product_id),
            cell=parsed.cell,
            created_by=user.id,
        )
        session.commit()
    except BaseException:
        session.rollback()
        writer.rollback_files()
        raise
    state.hub.publish("scan.created", scan_id=scan.id, cell=parsed.cell, product_id=scan.product_id)
    return schemas.ScanCreated(id=scan.id, width=scan.width, height=scan.height)


@router.get("/scans", response_model=list[schemas.ScanOut])
def list_scans(
    session: SessionDep,
    _user: AnyRole,
    status: str | None = None,
    cell: str | None = None,
    product_id: Annotated[int, Query(ge=1, le=2**31 - 1)] | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
) -> list[schemas.ScanOut]:
    rows = scans.list_scans(
        session, status=status, cell=cell, product_id=product_id, limit=limit, offset=offset
    )
    return scans_out(session, rows)


@router.get("/scans/{scan_id}", response_model=schemas.ScanOut)
def get_scan(session: SessionDep, _user: AnyRole, scan_id: IdPath) -> schemas.ScanOut:
    return scan_out(session, scans.get_scan(session, scan_id))


@router.get(
    "/scans/{scan_id}/rgb", response_class=Response, responses={200: {"content": {"image/png": {}}}}
)
def get_rgb(state: StateDep, session: SessionDep, _user: AnyRole, scan_id: IdPath) -> Response:
    scan = scans.get_scan(session, scan_id)
    data = state.blobs.read(scan.rgb_blob)
    media = "image/png" if data[:4] == b"\x89PNG" else "image/jpeg"
    return Response(data, media_type=media, headers={"Cache-Control": "private, max-age=86400"})


@router.get(
    "/scans/{scan_id}/depth.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def get_depth(
    state: StateDep, session: SessionDep, _user: AnyRole, scan_id: IdPath, view: str = "raw"
) -> Response:
    """The 16-bit depth as uploaded (`view=raw`) or a false-colour overlay (`view=color`)."""
    scan = scans.get_scan(session, scan_id)
    data = state.blobs.read(scan.depth_blob)
    if view in ("color", "colour"):
        data = encode_png(colourised_depth(state.images.depth_raw(scan)))
    elif view != "raw":
        raise UploadError(422, f"view must be raw or color, got {view!r}")
    return Response(
        data, media_type="image/png", headers={"Cache-Control": "private, max-age=86400"}
    )


@router.post(
    "/queue/next",
    response_model=schemas.ScanOut,
    responses={204: {"description": "no scan waiting"}},
)
def next_scan(
    state: StateDep, session: SessionDep, user: Labeller, body: schemas.LeaseIn | None = None
) -> schemas.ScanOut | Response:
    """Lease the next unlabelled scan to the caller; two labellers never hold one scan."""
    lease = (
        body.lease_seconds if body and body.lease_seconds else None
    ) or state.settings.labeller_lease_seconds
    scan = scans.lease_next_scan(session, user.id, lease, skip=body.skip if body else ())
    if scan is None:
        session.commit()
        return Response(status_code=204)
    out = scan_out(session, scan)
    session.commit()
    return out


@router.post("/scans/{scan_id}/lease", response_model=schemas.ScanOut)
def lease_scan(
    state: StateDep,
    session: SessionDep,
    user: Labeller,
    scan_id: IdPath,
    body: schemas.LeaseIn | None = None,
) -> schemas.ScanOut:
    """Lease this scan to the caller (reopening it by id); 409 while another labeller holds it."""
    lease = (
        body.lease_seconds if body and body.lease_seconds else None
    ) or state.settings.labeller_lease_seconds
    scan = scans.lease_scan(session, scan_id, user.id, lease)
    session.commit()
    return scan_out(session, scan)


@router.post("/scans/{scan_id}/release", response_model=schemas.ScanOut)
def release_scan(session: SessionDep, user: Labeller, scan_id: IdPath) -> schemas.ScanOut:
    scan = scans.release_scan(session, scan_id, user.id)
    session.commit()
    return scan_out(session, scan)


@router.post("/scans/{scan_id}/events", status_code=201)
def scan_event(
    session: SessionDep, user: Labeller, scan_id: IdPath, body: schemas.ScanEventIn
) -> dict[str, int]:
    """Log that the scan was shown or left, or which tools are on (for annotations per minute)."""
    scans.get_scan(session, scan_id)
    type_ = {"shown": "scan.shown", "left": "scan.left", "tools": "tools"}[body.type]
    event = events.record(session, type_, user.id, scan_id, tools=body.tools)
    session.commit()
    return {"id": event.id}
