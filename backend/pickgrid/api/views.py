"""Rows to response bodies: the one place a table row becomes a `schemas`/`contract` model."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from fastapi import Response
from pydantic import BaseModel
from sqlalchemy import Connection, Text, bindparam, cast, select
from sqlalchemy.orm import Session

from pickgrid import contract
from pickgrid.api import schemas
from pickgrid.store import jobs
from pickgrid.store.direct import Direct
from pickgrid.store.labels import LabelRow
from pickgrid.store.models import Job, Label, ModelStatus, PickResult, Product, Scan, User


def label_out(label: Label | LabelRow) -> schemas.LabelOut:
    return schemas.LabelOut.model_validate(label, from_attributes=True)


def json_response(body: BaseModel | Sequence[BaseModel], status_code: int = 200) -> Response:
    """`body` as the JSON response FastAPI would write for a route's `response_model`, written
    directly: a sync route's return value is otherwise validated once more, in another hop to a
    worker thread. Only for models the route has just built (they are valid already)."""
    if isinstance(body, BaseModel):
        content = body.model_dump_json().encode()
    else:
        content = b"[" + b",".join(item.model_dump_json().encode() for item in body) + b"]"
    return Response(content, status_code=status_code, media_type="application/json")


_TWO_PI = 2.0 * math.pi
_LABEL_ROW = (
    Label.id,
    Label.scan_id,
    Label.kind,
    Label.u,
    Label.v,
    Label.yaw,
    Label.status,
    Label.source,
    cast(Label.grid_index, Text),  # JSON as the database holds it: embedded, never parsed
    cast(Label.position, Text),
    cast(Label.created_at, Text),  # naive UTC "YYYY-MM-DD HH:MM:SS[.ffffff]"
    cast(Label.updated_at, Text),
)
_SCAN_LABELS = select(*_LABEL_ROW).where(Label.scan_id == bindparam("scan_id")).order_by(Label.id)


def labels_json(session: Session | Connection, scan_id: int) -> bytes:
    """The JSON body of `GET /api/scans/{id}/labels`: the values `[label_out(l), ...]` would give.

    Every open of a scan lists its labels (hundreds on a pallet), so this is the hot read: the rows
    come back as text and numbers and are written out directly, with no ORM objects, no JSON
    decoding and no validation of what the database just gave (tests/api/test_labels.py checks
    that the values equal label_out's).
    """
    return labels_body(session.execute(_SCAN_LABELS, {"scan_id": scan_id}).all())


SCAN_LABELS = Direct(_SCAN_LABELS, write=False)  # for the event loop's reads (store/loop_db.py)


def labels_body(rows: Sequence[Sequence[Any]]) -> bytes:
    """`labels_json`'s body from the rows of `_SCAN_LABELS` (or `SCAN_LABELS`)."""
    pi, two_pi, text, iso = math.pi, _TWO_PI, _text, iso_from_db_text
    items = [
        f'{{"id":{id_},"scan_id":{scan},"kind":{text(kind)},"u":{float(u)!r},"v":{float(v)!r},'
        f'"yaw":{pi - (pi - yaw) % two_pi!r},"status":{text(status)},'
        f'"source":{text(source)},"grid_index":{grid_index or "null"},'
        f'"position":{position or "null"},"created_at":"{iso(created)}",'
        f'"updated_at":"{iso(updated)}"}}'
        for id_, scan, kind, u, v, yaw, status, source, grid_index, position, created, updated in rows
    ]  # the yaw wrapped to (-pi, pi] as LabelOut does; times naive UTC -> ISO 8601 with Z
    return ("[" + ",".join(items) + "]").encode()


def iso_from_db_text(naive: str) -> str:
    """A naive UTC time as the database writes it as text ("YYYY-MM-DD HH:MM:SS[.f...]") in the ISO
    8601 form LabelOut gives: "T", six digits of fraction or none when it is zero, "Z". PostgreSQL
    drops trailing zeros of the fraction ("...:42.59692"), SQLite writes six digits always."""
    if len(naive) == 26 and naive[20:] != "000000":  # six digits of fraction, not all zero
        return (
            f"{naive[:10]}T{naive[11:]}Z"  # the common case, cheaply (300 labels, two times each)
        )
    head, _, fraction = naive.partition(".")
    fraction = fraction.rstrip("0")
    return (
        f"{head.replace(' ', 'T')}.{fraction.ljust(6, '0')}Z"
        if fraction
        else f"{head.replace(' ', 'T')}Z"
    )


@lru_cache(maxsize=256)
def _text(value: str) -> str:
    """A JSON string (kinds, statuses and sources repeat: each is escaped once)."""
    return json.dumps(value)


def product_out(product: Product) -> schemas.ProductOut:
    return schemas.ProductOut(
        id=product.id,
        name=product.name,
        width=product.width,
        length=product.length,
        height=product.height,
        requested_rotation=product.requested_rotation,
        ring_marker=product.ring_marker,
        has_model=product.model_status == ModelStatus.ready.value,
        model_status=product.model_status,
        model_summary=product.model_summary,
        reference_image=f"/api/products/{product.id}/reference.png"
        if product.reference_blob
        else None,
        ring_image=f"/api/products/{product.id}/ring.png" if product.ring_blob else None,
    )


def job_summary(session: Session, scan_id: int) -> schemas.JobSummary | None:
    job = jobs.job_for_scan(session, scan_id)
    if job is None:
        return None
    return _job_summary(job, jobs.results_for(session, job.id))


def _job_summary(job: Job, results: Sequence[PickResult]) -> schemas.JobSummary:
    return schemas.JobSummary(
        id=job.id,
        status=job.status,
        attempts=job.attempts,
        error=job.error,
        results=[pick_result_out(r) for r in results],
    )


def scan_out(session: Session, scan: Scan) -> schemas.ScanOut:
    (out,) = scans_out(session, [scan])
    return out


def scans_out(session: Session, rows: Sequence[Scan]) -> list[schemas.ScanOut]:
    """Response bodies for many scans in a fixed number of queries (no query per scan)."""
    if not rows:
        return []
    holder_ids = {scan.leased_to for scan in rows if scan.leased_to}
    holders = (
        dict(session.execute(select(User.id, User.name).where(User.id.in_(holder_ids))).all())
        if holder_ids
        else {}
    )
    job_by_scan = {
        job.scan_id: job
        for job in session.scalars(select(Job).where(Job.scan_id.in_([s.id for s in rows])))
    }
    results: dict[int, list[PickResult]] = defaultdict(list)
    if job_by_scan:
        job_ids = [job.id for job in job_by_scan.values()]
        for result in session.scalars(
            select(PickResult).where(PickResult.job_id.in_(job_ids)).order_by(PickResult.id)
        ):
            results[result.job_id].append(result)
    out = []
    for scan in rows:
        job = job_by_scan.get(scan.id)
        out.append(
            schemas.ScanOut(
                id=scan.id,
                width=scan.width,
                height=scan.height,
                kind=scan.kind,
                status=scan.status,
                cell=scan.cell.name if scan.cell else None,
                product_id=scan.product_id,
                product=product_out(scan.product) if scan.product else None,
                camera=scan.camera,
                created_at=scan.created_at,
                leased_to=holders.get(scan.leased_to) if scan.leased_to else None,
                lease_expires_at=scan.lease_expires_at,
                grid_state=scan.grid_state,
                grid_version=scan.grid_version,
                job=_job_summary(job, results[job.id]) if job is not None else None,
            )
        )
    return out


def pick_result_out(row: PickResult) -> contract.PickResult:
    """A stored result as the worker reported it: the named fields and its extras, flat."""
    return contract.PickResult(
        **(row.extra or {}),
        label_id=row.label_id,
        success=row.success,
        measured_yaw=row.measured_yaw,
        place_yaw=row.place_yaw,
        error=row.error,
    )


def job_out(job: Job) -> contract.Job:
    """The contract's job: what it carries (fixed at submission) and where it stands in the queue."""
    return contract.Job.model_validate(
        {
            **job.payload,
            "id": job.id,
            "scan_id": job.scan_id,
            "status": job.status,
            "attempts": job.attempts,
            "max_attempts": job.max_attempts,
            "worker": job.worker,
            "lease_expires_at": job.lease_expires_at,
            "error": job.error,
        }
    )


def job_with_results(session: Session, job: Job) -> contract.JobWithResults:
    results = [pick_result_out(r) for r in jobs.results_for(session, job.id)]
    return contract.JobWithResults(**dict(job_out(job)), results=results)
