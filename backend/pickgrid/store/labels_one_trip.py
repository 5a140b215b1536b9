"""A change of one label in one round trip, on PostgreSQL: the click's fast path.

A labeller's click (create, move/rotate/accept, delete one label) is, on the general path of
`store.labels`, five round trips on PostgreSQL: BEGIN, read the scan (or the label and its scan),
write the label, append the event, COMMIT; each costs the API process a send, a receive and a
thread hand-over, and the database a statement. Here the same change is one statement, run as its
own transaction (`Direct.rows_alone`: autocommit, so no BEGIN and no COMMIT): data-modifying
`WITH` clauses write the label and append its event together, and the statement's `WHERE` holds
every check the general path makes in Python (the scan exists and is not submitted, no other
labeller holds a live lease, the label stays inside the image; for a create, no label has its
client key yet), and the request's token is still its user's, active and of the same role (so the
request gate may take the user from its cache, api/limits.py, instead of a lookup of its own).

When any check fails the statement changes nothing and returns no row, and the caller runs the
general path, which looks again and raises the precise error (or, if the scan changed in between,
makes the change after all). So the checks and the errors stay written once, in `store.labels` and
`store.scans`; this module only makes the common, valid click cheap. SQLite cannot put writes in a
`WITH`; its label changes take the general path, which costs it no network round trips anyway.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, cast

from sqlalchemy import JSON, Boolean, Connection, Float, Integer, String, Table, bindparam, text
from sqlalchemy.sql.selectable import TextualSelect

from pickgrid.store.direct import Direct
from pickgrid.store.labels import LabelRow, new_label_columns
from pickgrid.store.loop_db import LoopDatabase
from pickgrid.store.models import (
    Label,
    Role,
    ScanStatus,
    User,
    UTCDateTime,
)

_LABELS = cast(Table, Label.__table__)
_ALL = ", ".join(f"labels.{column.name}" for column in _LABELS.c)
_NEW = [column.name for column in _LABELS.c if column.name != "id"]
_NEW_VALUES = ", ".join(  # in _NEW's order; JSON parameters cast (psycopg sends them as text)
    "scans.id"
    if name == "scan_id"
    else f"CAST(:{name} AS json)"
    if isinstance(_LABELS.c[name].type, JSON)
    else f":{name}"
    for name in _NEW
)

# The scan checks of store.labels and store.scans, as SQL on the `scans` row (`:lease_free`: the
# user is not a labeller, whom only a lease binds), and the token's: the user row the request was
# let in as is still there, active, with the same token and role. So a click made with a token the
# API process took from its cache (api/limits.py: no lookup of its own) changes nothing once the
# token was revoked or replaced, in whichever process, from the moment that change committed.
_SCAN_EDITABLE = f"""
    scans.status = '{ScanStatus.new.value}'
    AND (:lease_free OR scans.leased_to IS NULL OR scans.leased_to = :user_id
         OR scans.lease_expires_at IS NULL OR scans.lease_expires_at <= :now)
    AND EXISTS (SELECT 1 FROM users
                WHERE users.id = :user_id AND users.token_hash = :token_hash
                  AND users.role = :role AND users.active)"""
_INSIDE = """
    {u} BETWEEN -0.5 AND scans.width - 0.5 AND {v} BETWEEN -0.5 AND scans.height - 0.5"""


def _typed(sql: str, **types: Any) -> TextualSelect:
    """`sql` with the types of its parameters (so that Direct converts them as the ORM would) and
    the labels table's columns as its result."""
    common = {
        "lease_free": Boolean(),
        "user_id": Integer(),
        "now": UTCDateTime(),
        "token_hash": String(),
        "role": String(),
    }
    params = [bindparam(name, type_=type_) for name, type_ in {**common, **types}.items()]
    return text(sql).bindparams(*params).columns(*_LABELS.c)


_CREATE = Direct(
    _typed(
        f"""
WITH made AS (
    INSERT INTO labels ({", ".join(_NEW)})
    SELECT {_NEW_VALUES}
    FROM scans
    WHERE scans.id = :scan_id AND {_SCAN_EDITABLE} AND {_INSIDE.format(u=":u", v=":v")}
      AND NOT EXISTS (SELECT 1 FROM labels
                      WHERE labels.scan_id = :scan_id AND labels.client_key = :client_key)
    RETURNING {_ALL}
), logged AS (
    INSERT INTO events (type, user_id, scan_id, payload, at)
    SELECT 'label.created', :user_id, made.scan_id,
           json_build_object('label_id', made.id, 'kind', made.kind, 'source', made.source,
                             'status', made.status),
           :now
    FROM made
)
SELECT * FROM made""",
        **{name: _LABELS.c[name].type for name in _NEW},
    ),
    write=True,
)


