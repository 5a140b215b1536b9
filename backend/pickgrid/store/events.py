"""The annotation-event log: every label change, and when a scan was shown and left."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from pickgrid.store.models import Event

EVENT_TYPES = {
    "scan.shown",
    "scan.left",
    "tools",
    "label.created",
    "label.updated",
    "label.deleted",
    "scan.submitted",
    "grid.suggested",
}


def record(
    session: Session, type_: str, user_id: int | None, scan_id: int | None, **payload: Any
) -> Event:
    """Append one event; the caller's transaction commits it with the change it describes."""
    event = Event(type=type_, user_id=user_id, scan_id=scan_id, payload=payload)
    session.add(event)
    return event
