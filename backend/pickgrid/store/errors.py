"""The storage subsystem's errors, converted to HTTP status codes in one place (api/errors.py).

StoreError
├── NotFound        a row that does not exist (404)
├── Conflict        a state that forbids the change: already submitted, nothing to submit (409)
│   ├── LeaseLost   the caller no longer holds the job's or scan's lease (409)
│   └── StaleVersion a write based on a version that is no longer current (409, with the current state)
├── Invalid         input that passed the schema but not the data rules (422)
├── Forbidden       a caller acting for someone else: another worker's lease (403)
└── BlobError       a blob that cannot be written or read (500-class, never user input)
    └── StorageFull the disk (or quota) is full; the write was undone (507)
"""

from __future__ import annotations

from typing import Any


class StoreError(Exception):
    """Base of every storage error."""


class NotFound(StoreError):
    """The row asked for does not exist."""


class Conflict(StoreError):
    """The row exists but its state forbids the change; `info` adds fields to the 409 body (who
    submitted the scan and when, when the robot took it) so that a client can say it in words."""

    def __init__(self, message: str, info: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.info = info or {}


class LeaseLost(Conflict):
    """The caller does not (or no longer) hold the lease."""


class StaleVersion(Conflict):
    """A write based on an older version of the row; `current` is the row's current state."""

    def __init__(self, message: str, current: dict[str, Any]) -> None:
        super().__init__(message)
        self.current = current


class Invalid(StoreError):
    """Input that is well-formed but breaks a data rule."""


class Forbidden(StoreError):
    """The caller may not act on this row (another worker's lease, another token's name)."""


class BlobError(StoreError):
    """A blob could not be written or read."""


class StorageFull(BlobError):
    """No space left for a blob; nothing of it was kept."""
