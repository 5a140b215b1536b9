"""Labels on scans: create, list, patch, delete, bulk changes, each recorded in the event log."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from types import SimpleNamespace
from typing import Any, cast

from sqlalchemy import Table, bindparam, insert, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from pickgrid.store import events
from pickgrid.store.errors import Conflict, Invalid, NotFound
from pickgrid.store.models import Label, LabelSource, LabelStatus, Scan, ScanStatus, utcnow

EDITABLE_FIELDS = ("u", "v", "yaw", "status")


def _check_editable(scan: Scan) -> None:
    if scan.status != ScanStatus.new.value:
        raise Conflict(f"scan {scan.id} was already submitted; its labels are frozen")


def _check_inside(scan: Scan, u: float, v: float) -> None:
    if not (-0.5 <= u <= scan.width - 0.5 and -0.5 <= v <= scan.height - 0.5):
        raise Invalid(f"label ({u:.1f}, {v:.1f}) lies outside the {scan.width}x{scan.height} image")


# The hot path's statements, built once (building one anew, SQLAlchemy derives its cache key again:
# more CPU than a small query costs to run).
_LABELS_WITH_SCANS = (
    select(Label, Scan)
    .join(Scan, Scan.id == Label.scan_id)
    .where(Label.id.in_(bindparam("ids", expanding=True)))
)


def get_label(session: Session, label_id: int) -> Label:
    label = session.get(Label, label_id)
    if label is None:
        raise NotFound(f"label {label_id} does not exist")
    return label


def load_with_scans(session: Session, label_ids: Sequence[int]) -> list[tuple[Label, Scan]]:
    """These labels and their scans, in one query. While the caller holds the list, `get_label`
    and `session.get(Scan)` find them in the session (whose identity map holds rows only weakly);
    a label change would otherwise read each label, then its scan."""
    if not label_ids:
        return []
    rows = session.execute(_LABELS_WITH_SCANS, {"ids": list(label_ids)}).all()
    return [(label, scan) for label, scan in rows]


def list_labels(session: Session, scan_id: int) -> list[Label]:
    return list(session.scalars(select(Label).where(Label.scan_id == scan_id).order_by(Label.id)))


def labels_by_key(session: Session, scan_id: int, keys: Sequence[str]) -> dict[str, Label]:
    """The scan's labels created with these client keys, by key."""
    if not keys:
        return {}
    rows = session.scalars(
        select(Label).where(Label.scan_id == scan_id, Label.client_key.in_(list(keys)))
    )
    return {label.client_key: label for label in rows if label.client_key is not None}


class LabelRow(SimpleNamespace):
    """A label's columns as `INSERT ... RETURNING` gave them: read like a `Label`, in no session."""


_LABELS = cast(Table, Label.__table__)
_INSERT_LABEL = insert(_LABELS).returning(*_LABELS.c, sort_by_parameter_order=True)


def create_labels(
    session: Session, scan: Scan, items: Sequence[dict[str, Any]], user_id: int | None
) -> tuple[list[Label | LabelRow], list[LabelRow]]:
    """Create labels from dicts with kind, u, v, yaw and optional status, source, grid_index,
    position, client_key; returns (every item's label in order, the ones made now).

    A manual label defaults to `accepted`, a grid label to `suggested`. An item whose `client_key`
    this scan already has gets that label back (a create sent again after its answer was lost).
    The new rows are one Core `INSERT ... RETURNING` (no ORM unit of work: this is the hot path).
    """
    _check_editable(scan)
    known: dict[str, Label | int] = dict(
        labels_by_key(session, scan.id, [i["client_key"] for i in items if i.get("client_key")])
    )
    order: list[Label | int] = []  # a known label, or the index of a new row
    values: list[dict[str, Any]] = []
    for item in items:
        key = item.get("client_key")
        if key and key in known:
            order.append(known[key])
            continue
        _check_inside(scan, item["u"], item["v"])
        source = item.get("source") or LabelSource.manual.value
        default_status = (
            LabelStatus.accepted if source == LabelSource.manual.value else LabelStatus.suggested
        )
        now = utcnow()
        values.append(
            {
                "scan_id": scan.id,
                "kind": item["kind"],
                "u": float(item["u"]),
                "v": float(item["v"]),
                "yaw": float(item.get("yaw") or 0.0),
                "status": item.get("status") or default_status.value,
                "source": source,
                "grid_index": item.get("grid_index"),
                "position": item.get("position"),
                "client_key": key,
                "created_by": user_id,
                "created_at": now,
                "updated_at": now,
            }
        )
        order.append(len(values) - 1)
        if key:
            known[key] = len(values) - 1  # the same key twice in one request: one label
    created: list[LabelRow] = []
    if values:
        try:
            rows = session.execute(_INSERT_LABEL, values if len(values) > 1 else values[0])
            created = [LabelRow(**row._mapping) for row in rows]
        except IntegrityError as exc:  # the same key sent twice at once: the first one made it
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
    session: Session, changes: Sequence[dict[str, Any]], user_id: int | None
) -> list[Label]:
    """Apply `{"id", "u"?, "v"?, "yaw"?, "status"?}` changes; all or nothing."""
    labels = []
    logged: list[tuple[int | None, dict[str, Any]]] = []
    for change in changes:
        label = get_label(session, change["id"])
        scan = session.get(Scan, label.scan_id)
        assert scan is not None
        _check_editable(scan)
        fields = {k: change[k] for k in EDITABLE_FIELDS if change.get(k) is not None}
        new_u, new_v = fields.get("u", label.u), fields.get("v", label.v)
        _check_inside(scan, new_u, new_v)
        if "u" in fields or "v" in fields:
            label.position = None  # moved: the server lifts it again from depth when submitted
        for key, value in fields.items():
            setattr(label, key, value)
        label.updated_at = utcnow()
        logged.append((label.scan_id, {"label_id": label.id, "fields": sorted(fields)}))
        labels.append(label)
    session.flush()
    events.append(session, "label.updated", user_id, logged)
    return labels


def delete_labels(session: Session, label_ids: Iterable[int], user_id: int | None) -> list[Label]:
    """Delete labels by id; all must exist and belong to unsubmitted scans."""
    labels = [get_label(session, label_id) for label_id in label_ids]
    for label in labels:
        scan = session.get(Scan, label.scan_id)
        assert scan is not None
        _check_editable(scan)
        session.delete(label)
    session.flush()
    events.append(
        session,
        "label.deleted",
        user_id,
        [(label.scan_id, {"label_id": label.id}) for label in labels],
    )
    return labels
