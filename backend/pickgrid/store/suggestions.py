"""Suggestions offered on a scan before any click: the repeat row and posted model predictions.

A scan has at most one row per source. "repeat" is written at upload (pending when the product has
accepted labels on earlier scans, else none with a reason) and completed by the background
computation; "model:<version>" rows are written whole by `replace_predictions`.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from pickgrid.store.errors import NotFound
from pickgrid.store.models import (
    Label,
    LabelStatus,
    Product,
    Scan,
    ScanStatus,
    ScanSuggestions,
    SuggestionStatus,
    utcnow,
)

REPEAT = "repeat"
EARLIER_SCANS = 3  # earlier labelled scans a product's look is learned from
MAX_ATTEMPTS = 3  # computations of one scan's repeat suggestions before it is given up
NO_PRODUCT = "the scan names no product"
NO_EARLIER = "has no accepted labels on earlier scans"  # the end of the reason, after the product
GAVE_UP = "the suggestions could not be computed ({attempts} attempts)"


@dataclass
class Offered:
    """What GET /api/scans/{id}/suggestions answers: status, reason and suggestions with sources."""

    status: str
    reason: str | None
    suggestions: list[dict[str, Any]]


def model_source(version: str) -> str:
    return f"model:{version}"


def _row(session: Session, scan_id: int, source: str) -> ScanSuggestions | None:
    return session.scalar(
        select(ScanSuggestions).where(
            ScanSuggestions.scan_id == scan_id, ScanSuggestions.source == source
        )
    )


def earlier_picks(
    session: Session, scan: Scan, limit: int = EARLIER_SCANS
) -> list[tuple[Scan, list[Label]]]:
    """The latest `limit` scans of `scan`'s product uploaded before it with accepted pick labels,
    newest first, each with those labels."""
    if scan.product_id is None:
        return []
    ids = list(
        session.scalars(
            select(Scan.id)
            .join(Label, Label.scan_id == Scan.id)
            .where(
                Scan.product_id == scan.product_id,
                Scan.id != scan.id,
                Scan.created_at <= scan.created_at,
                Label.kind == "pick",
                Label.status == LabelStatus.accepted.value,
            )
            .group_by(Scan.id)
            .order_by(func.max(Scan.created_at).desc(), Scan.id.desc())
            .limit(limit)
        )
    )
    out = []
    for scan_id in ids:
        labels = session.scalars(
            select(Label)
            .where(
                Label.scan_id == scan_id,
                Label.kind == "pick",
                Label.status == LabelStatus.accepted.value,
            )
            .order_by(Label.id)
        )
        out.append((session.get_one(Scan, scan_id), list(labels)))
    return out


def prepare_repeat(session: Session, scan: Scan) -> bool:
    """Write the scan's repeat row at upload (same transaction): pending, and True (compute it),
    when its product has accepted labels on earlier scans; else none with the reason, and False.
    A scan without a product gets no row."""
    if scan.product_id is None:
        return False
    pending = bool(earlier_picks(session, scan, limit=1))
    product = session.get_one(Product, scan.product_id)
    session.add(
        ScanSuggestions(
            scan_id=scan.id,
            source=REPEAT,
            status=(SuggestionStatus.pending if pending else SuggestionStatus.none).value,
            reason=None if pending else f"product {product.name!r} {NO_EARLIER}",
            suggestions=[],
        )
    )
    session.flush()
    return pending


def wake_waiting(session: Session, scan: Scan) -> list[int]:
    """Later unsubmitted scans of `scan`'s product that got none for want of earlier labels, set
    pending again now that `scan`'s labels exist (a batch uploaded before anyone labelled); ids."""
    if scan.product_id is None:
        return []
    rows = session.scalars(
        select(ScanSuggestions)
        .join(Scan, Scan.id == ScanSuggestions.scan_id)
        .where(
            Scan.product_id == scan.product_id,
            Scan.id != scan.id,
            Scan.created_at >= scan.created_at,
            Scan.status == ScanStatus.new.value,
            ScanSuggestions.source == REPEAT,
            ScanSuggestions.status == SuggestionStatus.none.value,
            ScanSuggestions.reason.like(f"%{NO_EARLIER}"),
        )
    ).all()
    for row in rows:
        row.status, row.reason, row.attempts = SuggestionStatus.pending.value, None, 0
        row.updated_at = utcnow()
    session.flush()
    return [row.scan_id for row in rows]