def _patch_sql(moved: bool) -> Direct:
    position = ", position = NULL" if moved else ""  # moved: lifted again from depth at submit
    return Direct(
        _typed(
            f"""
WITH changed AS (
    UPDATE labels
    SET u = COALESCE(:u, labels.u), v = COALESCE(:v, labels.v), yaw = COALESCE(:yaw, labels.yaw),
        status = COALESCE(:status, labels.status), updated_at = :now{position}
    FROM scans
    WHERE labels.id = :label_id AND scans.id = labels.scan_id AND {_SCAN_EDITABLE}
      AND {_INSIDE.format(u="COALESCE(:u, labels.u)", v="COALESCE(:v, labels.v)")}
    RETURNING {_ALL}
), logged AS (
    INSERT INTO events (type, user_id, scan_id, payload, at)
    SELECT 'label.updated', :user_id, changed.scan_id, CAST(:payload AS json), :now FROM changed
)
SELECT * FROM changed""",
            label_id=Integer(),
            u=Float(),
            v=Float(),
            yaw=Float(),
            status=String(),
            payload=JSON(),  # the events table's payload type
        ),
        write=True,
    )


_PATCH_MOVED = _patch_sql(moved=True)
_PATCH_UNMOVED = _patch_sql(moved=False)

_DELETE = Direct(
    _typed(
        f"""
WITH gone AS (
    DELETE FROM labels USING scans
    WHERE labels.id = :label_id AND scans.id = labels.scan_id AND {_SCAN_EDITABLE}
    RETURNING {_ALL}
), logged AS (
    INSERT INTO events (type, user_id, scan_id, payload, at)
    SELECT 'label.deleted', :user_id, gone.scan_id, json_build_object('label_id', gone.id), :now
    FROM gone
)
SELECT * FROM gone""",
        label_id=Integer(),
    ),
    write=True,
)


def applies(connection: Connection) -> bool:
    """Whether a change of one label may take this path here (PostgreSQL)."""
    return connection.dialect.name == "postgresql"


def _who(user: User, now: datetime) -> dict[str, Any]:
    return {
        "lease_free": user.role != Role.labeller.value,
        "user_id": user.id,
        "now": now,
        "token_hash": user.token_hash,
        "role": user.role,
    }


def _label(rows: list[dict[str, Any]]) -> LabelRow | None:
    return LabelRow(**rows[0]) if rows else None


# A click's statement and its parameters: run on an engine connection in a worker thread (`run`),
# or on the event loop (`run_on_loop`, store/loop_db.py: the label routes on PostgreSQL).
Click = tuple[Direct, dict[str, Any]]


def run(connection: Connection, click: Click) -> LabelRow | None:
    """The click's label, its statement run as a transaction of its own on `connection`; None
    when the statement changed nothing (the general path says why)."""
    statement, params = click
    return _label(statement.rows_alone(connection, **params))


async def run_on_loop(database: LoopDatabase, click: Click) -> LabelRow | None:
    """`run` on the event loop's own connections; a client key's race raises
    `database.integrity_error`."""
    statement, params = click
    return _label(await database.write_alone(statement, **params))


def create_click(scan_id: int, item: dict[str, Any], user: User, now: datetime) -> Click:
    """Making the label of `item` (as `store.labels.create_labels` takes it), with its event;
    changes nothing when a check fails or the scan has the item's client key already."""
    columns = new_label_columns(scan_id, item, user.id, now)
    return _CREATE, {**_who(user, now), **columns}


def patch_click(label_id: int, change: dict[str, Any], user: User, now: datetime) -> Click:
    """Applying `change` (any of u, v, yaw, status; None or absent = unchanged), with its event."""
    fields = {k: change[k] for k in ("u", "v", "yaw", "status") if change.get(k) is not None}
    statement = _PATCH_MOVED if "u" in fields or "v" in fields else _PATCH_UNMOVED
    return statement, {
        **_who(user, now),
        "label_id": label_id,
        "u": fields.get("u"),
        "v": fields.get("v"),
        "yaw": fields.get("yaw"),
        "status": fields.get("status"),
        "payload": {"label_id": label_id, "fields": sorted(fields)},
    }


def delete_click(label_id: int, user: User, now: datetime) -> Click:
    """Deleting the label, with its event."""
    return _DELETE, {**_who(user, now), "label_id": label_id}


def create(
    connection: Connection,
    scan_id: int,
    item: dict[str, Any],
    user: User,
    now: datetime,
) -> LabelRow | None:
    """The label made from `item`, with its event; None when the statement made none (a check
    failed, or the client key is known: the general path says which and answers)."""
    return run(connection, create_click(scan_id, item, user, now))


def patch(
    connection: Connection,
    label_id: int,
    change: dict[str, Any],
    user: User,
    now: datetime,
) -> LabelRow | None:
    """The label after `change`, with its event; None when the statement changed nothing."""
    return run(connection, patch_click(label_id, change, user, now))


def delete(connection: Connection, label_id: int, user: User, now: datetime) -> LabelRow | None:
    """The label deleted, its event appended; None when nothing was deleted."""
    return run(connection, delete_click(label_id, user, now))
