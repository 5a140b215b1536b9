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


# One label, as a click changes it: on PostgreSQL first in one statement (store.labels_one_trip);
# when that changes nothing (a check failed, a client key is known) the general path above runs,
# and it says why or, if the scan changed in between, makes the change itself.


def create_one(
    state: AppState, connection: Connection, user: User, scan_id: int, item: dict[str, Any]
) -> Label | LabelRow:
    if labels_one_trip.applies(connection):
        try:
            made = labels_one_trip.create(
                connection, scan_id, item, user, utcnow(), state.hub.statement_channel
            )
        except integrity_errors(connection):  # its client key, made at this moment by another
            made = None
        if made is not None:
            if state.hub.statement_channel is None:  # else the statement sent it
                notify.labels_changed(state.hub, scan_id, "created", [made.id], user.name)
            return made
    (label,) = create(state, connection, user, scan_id, [item])
    return label


def patch_one(
    state: AppState, connection: Connection, user: User, label_id: int, change: dict[str, Any]
) -> LabelRow:
    if labels_one_trip.applies(connection):
        patched = labels_one_trip.patch(
            connection, label_id, change, user, utcnow(), state.hub.statement_channel
        )
        if patched is not None:
            if state.hub.statement_channel is None:  # else the statement sent it
                notify.labels_changed(state.hub, patched.scan_id, "updated", [label_id], user.name)
            return patched
    (label,) = patch(state, connection, user, [{"id": label_id, **change}])
    return label


def delete_one(state: AppState, connection: Connection, user: User, label_id: int) -> None:
    if labels_one_trip.applies(connection):
        deleted = labels_one_trip.delete(
            connection, label_id, user, utcnow(), state.hub.statement_channel
        )
        if deleted is not None:
            if state.hub.statement_channel is None:  # else the statement sent it
                notify.labels_changed(state.hub, deleted.scan_id, "deleted", [label_id], user.name)
            return
    delete(state, connection, user, [label_id])