def start_attempt(session: Session, scan_id: int) -> bool:
    """Count one computation of the scan's repeat row; False (and the row set to none) once
    MAX_ATTEMPTS were spent, or when the row is no longer pending."""
    row = _row(session, scan_id, REPEAT)
    if row is None or row.status != SuggestionStatus.pending.value:
        return False
    if row.attempts >= MAX_ATTEMPTS:
        finish_repeat(
            session, scan_id, SuggestionStatus.none.value, GAVE_UP.format(attempts=row.attempts), []
        )
        return False
    row.attempts += 1
    row.updated_at = utcnow()
    return True


def finish_repeat(
    session: Session, scan_id: int, status: str, reason: str | None, items: list[dict[str, Any]]
) -> None:
    """Store the outcome (ready or none) of the scan's repeat computation."""
    row = _row(session, scan_id, REPEAT)
    if row is None:
        row = ScanSuggestions(scan_id=scan_id, source=REPEAT, attempts=1)
        session.add(row)
    row.status = status
    row.reason = reason
    row.suggestions = items
    row.updated_at = utcnow()
    session.flush()


def stale_pending(
    session: Session, older_than: timedelta, now: datetime | None = None
) -> list[int]:
    """Scan ids whose repeat row has been pending longer than `older_than` (a computation lost to
    a crash or a restart); each is claimed by moving its updated_at to now, so that two servers
    sharing the database do not both take it up."""
    now = now or utcnow()
    cutoff = now - older_than
    candidates = session.scalars(
        select(ScanSuggestions.id).where(
            ScanSuggestions.source == REPEAT,
            ScanSuggestions.status == SuggestionStatus.pending.value,
            ScanSuggestions.updated_at < cutoff,
        )
    ).all()
    claimed = []
    for row_id in candidates:
        scan_id = session.scalar(
            update(ScanSuggestions)
            .where(ScanSuggestions.id == row_id, ScanSuggestions.updated_at < cutoff)
            .values(updated_at=now)
            .returning(ScanSuggestions.scan_id)
        )
        if scan_id is not None:
            claimed.append(int(scan_id))
    return claimed


def replace_predictions(
    session: Session, scan: Scan, version: str, items: list[dict[str, Any]]
) -> int:
    """Store a model's predictions for a scan (replacing that version's earlier ones); their count."""
    source = model_source(version)
    row = _row(session, scan.id, source)
    if row is None:
        row = ScanSuggestions(scan_id=scan.id, source=source)
        session.add(row)
    row.status = SuggestionStatus.ready.value
    row.reason = None
    row.suggestions = items
    row.updated_at = utcnow()
    session.flush()
    return len(items)


def offered(session: Session, scan_id: int) -> Offered:
    """Every source's suggestions of a scan, repeat first, each marked with its source.

    Status: pending while the repeat computation runs (whatever is there already is listed), ready
    when there is something to offer, none with the reason otherwise.
    """
    scan = session.get(Scan, scan_id)
    if scan is None:
        raise NotFound(f"scan {scan_id} does not exist")
    rows = list(
        session.scalars(
            select(ScanSuggestions)
            .where(ScanSuggestions.scan_id == scan_id)
            .order_by(ScanSuggestions.source != REPEAT, ScanSuggestions.id)
        )
    )
    items = [
        {**item, "source": row.source}
        for row in rows
        if row.status == SuggestionStatus.ready.value
        for item in row.suggestions
    ]
    repeat = next((row for row in rows if row.source == REPEAT), None)
    if repeat is not None and repeat.status == SuggestionStatus.pending.value:
        return Offered(SuggestionStatus.pending.value, None, items)
    if items:
        return Offered(SuggestionStatus.ready.value, None, items)
    if repeat is not None:
        return Offered(SuggestionStatus.none.value, repeat.reason or "nothing to offer", [])
    reason = NO_PRODUCT if scan.product_id is None else "nothing to offer"
    return Offered(SuggestionStatus.none.value, reason, [])
