"""Labels on scans: create, list, patch, delete, bulk changes, each recorded in the event log."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime
from types import SimpleNamespace
from typing import Any, cast

from sqlalchemy import Connection, Table, bindparam, delete, insert, select, update
from sqlalchemy.orm import Session

from pickgrid.store import events
from pickgrid.store.direct import Direct, integrity_errors
from pickgrid.store.errors import Conflict, Invalid, NotFound
from pickgrid.store.models import Label, LabelSource, LabelStatus, Scan, ScanStatus, utcnow
from pickgrid.store.scans import ScanRow

EDITABLE_FIELDS = ("u", "v", "yaw", "status")


def _check_editable(scan: Scan | ScanRow) -> None:
    if scan.status != ScanStatus.new.value:
        raise Conflict(f"scan {scan.id} was already submitted; its labels are frozen")


def _check_inside(scan: Scan | ScanRow, u: float, v: float) -> None:
    if not (-0.5 <= u <= scan.width - 0.5 and -0.5 <= v <= scan.height - 0.5):
        raise Invalid(f"label ({u:.1f}, {v:.1f}) lies outside the {scan.width}x{scan.height} image")


class LabelRow(SimpleNamespace):
    """A label's columns as a Core query or `INSERT ... RETURNING` gave them: read like a `Label`,
    in no session (the label routes skip the ORM's loading and unit of work: their hot path)."""


# The hot path's statements, built once (building one anew, SQLAlchemy derives its cache key again:
# more CPU than a small query costs to run). A change of one label - what a labeller's click sends -
# runs `Direct` statements on the driver's cursor (store/direct.py: SQLAlchemy's execution costs
# several times the query itself); bulk changes run the same statements through SQLAlchemy.
_LABELS = cast(Table, Label.__table__)
_SCANS = cast(Table, Scan.__table__)
_INSERT_LABEL = insert(_LABELS).returning(*_LABELS.c, sort_by_parameter_order=True)
_NEW_LABEL_COLUMNS = [column.name for column in _LABELS.c if column.name != "id"]
_INSERT_ONE_LABEL = Direct(
    insert(_LABELS)
    .values({name: bindparam(name, type_=_LABELS.c[name].type) for name in _NEW_LABEL_COLUMNS})
    .returning(*_LABELS.c),
    write=True,
)
_LABEL_BY_KEY = Direct(
    select(*_LABELS.c).where(
        _LABELS.c.scan_id == bindparam("scan_id"), _LABELS.c.client_key == bindparam("client_key")
    ),
    write=False,
)
_SCAN_CHECKED = ("status", "width", "height", "leased_to", "lease_expires_at")
_EDIT_COLUMNS = (*_LABELS.c, *(_SCANS.c[name].label(f"scan_{name}") for name in _SCAN_CHECKED))
_ROWS_FOR_EDIT = (
    select(*_EDIT_COLUMNS)
    .join(_SCANS, _SCANS.c.id == _LABELS.c.scan_id)
    .where(_LABELS.c.id.in_(bindparam("ids", expanding=True)))
)
_ROW_FOR_EDIT = Direct(
    select(*_EDIT_COLUMNS)
    .join(_SCANS, _SCANS.c.id == _LABELS.c.scan_id)
    .where(_LABELS.c.id == bindparam("label_id")),
    write=False,
)
_SCAN_FOR_EDIT = Direct(
    select(_SCANS.c.id, *(_SCANS.c[name] for name in _SCAN_CHECKED)).where(
        _SCANS.c.id == bindparam("scan_id")
    ),
    write=False,
)
_UPDATE_LABEL = (
    update(_LABELS)
    .where(_LABELS.c.id == bindparam("label_id"))
    .values(
        u=bindparam("new_u"),
        v=bindparam("new_v"),
        yaw=bindparam("new_yaw"),
        status=bindparam("new_status"),
        updated_at=bindparam("new_updated_at", type_=_LABELS.c.updated_at.type),
    )
)
_UPDATE_MOVED_LABEL = Direct(
    _UPDATE_LABEL.values(position=bindparam("new_position", type_=_LABELS.c.position.type)),
    write=True,
)
_UPDATE_UNMOVED_LABEL = Direct(_UPDATE_LABEL, write=True)
_DELETE_LABELS = delete(_LABELS).where(_LABELS.c.id.in_(bindparam("ids", expanding=True)))
_DELETE_ONE_LABEL = Direct(delete(_LABELS).where(_LABELS.c.id == bindparam("label_id")), write=True)


def rows_for_edit(
    session: Session | Connection, label_ids: Iterable[int]
) -> dict[int, tuple[LabelRow, ScanRow]]:
    """These labels with the columns of their scans a change checks, by label id, in one query
    (a label missing here does not exist)."""
    ids = list(dict.fromkeys(label_ids))
    if not ids:
        return {}
    found: dict[int, tuple[LabelRow, ScanRow]] = {}
    scans: dict[int, ScanRow] = {}
    if len(ids) == 1:
        rows: Iterable[Mapping[Any, Any]] = _ROW_FOR_EDIT.rows(session, label_id=ids[0])
    else:
        rows = session.execute(_ROWS_FOR_EDIT, {"ids": ids}).mappings()
    for row in rows:
        label = LabelRow(**{column.name: row[column.name] for column in _LABELS.c})
        scan = scans.get(label.scan_id)
        if scan is None:
            checked = {name: row[f"scan_{name}"] for name in _SCAN_CHECKED}
            scan = scans[label.scan_id] = ScanRow(id=label.scan_id, **checked)
        found[label.id] = (label, scan)
    return found


def scan_for_labels(session: Session | Connection, scan_id: int) -> ScanRow:
    """The columns of the scan that a label change checks; NotFound when it does not exist."""
    rows = _SCAN_FOR_EDIT.rows(session, scan_id=scan_id)
    if not rows:
        raise NotFound(f"scan {scan_id} does not exist")
    return ScanRow(**rows[0])


def edit_row(rows: dict[int, tuple[LabelRow, ScanRow]], label_id: int) -> tuple[LabelRow, ScanRow]:
    """The label `label_id` of `rows_for_edit`'s answer and its scan; NotFound when it has none."""
    if label_id not in rows:
        raise NotFound(f"label {label_id} does not exist")
    return rows[label_id]


def list_labels(session: Session, scan_id: int) -> list[Label]:
    return list(session.scalars(select(Label).where(Label.scan_id == scan_id).order_by(Label.id)))


def labels_by_key(
    session: Session | Connection, scan_id: int, keys: Sequence[str]
) -> dict[str, LabelRow]:
    """The scan's labels created with these client keys, by key (the UI sends one with every
    create, so a single key is looked up on the driver's cursor)."""
    if not keys:
        return {}
    if len(keys) == 1:
        found = _LABEL_BY_KEY.rows(session, scan_id=scan_id, client_key=keys[0])
        return {row["client_key"]: LabelRow(**row) for row in found}
    rows = session.execute(
        select(*_LABELS.c).where(_LABELS.c.scan_id == scan_id, _LABELS.c.client_key.in_(keys))
    ).mappings()
    return {row["client_key"]: LabelRow(**row) for row in rows}


def new_label_columns(
    scan_id: int, item: dict[str, Any], user_id: int | None, now: datetime
) -> dict[str, Any]:
    """The columns of a new label (all but its id) from a create's item (kind, u, v, yaw and
    optional status, source, grid_index, position, client_key): a manual label defaults to
    `accepted`, a grid label to `suggested`."""
    source = item.get("source") or LabelSource.manual.value
    default_status = (
        LabelStatus.accepted if source == LabelSource.manual.value else LabelStatus.suggested
    )
    return {
        "scan_id": scan_id,
        "kind": item["kind"],
        "u": float(item["u"]),
        "v": float(item["v"]),
        "yaw": float(item.get("yaw") or 0.0),
        "status": item.get("status") or default_status.value,
        "source": source,
        "grid_index": item.get("grid_index"),
        "position": item.get("position"),
        "client_key": item.get("client_key"),
        "created_by": user_id,
        "created_at": now,
        "updated_at": now,
    }


def create_labels(
    session: Session | Connection,
    scan: Scan | ScanRow,
    items: Sequence[dict[str, Any]],
    user_id: int | None,
) -> tuple[list[Label | LabelRow], list[LabelRow]]:
    """Create labels from dicts with kind, u, v, yaw and optional status, source, grid_index,
    position, client_key; returns (every item's label in order, the ones made now).

    A manual label defaults to `accepted`, a grid label to `suggested`. An item whose `client_key`
    this scan already has gets that label back (a create sent again after its answer was lost).
    The new rows are one Core `INSERT ... RETURNING` (no ORM unit of work: this is the hot path).
    """
    _check_editable(scan)
    known: dict[str, Label | LabelRow | int] = dict(
        labels_by_key(session, scan.id, [i["client_key"] for i in items if i.get("client_key")])
    )
    order: list[Label | LabelRow | int] = []  # a known label, or the index of a new row
    values: list[dict[str, Any]] = []
    for item in items:
        key = item.get("client_key")
        if key and key in known:
            order.append(known[key])
            continue
        _check_inside(scan, item["u"], item["v"])
        values.append(new_label_columns(scan.id, item, user_id, utcnow()))
        order.append(len(values) - 1)
        if key:
            known[key] = len(values) - 1  # the same key twice in one request: one label
    created: list[LabelRow] = []
    if values:
        try:
            if len(values) == 1:
                created = [LabelRow(**row) for row in _INSERT_ONE_LABEL.rows(session, **values[0])]
            else:
                created = [
                    LabelRow(**row._mapping) for row in session.execute(_INSERT_LABEL, values)
                ]
        except integrity_errors(
            session
        ) as exc:  # the same key sent twice at once: the first made it
            raise Conflict(
                f"a label of scan {scan.id} with this client key is being created"
            ) from exc
    result = [created[entry] if isinstance(entry, int) else entry for entry in order]
    events.append(
        session,
        "label.created",
        user_id,
        [
            (
                scan.id,
                {
                    "label_id": label.id,
                    "kind": label.kind,
                    "source": label.source,
                    "status": label.status,
                },
            )
            for label in created
        ],
    )
    return result, created


def patch_labels(
    session: Session | Connection,
    rows: dict[int, tuple[LabelRow, ScanRow]],
    changes: Sequence[dict[str, Any]],
    user_id: int | None,
) -> list[LabelRow]:
    """Apply `{"id", "u"?, "v"?, "yaw"?, "status"?}` changes to labels of `rows` (rows_for_edit's
    answer, updated in place); all or nothing. An UPDATE per label, sent in one executemany per
    kind (moved or not) when there are several."""
    labels = []
    logged: list[tuple[int | None, dict[str, Any]]] = []
    moved: set[int] = set()
    for change in changes:
        label, scan = edit_row(rows, change["id"])
        _check_editable(scan)
        fields = {k: change[k] for k in EDITABLE_FIELDS if change.get(k) is not None}
        new_u, new_v = fields.get("u", label.u), fields.get("v", label.v)
        _check_inside(scan, new_u, new_v)
        if "u" in fields or "v" in fields:
            label.position = None  # moved: the server lifts it again from depth when submitted
            moved.add(label.id)
        for key, value in fields.items():
            setattr(label, key, value)
        label.updated_at = utcnow()
        logged.append((label.scan_id, {"label_id": label.id, "fields": sorted(fields)}))
        labels.append(label)
    values = {
        label.id: {
            "label_id": label.id,
            "new_u": label.u,
            "new_v": label.v,
            "new_yaw": label.yaw,
            "new_status": label.status,
            "new_updated_at": label.updated_at,
        }
        for label in labels
    }
    moved_rows = [
        {**values[label_id], "new_position": None} for label_id in values if label_id in moved
    ]
    unmoved_rows = [row for label_id, row in values.items() if label_id not in moved]
    written = 0
    for statement, rows_of in (
        (_UPDATE_MOVED_LABEL, moved_rows),
        (_UPDATE_UNMOVED_LABEL, unmoved_rows),
    ):
        if len(rows_of) == 1:
            written += statement.run(session, **rows_of[0])
        elif rows_of:  # a group change (accept all): one executemany, not a round trip per label
            written += statement.run_many(session, rows_of)
    if written != len(values):  # one was deleted since it was read
        ids = ", ".join(str(label_id) for label_id in values)
        raise NotFound(f"a label of {ids} was deleted while this change was made")
    events.append(session, "label.updated", user_id, logged)
    return labels


def delete_labels(
    session: Session | Connection,
    rows: dict[int, tuple[LabelRow, ScanRow]],
    label_ids: Iterable[int],
    user_id: int | None,
) -> list[LabelRow]:
    """Delete labels of `rows` (rows_for_edit's answer) by id; all must belong to unsubmitted scans."""
    labels = []
    for label_id in label_ids:
        label, scan = edit_row(rows, label_id)
        _check_editable(scan)
        labels.append(label)
    ids = list({label.id for label in labels})
    if len(ids) == 1:
        _DELETE_ONE_LABEL.run(session, label_id=ids[0])
    elif ids:
        session.execute(_DELETE_LABELS, {"ids": ids})
    events.append(
        session,
        "label.deleted",
        user_id,
        [(label.scan_id, {"label_id": label.id}) for label in labels],
    )
    return labels
