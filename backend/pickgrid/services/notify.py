"""The WebSocket events, one function per kind; each builds its `pickgrid.contract` model and publishes it.

Nothing else calls `Hub.publish`, so every event on the wire has the shape its model documents.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from pydantic import BaseModel

from pickgrid import contract
from pickgrid.api.broadcast import Hub
from pickgrid.store.jobs import JobChange
from pickgrid.store.models import Job


def _publish(hub: Hub, event: BaseModel) -> None:
    fields = event.model_dump(mode="json", exclude_unset=True, exclude={"type"})
    hub.publish(event.type, **fields)  # type: ignore[attr-defined]


def scan_created(hub: Hub, scan_id: int, cell: str | None, product_id: int | None) -> None:
    _publish(hub, contract.ScanCreatedEvent(scan_id=scan_id, cell=cell, product_id=product_id))


def labels_changed(hub: Hub, scan_id: int, action: str, label_ids: list[int], by: str) -> None:
    event = contract.LabelsChangedEvent(
        scan_id=scan_id,
        action=action,  # type: ignore[arg-type]
        label_ids=label_ids,
        by=by,
    )
    _publish(hub, event)


def job_updated(
    hub: Hub,
    job: Job,
    *,
    worker: str | None = None,
    results: Sequence[contract.PickResult] | None = None,
    error: str | None = None,
) -> None:
    """`job.updated` for `job`; `worker`, `results` and `error` are sent only when given."""
    extras: dict[str, object] = {}
    if worker is not None:
        extras["worker"] = worker
    if results is not None:
        extras["results"] = list(results)
    if error is not None:
        extras["error"] = error
    event = contract.JobUpdatedEvent(
        job_id=job.id,
        scan_id=job.scan_id,
        status=job.status,  # type: ignore[arg-type]
        **extras,  # type: ignore[arg-type]
    )
    _publish(hub, event)


def scan_reopened(hub: Hub, scan_id: int, job_id: int, by: str) -> None:
    _publish(hub, contract.ScanReopenedEvent(scan_id=scan_id, job_id=job_id, by=by))


def jobs_swept(hub: Hub, changes: Iterable[JobChange]) -> None:
    """`job.updated` for each job whose lease ran out (back in the queue, or failed)."""
    for change in changes:
        event = contract.JobUpdatedEvent(
            job_id=change.job_id,
            scan_id=change.scan_id,
            status=change.status,  # type: ignore[arg-type]
        )
        _publish(hub, event)


def model_progress(
    hub: Hub, product_id: int, done: int, total: int, *, ready: bool = False
) -> None:
    if ready:
        event = contract.ModelProgressEvent(
            product_id=product_id, done=done, total=total, status="ready"
        )
    else:
        event = contract.ModelProgressEvent(product_id=product_id, done=done, total=total)
    _publish(hub, event)


def product_updated(hub: Hub, product_id: int, requested_rotation: float | None) -> None:
    event = contract.ProductUpdatedEvent(
        product_id=product_id, requested_rotation=requested_rotation
    )
    _publish(hub, event)


def suggestions_ready(hub: Hub, scan_id: int, status: str, source: str | None = None) -> None:
    """`suggestions.ready`; `source` is sent only when given (a model's predictions)."""
    event = contract.SuggestionsReadyEvent(scan_id=scan_id, status=status)  # type: ignore[arg-type]
    if source is not None:
        event.source = source  # set after construction, so exclude_unset keeps it off otherwise
    _publish(hub, event)
