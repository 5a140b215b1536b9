"""Labels: create, list, patch, delete, in bulk too; and submitting a scan's accepted picks as a job."""

from __future__ import annotations

from typing import Any

import anyio
from fastapi import APIRouter, Request, Response
from sqlalchemy import Connection

from pickgrid.api import schemas
from pickgrid.api.deps import (
    AnyRoleDetached,
    AppState,
    IdPath,
    Labeller,
    LabellerClick,
    SessionDep,
    StateDep,
    recheck,
)
from pickgrid.api.views import SCAN_LABELS, json_response, label_out, labels_body, labels_json
from pickgrid.services import jobs as job_service
from pickgrid.services import labels as label_service
from pickgrid.store import scans
from pickgrid.store.db import read
from pickgrid.store.labels import LabelRow
from pickgrid.store.models import Label, Role, User

router = APIRouter(prefix="/api", tags=["labels"])


# The single-label routes (one click each: the hot path) are async: on PostgreSQL the click's one
# statement runs on the event loop itself (store/loop_db.py), with no hand-over to a worker thread
# (two thread hand-overs cost more CPU than the statement). Only when it changes nothing (a refusal,
# or a case it cannot check) does the general path run, in a worker thread, to say why; with SQLite
# every click goes to a worker thread, as a sync route would. The thread writes on a plain
# connection rather than in a request session (see deps.require_detached): the statements are Core
# ones, and a session's transaction bookkeeping cost more than their commit.


@router.post("/scans/{scan_id}/labels", status_code=201, response_model=schemas.LabelOut)
async def create_label(
    request: Request, state: StateDep, user: LabellerClick, scan_id: IdPath, body: schemas.LabelIn
) -> Response:
    item = body.model_dump()
    if state.loop_db is not None:
        made = await label_service.create_one_on_loop(state, state.loop_db, user, scan_id, item)
        if made is not None:
            return json_response(label_out(made), 201)
        user = await recheck(request, user, Role.labeller)  # the token may be revoked
    label = await anyio.to_thread.run_sync(_create_one, state, user, scan_id, item)
    return json_response(label_out(label), 201)


def _create_one(
    state: AppState, user: User, scan_id: int, item: dict[str, Any]
) -> Label | LabelRow:
    with state.engine.connect() as connection:
        return label_service.create_one(
            state, connection, user, scan_id, item, one_trip=state.loop_db is None
        )


@router.post("/scans/{scan_id}/labels/bulk", status_code=201, response_model=list[schemas.LabelOut])
def create_labels(
    state: StateDep, session: SessionDep, user: Labeller, scan_id: IdPath, body: schemas.LabelsIn
) -> Response:
    items = [item.model_dump() for item in body.labels]
    created = label_service.create(state, session, user, scan_id, items)
    return json_response([label_out(label) for label in created], 201)


@router.get("/scans/{scan_id}/labels", response_model=list[schemas.LabelOut])
async def list_labels(state: StateDep, _user: AnyRoleDetached, scan_id: IdPath) -> Response:
    """(On PostgreSQL one SELECT on the event loop's connections, no worker thread; on SQLite in a
    worker thread on the reader engine. A scan with labels exists, so only an empty answer checks
    the scan.)"""
    if state.loop_db is not None:
        body = labels_body(await state.loop_db.tuples(SCAN_LABELS, scan_id=scan_id))
        if body == b"[]":
            await scans.check_scan_exists_on_loop(state.loop_db, scan_id)
        return Response(body, media_type="application/json")

    def answer(connection: Connection) -> bytes:
        body = labels_json(connection, scan_id)
        if body == b"[]":
            scans.check_scan_exists(connection, scan_id)
        return body

    body = await anyio.to_thread.run_sync(read, state.reader, answer)
    return Response(body, media_type="application/json")


@router.patch("/labels/{label_id}", response_model=schemas.LabelOut)
async def patch_label(
    request: Request,
    state: StateDep,
    user: LabellerClick,
    label_id: IdPath,
    body: schemas.LabelPatch,
) -> Response:
    change = body.model_dump()
    if state.loop_db is not None:
        patched = await label_service.patch_one_on_loop(
            state, state.loop_db, user, label_id, change
        )
        if patched is not None:
            return json_response(label_out(patched))
        user = await recheck(request, user, Role.labeller)  # the token may be revoked
    label = await anyio.to_thread.run_sync(_patch_one, state, user, label_id, change)
    return json_response(label_out(label))


def _patch_one(state: AppState, user: User, label_id: int, change: dict[str, Any]) -> LabelRow:
    with state.engine.connect() as connection:
        return label_service.patch_one(
            state, connection, user, label_id, change, one_trip=state.loop_db is None
        )


@router.patch("/labels", response_model=list[schemas.LabelOut])
def patch_labels(
    state: StateDep, session: SessionDep, user: Labeller, body: schemas.LabelPatches
) -> list[schemas.LabelOut]:
    """Move, rotate, accept or reject a group of labels in one request (all or nothing)."""
    return [
        label_out(label)
        for label in label_service.patch(
            state, session, user, [item.model_dump() for item in body.labels]
        )
    ]


@router.post("/labels/status", response_model=list[schemas.LabelOut])
def set_status(
    state: StateDep, session: SessionDep, user: Labeller, body: schemas.BulkStatusIn
) -> list[schemas.LabelOut]:
    """Accept or reject labels by id."""
    changes = [{"id": label_id, "status": body.status} for label_id in body.ids]
    return [label_out(label) for label in label_service.patch(state, session, user, changes)]


@router.delete("/labels/{label_id}", status_code=204)
async def delete_label(
    request: Request, state: StateDep, user: LabellerClick, label_id: IdPath
) -> Response:
    if state.loop_db is not None:
        if await label_service.delete_one_on_loop(state, state.loop_db, user, label_id):
            return Response(status_code=204)
        user = await recheck(request, user, Role.labeller)  # the token may be revoked
    await anyio.to_thread.run_sync(_delete_one, state, user, label_id)
    return Response(status_code=204)


def _delete_one(state: AppState, user: User, label_id: int) -> None:
    with state.engine.connect() as connection:
        label_service.delete_one(state, connection, user, label_id, one_trip=state.loop_db is None)


@router.post("/labels/delete", response_model=schemas.Deleted)
def delete_labels(
    state: StateDep, session: SessionDep, user: Labeller, body: schemas.LabelIds
) -> schemas.Deleted:
    return schemas.Deleted(
        deleted=label_service.delete(state, session, user, list(dict.fromkeys(body.ids)))
    )


@router.post("/scans/{scan_id}/submit", status_code=201, response_model=schemas.SubmitOut)
def submit_scan(
    state: StateDep, session: SessionDep, user: Labeller, scan_id: IdPath
) -> schemas.SubmitOut:
    """Send the scan's accepted labels to the robot queue as one job (409: none, or already sent)."""
    return schemas.SubmitOut(job_id=job_service.submit(state, session, user, scan_id))
