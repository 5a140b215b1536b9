"""Labels: create, patch and delete (one scan or many), each change followed by `labels.changed`."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Connection
from sqlalchemy.orm import Session

from pickgrid.api.deps import AppState
from pickgrid.services import notify
from pickgrid.store import labels, labels_one_trip, scans
from pickgrid.store.direct import integrity_errors
from pickgrid.store.labels import LabelRow
from pickgrid.store.loop_db import LoopDatabase
from pickgrid.store.models import Label, User, utcnow


def _changed(state: AppState, user: User, action: str, rows: list[LabelRow]) -> None:
    """One `labels.changed` per scan the rows belong to."""
    for scan_id in dict.fromkeys(label.scan_id for label in rows):
        ids = [label.id for label in rows if label.scan_id == scan_id]
        notify.labels_changed(state.hub, scan_id, action, ids, user.name)


def create(
    state: AppState,
    session: Session | Connection,
    user: User,
    scan_id: int,
    items: list[dict[str, Any]],
) -> list[Label | LabelRow]:
    """Labels for `items` in order; an item whose client_key the scan has gets that label again."""
    scan = labels.scan_for_labels(session, scan_id)
    scans.check_may_edit(scan, user)
    result, created = labels.create_labels(session, scan, items, user.id)
    session.commit()
    if created:
        ids = [label.id for label in created]
        notify.labels_changed(state.hub, scan_id, "created", ids, user.name)
    return result


def patch(
    state: AppState, session: Session | Connection, user: User, changes: list[dict[str, Any]]
) -> list[LabelRow]:
    """Apply `changes` ({"id", and any of u, v, yaw, status}) all or nothing."""
    rows = labels.rows_for_edit(session, [change["id"] for change in changes])
    for change in changes:
        scans.check_may_edit(labels.edit_row(rows, change["id"])[1], user)
    patched = labels.patch_labels(session, rows, changes, user.id)
    session.commit()
    _changed(state, user, "updated", patched)
    return patched


def delete(state: AppState, session: Session | Connection, user: User, ids: list[int]) -> int:
    rows = labels.rows_for_edit(session, ids)
    for label_id in ids:
        scans.check_may_edit(labels.edit_row(rows, label_id)[1], user)
    deleted = labels.delete_labels(session, rows, ids, user.id)
    session.commit()
    _changed(state, user, "deleted", deleted)
    return len(deleted)


# One label, as a click changes it: on PostgreSQL first in one statement (store.labels_one_trip),
# on the event loop (`*_on_loop`: the routes' way) or on the route's connection; when that changes
# nothing (a check failed, a client key is known) the general path above runs (`one_trip=False`
# after a try on the loop), and it says why or, if the scan changed in between, makes the change.


def _clicked(state: AppState, user: User, action: str, label: LabelRow) -> None:
    notify.labels_changed(state.hub, label.scan_id, action, [label.id], user.name)


def create_one(
    state: AppState,
    connection: Connection,
    user: User,
    scan_id: int,
    item: dict[str, Any],
    one_trip: bool = True,
) -> Label | LabelRow:
    if one_trip and labels_one_trip.applies(connection):
        click = labels_one_trip.create_click(scan_id, item, user, utcnow())
        try:
            made = labels_one_trip.run(connection, click)
        except integrity_errors(connection):  # its client key, made at this moment by another
            made = None
        if made is not None:
            _clicked(state, user, "created", made)
            return made
    (label,) = create(state, connection, user, scan_id, [item])
    return label


def patch_one(
    state: AppState,
    connection: Connection,
    user: User,
    label_id: int,
    change: dict[str, Any],
    one_trip: bool = True,
) -> LabelRow:
    if one_trip and labels_one_trip.applies(connection):
        click = labels_one_trip.patch_click(label_id, change, user, utcnow())
        patched = labels_one_trip.run(connection, click)
        if patched is not None:
            _clicked(state, user, "updated", patched)
            return patched
    (label,) = patch(state, connection, user, [{"id": label_id, **change}])
    return label


def delete_one(
    state: AppState, connection: Connection, user: User, label_id: int, one_trip: bool = True
) -> None:
    if one_trip and labels_one_trip.applies(connection):
        click = labels_one_trip.delete_click(label_id, user, utcnow())
        deleted = labels_one_trip.run(connection, click)
        if deleted is not None:
            _clicked(state, user, "deleted", deleted)
            return
    delete(state, connection, user, [label_id])


async def create_one_on_loop(
    state: AppState, database: LoopDatabase, user: User, scan_id: int, item: dict[str, Any]
) -> LabelRow | None:
    """`create_one`'s one statement, on the event loop; None: it made nothing, run `create_one`
    with `one_trip=False` (in a worker thread) to learn why."""
    click = labels_one_trip.create_click(scan_id, item, user, utcnow())
    try:
        made = await labels_one_trip.run_on_loop(database, click)
    except database.integrity_error:  # its client key, made at this moment by another
        return None
    if made is not None:
        _clicked(state, user, "created", made)
    return made


async def patch_one_on_loop(
    state: AppState, database: LoopDatabase, user: User, label_id: int, change: dict[str, Any]
) -> LabelRow | None:
    """`patch_one`'s one statement, on the event loop; None: see `create_one_on_loop`."""
    click = labels_one_trip.patch_click(label_id, change, user, utcnow())
    patched = await labels_one_trip.run_on_loop(database, click)
    if patched is not None:
        _clicked(state, user, "updated", patched)
    return patched


async def delete_one_on_loop(
    state: AppState, database: LoopDatabase, user: User, label_id: int
) -> bool:
    """`delete_one`'s one statement, on the event loop; False: see `create_one_on_loop`."""
    click = labels_one_trip.delete_click(label_id, user, utcnow())
    deleted = await labels_one_trip.run_on_loop(database, click)
    if deleted is not None:
        _clicked(state, user, "deleted", deleted)
    return deleted is not None
