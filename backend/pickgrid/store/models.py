"""SQLAlchemy 2 tables. Request/response schemas live apart, in api/schemas.py.

Times are stored as naive UTC and read back as aware UTC (`UTCDateTime`), the same on SQLite and PostgreSQL.
"""

from __future__ import annotations

import enum
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator):
    """Aware UTC datetimes stored as naive UTC, so SQLite and PostgreSQL compare them alike."""

    impl = DateTime
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime given to a UTC column")
        return value.astimezone(UTC).replace(tzinfo=None)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        return None if value is None else value.replace(tzinfo=UTC)


class Base(DeclarativeBase):
    type_annotation_map = {datetime: UTCDateTime, dict[str, Any]: JSON, list[Any]: JSON}


class Role(enum.StrEnum):
    admin = "admin"
    labeller = "labeller"
    robot = "robot"
    model = "model"  # an external model: may post predictions and nothing else


class ScanStatus(enum.StrEnum):
    new = "new"
    submitted = "submitted"
    done = "done"


class LabelStatus(enum.StrEnum):
    suggested = "suggested"
    accepted = "accepted"
    rejected = "rejected"


class LabelSource(enum.StrEnum):
    manual = "manual"
    grid = "grid"


class JobStatus(enum.StrEnum):
    queued = "queued"
    running = "running"
    done = "done"
    failed = "failed"


class SuggestionStatus(enum.StrEnum):
    pending = "pending"
    ready = "ready"
    none = "none"


class ModelStatus(enum.StrEnum):
    none = "none"
    building = "building"
    ready = "ready"
    failed = "failed"


