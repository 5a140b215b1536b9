"""Scans: creation with their images as blobs, listing, and the labeller queue under a lease."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime, timedelta
from types import SimpleNamespace
from typing import Any

from sqlalchemy import Connection, bindparam, case, null, select, update
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session, selectinload

from pickgrid.store.db import is_postgres
from pickgrid.store.direct import Direct
from pickgrid.store.errors import Invalid, LeaseLost, NotFound, StaleVersion
from pickgrid.store.loop_db import LoopDatabase
from pickgrid.store.models import Cell, Product, Role, Scan, ScanStatus, User, utcnow

# built once: the label routes look a scan up on every request (see store/labels)
_SCAN_BY_ID = select(Scan).where(Scan.id == bindparam("scan_id"))
_SCAN_EXISTS = select(Scan.id).where(Scan.id == bindparam("scan_id"))


def get_scan(session: Session, scan_id: int) -> Scan:
    if Session.identity_key(Scan, scan_id) in session.identity_map:
        scan = session.get(Scan, scan_id)
    else:  # (session.get builds its SELECT anew each time: about twice the CPU of this one)
        scan = session.scalar(_SCAN_BY_ID, {"scan_id": scan_id})
    if scan is None:
        raise NotFound(f"scan {scan_id} does not exist")
    return scan


def check_scan_exists(session: Session | Connection, scan_id: int) -> None:
    """NotFound unless the scan exists (one indexed lookup; no row is loaded)."""
    if session.scalar(_SCAN_EXISTS, {"scan_id": scan_id}) is None:
        raise NotFound(f"scan {scan_id} does not exist")


_SCAN_EXISTS_DIRECT = Direct(_SCAN_EXISTS, write=False)


async def check_scan_exists_on_loop(database: LoopDatabase, scan_id: int) -> None:
    """`check_scan_exists` on the event loop's connections (store/loop_db.py)."""
    if not await database.rows(_SCAN_EXISTS_DIRECT, scan_id=scan_id):
        raise NotFound(f"scan {scan_id} does not exist")


def cell_by_name(session: Session, name: str, create: bool = True) -> Cell:
    cell = session.scalar(select(Cell).where(Cell.name == name))
    if cell is None:
        if not create:
            raise NotFound(f"cell {name!r} does not exist")
        # two first uploads of a new cell may race: whichever inserts second keeps the first's row
        insert = pg_insert if is_postgres(session) else sqlite_insert
        session.execute(
            insert(Cell)
            .values(name=name, config={}, created_at=utcnow())
            .on_conflict_do_nothing(index_elements=["name"])
        )
        cell = session.scalars(select(Cell).where(Cell.name == name)).one()
    return cell


def create_scan(
    session: Session,
    *,
    width: int,
    height: int,
    camera: dict[str, Any],
    rgb_blob: str,
    depth_blob: str,
    kind: str = "pick",
    product_id: int | None = None,
    cell: str | None = None,
    created_by: int | None = None,
) -> Scan:
    """Insert a scan row whose blobs are already written (in the same transaction)."""
    if product_id is not None and session.get(Product, product_id) is None:
        raise Invalid(f"product {product_id} does not exist")
    cell_row = cell_by_name(session, cell) if cell else None
    scan = Scan(
        kind=kind,
        width=width,
        height=height,
        camera=camera,
        rgb_blob=rgb_blob,
        depth_blob=depth_blob,
        product_id=product_id,
        cell_id=cell_row.id if cell_row else None,
        created_by=created_by,
    )
    session.add(scan)
    session.flush()
    return scan


def list_scans(
    session: Session,
    *,
    status: str | None = None,
    cell: str | None = None,
    product_id: int | None = None,
    limit: int = 100,
    offset: int = 0,
) -> list[Scan]:
    query = (
        select(Scan)
        .options(selectinload(Scan.cell), selectinload(Scan.product))
        .order_by(Scan.created_at.desc(), Scan.id.desc())
    )
    if status:
        query = query.where(Scan.status == status)
    if cell:
        query = query.join(Cell, Scan.cell_id == Cell.id).where(Cell.name == cell)
    if product_id is not None:
        query = query.where(Scan.product_id == product_id)
    return list(session.scalars(query.limit(limit).offset(offset)))


