"""The annotation-event log: every label change, and when a scan was shown and left."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from pickgrid.store.models import Event, User

EVENT_TYPES = {
    "scan.shown",
    "scan.left",
    "tools",
    "label.created",
    "label.updated",
    "label.deleted",
    "scan.submitted",
    "scan.reopened",
    "grid.suggested",
}


def record(
    session: Session, type_: str, user_id: int | None, scan_id: int | None, **payload: Any
) -> Event:
    """Append one event; the caller's transaction commits it with the change it describes."""
    event = Event(type=type_, user_id=user_id, scan_id=scan_id, payload=payload)
    session.add(event)
    return event


def last_of(session: Session, type_: str, scan_id: int) -> tuple[Event, str | None] | None:
    """The newest event of `type_` on the scan and the name of who caused it; None when none."""
    row = session.execute(
        select(Event, User.name)
        .outerjoin(User, User.id == Event.user_id)
        .where(Event.scan_id == scan_id, Event.type == type_)
        .order_by(Event.at.desc(), Event.id.desc())
        .limit(1)
    ).first()
    return None if row is None else (row[0], row[1])