class User(Base):
    """A person or robot with a bearer token (only its SHA-256 is stored)."""

    __tablename__ = "users"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(120), unique=True)
    role: Mapped[str] = mapped_column(String(16))
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    # the cell/worker name a robot token acts as (None: the name in each request, see store/jobs)
    worker: Mapped[str | None] = mapped_column(String(120), unique=True, nullable=True)
    # why this worker may claim nothing until an operator clears it (a product held after an arm error)
    halted: Mapped[str | None] = mapped_column(Text, nullable=True)
    keymap: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Blob(Base):
    """Metadata of a content-addressed file under the data dir's blobs/."""

    __tablename__ = "blobs"
    sha256: Mapped[str] = mapped_column(String(64), primary_key=True)
    size: Mapped[int] = mapped_column(Integer)
    content_type: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Cell(Base):
    """A robot cell on the line; `config` holds e.g. its place pose on the conveyor."""

    __tablename__ = "cells"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(120), unique=True)
    config: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Product(Base):
    """A product type with its size (metres), object-scan model and requested face."""

    __tablename__ = "products"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    width: Mapped[float] = mapped_column(Float)
    length: Mapped[float] = mapped_column(Float)
    height: Mapped[float] = mapped_column(Float)
    requested_rotation: Mapped[float | None] = mapped_column(Float, nullable=True)
    ring_marker: Mapped[list[Any] | None] = mapped_column(JSON, nullable=True)  # [x, y] on ring.png
    model_status: Mapped[str] = mapped_column(String(16), default=ModelStatus.none.value)
    model_blob: Mapped[str | None] = mapped_column(ForeignKey("blobs.sha256"), nullable=True)
    model_summary: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    ring_blob: Mapped[str | None] = mapped_column(ForeignKey("blobs.sha256"), nullable=True)
    reference_blob: Mapped[str | None] = mapped_column(ForeignKey("blobs.sha256"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Scan(Base):
    """One top-down RGB-D scan of a tray, leased to at most one labeller at a time."""

    __tablename__ = "scans"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(16), default="pick")
    cell_id: Mapped[int | None] = mapped_column(ForeignKey("cells.id"), nullable=True)
    product_id: Mapped[int | None] = mapped_column(ForeignKey("products.id"), nullable=True)
    width: Mapped[int] = mapped_column(Integer)
    height: Mapped[int] = mapped_column(Integer)
    camera: Mapped[dict[str, Any]] = mapped_column(JSON)
    rgb_blob: Mapped[str] = mapped_column(ForeignKey("blobs.sha256"))
    depth_blob: Mapped[str] = mapped_column(ForeignKey("blobs.sha256"))
    status: Mapped[str] = mapped_column(String(16), default=ScanStatus.new.value)
    grid_state: Mapped[dict[str, Any] | None] = mapped_column(
        JSON, nullable=True
    )  # the UI's grid tool
    grid_version: Mapped[int] = mapped_column(
        Integer, default=0, server_default="0"
    )  # grows with every write of grid_state
    grid_online: Mapped[dict[str, Any] | None] = mapped_column(
        JSON, nullable=True
    )  # {"seeds": [[u, v], ...], "grid": {...}}: the last suggestion, which more seeds refine
    leased_to: Mapped[int | None] = mapped_column(ForeignKey("users.id"), nullable=True)
    lease_expires_at: Mapped[datetime | None] = mapped_column(nullable=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    cell: Mapped[Cell | None] = relationship()
    product: Mapped[Product | None] = relationship()

    __table_args__ = (Index("ix_scans_status_created", "status", "created_at"),)


class Label(Base):
    """A pick or place label on a scan; `source` says whether a person or the grid made it."""

    __tablename__ = "labels"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    scan_id: Mapped[int] = mapped_column(ForeignKey("scans.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    u: Mapped[float] = mapped_column(Float)
    v: Mapped[float] = mapped_column(Float)
    yaw: Mapped[float] = mapped_column(Float, default=0.0)
    status: Mapped[str] = mapped_column(String(16))
    source: Mapped[str] = mapped_column(String(16))
    grid_index: Mapped[list[Any] | None] = mapped_column(JSON, nullable=True)
    position: Mapped[list[Any] | None] = mapped_column(JSON, nullable=True)
    # the browser's own key for a label it created: a create sent twice makes one label
    client_key: Mapped[str | None] = mapped_column(String(64), nullable=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)

    __table_args__ = (UniqueConstraint("scan_id", "client_key", name="uq_labels_scan_client_key"),)


class GridTemplate(Base):
    """A saved grid (world frame, metres) that can be loaded onto the next scan."""

    __tablename__ = "grids"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    scan_id: Mapped[int | None] = mapped_column(
        ForeignKey("scans.id", ondelete="SET NULL"), nullable=True
    )
    product_id: Mapped[int | None] = mapped_column(ForeignKey("products.id"), nullable=True)
    grid: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Job(Base):
    """A robot job: a scan's accepted picks, claimed by one worker at a time under a lease."""

    __tablename__ = "jobs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    scan_id: Mapped[int] = mapped_column(ForeignKey("scans.id"), unique=True)
    status: Mapped[str] = mapped_column(String(16), default=JobStatus.queued.value)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    worker: Mapped[str | None] = mapped_column(String(120), nullable=True)
    claimed_by: Mapped[int | None] = mapped_column(ForeignKey("users.id"), nullable=True)
    lease_expires_at: Mapped[datetime | None] = mapped_column(nullable=True)
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    claimed_at: Mapped[datetime | None] = mapped_column(nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(nullable=True)

    __table_args__ = (Index("ix_jobs_status_created", "status", "created_at"),)


class PickResult(Base):
    """The robot's outcome for one label of a job."""

    __tablename__ = "pick_results"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    label_id: Mapped[int | None] = mapped_column(
        ForeignKey("labels.id", ondelete="SET NULL"), nullable=True
    )
    success: Mapped[bool] = mapped_column(Boolean)
    measured_yaw: Mapped[float | None] = mapped_column(Float, nullable=True)
    place_yaw: Mapped[float | None] = mapped_column(Float, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    extra: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Event(Base):
    """The annotation-event log: who did what on which scan, and when a scan was shown and left."""

    __tablename__ = "events"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), nullable=True, index=True
    )
    scan_id: Mapped[int | None] = mapped_column(
        ForeignKey("scans.id", ondelete="CASCADE"), nullable=True, index=True
    )
    type: Mapped[str] = mapped_column(String(40))
    payload: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    at: Mapped[datetime] = mapped_column(default=utcnow, index=True)


class ScanSuggestions(Base):
    """Suggestions offered on a scan before any click, one row per source: "repeat" (computed in
    the background from the product's earlier accepted labels) or "model:<version>" (posted).

    suggestions : [{"u", "v", "yaw", "score", "position"?}], pixels, radians, 0..1, world metres.
    """

    __tablename__ = "scan_suggestions"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    scan_id: Mapped[int] = mapped_column(ForeignKey("scans.id", ondelete="CASCADE"), index=True)
    source: Mapped[str] = mapped_column(String(120))
    status: Mapped[str] = mapped_column(String(16), default=SuggestionStatus.pending.value)
    reason: Mapped[str | None] = mapped_column(Text, nullable=True)
    suggestions: Mapped[list[Any]] = mapped_column(JSON, default=list)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)

    __table_args__ = (
        UniqueConstraint("scan_id", "source", name="uq_scan_suggestions_source"),
        Index("ix_scan_suggestions_status_updated", "status", "updated_at"),
    )


class BroadcastEvent(Base):
    """A WebSocket event too large for one PostgreSQL NOTIFY; the notification carries its id."""

    __tablename__ = "broadcast_events"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    payload: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
