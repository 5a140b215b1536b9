"""Scans: upload, listing, images, the labeller queue, and the shown/left/tools event log."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Query, Response, UploadFile

from pickgrid.api import schemas
from pickgrid.api.compute import ScanRef
from pickgrid.api.deps import (
    AnyRole,
    AppState,
    IdPath,
    Labeller,
    Robot,
    SessionDep,
    StateDep,
)
from pickgrid.api.scan_data import colourised_depth
from pickgrid.api.uploads import encode_png
from pickgrid.api.views import scan_out, scans_out
from pickgrid.services import scans as service
from pickgrid.store import events, scans
from pickgrid.store.models import Scan

router = APIRouter(prefix="/api", tags=["scans"])


@router.post("/scans", status_code=201, response_model=schemas.ScanCreated)
def upload_scan(
    state: StateDep,
    session: SessionDep,
    user: Robot,
    rgb: Annotated[UploadFile, File(description="colour image, 8-bit PNG or JPEG, 3 channels")],
    meta: Annotated[str, Form(description="JSON: camera, kind, product_id, cell")],
    depth: Annotated[
        UploadFile | None,
        File(
            description="depth image, 16-bit single-channel PNG; leave out for an RGB-only camera"
        ),
    ] = None,
) -> schemas.ScanCreated:
    return service.upload(state, session, user, rgb, depth, meta)


@router.get("/scans", response_model=list[schemas.ScanOut])
def list_scans(
    session: SessionDep,
    _user: AnyRole,
    status: Annotated[str, Query(max_length=16)] | None = None,
    cell: Annotated[str, Query(max_length=120)] | None = None,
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
    state: StateDep,
    session: SessionDep,
    _user: AnyRole,
    scan_id: IdPath,
    view: Literal["raw", "color", "colour"] = "raw",
) -> Response:
    """The 16-bit depth as uploaded (`view=raw`) or a false-colour overlay (`view=color`)."""
    scan = scans.get_scan(session, scan_id)
    data = state.blobs.read(scan.depth_blob)
    if view != "raw":
        data = encode_png(colourised_depth(state.images.depth_raw(scan)))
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
    lease = scans.bounded_lease(
        body.lease_seconds if body else None,
        state.settings.labeller_lease_seconds,
        state.settings.max_labeller_lease_seconds,
    )
    scan = scans.lease_next_scan(session, user.id, lease, skip=body.skip if body else ())
    if scan is None:
        session.commit()
        return Response(status_code=204)
    out = scan_out(session, scan)
    session.commit()
    _prefetch(state, scan)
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
    lease = scans.bounded_lease(
        body.lease_seconds if body else None,
        state.settings.labeller_lease_seconds,
        state.settings.max_labeller_lease_seconds,
    )
    scan = scans.lease_scan(session, scan_id, user.id, lease)
    session.commit()
    _prefetch(state, scan)
    return scan_out(session, scan)


def _prefetch(state: AppState, scan: Scan) -> None:
    """Its labeller will ask for grid suggestions: a grid worker decodes its images meanwhile."""
    if state.compute is not None:
        state.compute.prefetch(ScanRef(scan.rgb_blob, scan.depth_blob, scan.camera))


@router.post("/scans/{scan_id}/release", response_model=schemas.ScanOut)
def release_scan(session: SessionDep, user: Labeller, scan_id: IdPath) -> schemas.ScanOut:
    """Give up the caller's lease; an admin releases anybody's."""
    scan = scans.release_scan(session, scan_id, user.id, force=user.role == "admin")
    session.commit()
    return scan_out(session, scan)


@router.post("/scans/{scan_id}/events", status_code=201, response_model=schemas.EventLogged)
def scan_event(
    session: SessionDep, user: Labeller, scan_id: IdPath, body: schemas.ScanEventIn
) -> schemas.EventLogged:
    """Log that the scan was shown or left, or which tools are on (for annotations per minute)."""
    scans.get_scan(session, scan_id)
    type_ = {"shown": "scan.shown", "left": "scan.left", "tools": "tools"}[body.type]
    event = events.record(session, type_, user.id, scan_id, tools=body.tools)
    session.commit()
    return schemas.EventLogged(id=event.id)