def lease_next_scan(
    session: Session,
    user_id: int,
    lease_seconds: float,
    now: datetime | None = None,
    skip: Sequence[int] = (),
) -> Scan | None:
    """Lease the oldest unlabelled scan to `user_id` (its own lease first); None when there is none.

    `skip` lists scans the labeller passed over; one of them is leased only when nothing else waits.

    One UPDATE ... WHERE id = (SELECT ... FOR UPDATE SKIP LOCKED): atomic under SQLite's write lock,
    and on PostgreSQL a scan locked by a concurrent claimer is skipped, so two labellers never get one scan.
    """
    now = now or utcnow()
    order = [case((Scan.leased_to == user_id, 0), else_=1), Scan.created_at, Scan.id]
    if skip:
        order.insert(0, case((Scan.id.in_(list(skip)), 1), else_=0))
    available = (
        (Scan.leased_to.is_(None)) | (Scan.lease_expires_at < now) | (Scan.leased_to == user_id)
    )
    candidate = (
        select(Scan.id)
        .where(Scan.status == ScanStatus.new.value, Scan.kind == "pick", available)
        .order_by(*order)
        .limit(1)
        .with_for_update(skip_locked=True)
        .scalar_subquery()
    )
    # the leased row comes back whole with RETURNING (replacing any copy the session holds), so
    # no SELECT follows: on PostgreSQL every statement is a round trip
    return session.scalars(
        update(Scan)
        .where(Scan.id == candidate)
        .values(leased_to=user_id, lease_expires_at=now + timedelta(seconds=lease_seconds))
        .returning(Scan)
        .execution_options(synchronize_session=False, populate_existing=True)
    ).first()


def lease_scan(
    session: Session, scan_id: int, user_id: int, lease_seconds: float, now: datetime | None = None
) -> Scan:
    """Lease one given scan to `user_id` (reopening it by id); LeaseLost if another holds a live lease."""
    now = now or utcnow()
    scan = get_scan(session, scan_id)
    check_not_leased_by_other(scan, user_id, now)
    scan.leased_to = user_id
    scan.lease_expires_at = now + timedelta(seconds=lease_seconds)
    return scan


def bounded_lease(requested: float | None, default: float, maximum: float) -> float:
    """The lease length to grant (seconds): `requested` or `default`, at most `maximum`."""
    return min(requested or default, maximum)


def release_scan(session: Session, scan_id: int, user_id: int, force: bool = False) -> Scan:
    """Give up the caller's lease on a scan; with `force` (an admin) anybody's."""
    scan = get_scan(session, scan_id)
    if not force and scan.leased_to not in (None, user_id):
        raise LeaseLost(f"scan {scan_id} is leased to another labeller")
    scan.leased_to = None
    scan.lease_expires_at = None
    return scan


class ScanRow(SimpleNamespace):
    """The columns of a scan that a label change checks (id, status, width, height, leased_to,
    lease_expires_at), read with the labels in one Core query (see store/labels.rows_for_edit)."""


def scan_for_editing(session: Session, scan_id: int, user: User) -> Scan:
    """The scan, if `user` may change its labels or grid: a labeller not while another holds its lease."""
    scan = get_scan(session, scan_id)
    check_may_edit(scan, user)
    return scan


def check_may_edit(scan: Scan | ScanRow, user: User) -> None:
    """LeaseLost when `user` is a labeller and another labeller holds the scan's lease."""
    if user.role == Role.labeller.value:
        check_not_leased_by_other(scan, user.id)


def save_grid_state(
    session: Session, scan: Scan, state: dict[str, Any] | None, based_on: int | None
) -> None:
    """Write the grid being edited on `scan` (None clears it) and count up its version, provided
    the version is still `based_on` (None: whatever it is); else StaleVersion with the current one.
    One conditional UPDATE, so of two writes based on one version exactly one lands."""
    stmt = update(Scan).where(Scan.id == scan.id)
    if based_on is not None:
        stmt = stmt.where(Scan.grid_version == based_on)
    values = {
        "grid_state": null() if state is None else state,
        "grid_version": Scan.grid_version + 1,
    }
    landed = session.execute(stmt.values(values).execution_options(synchronize_session=False))
    session.refresh(scan)
    if landed.rowcount == 0:  # type: ignore[attr-defined]
        raise StaleVersion(
            f"the grid of scan {scan.id} was changed elsewhere (version {scan.grid_version}, "
            f"this write was based on {based_on})",
            {"grid_state": scan.grid_state, "grid_version": scan.grid_version},
        )


def check_not_leased_by_other(
    scan: Scan | ScanRow, user_id: int, now: datetime | None = None
) -> None:
    """Raise LeaseLost when another labeller holds a live lease on `scan`."""
    now = now or utcnow()
    if (
        scan.leased_to not in (None, user_id)
        and scan.lease_expires_at
        and scan.lease_expires_at > now
    ):
        raise LeaseLost(f"scan {scan.id} is being labelled by someone else")
