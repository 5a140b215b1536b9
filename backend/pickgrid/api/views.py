"""Rows to response bodies: the one place a table row becomes a `schemas`/`contract` model."""

from __future__ import annotations

from sqlalchemy.orm import Session

from pickgrid import contract
from pickgrid.api import schemas
from pickgrid.store import jobs
from pickgrid.store.models import Job, Label, ModelStatus, PickResult, Product, Scan, User


def label_out(label: Label) -> schemas.LabelOut:
    return schemas.LabelOut.model_validate(label, from_attributes=True)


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
    results = [pick_result_out(r) for r in jobs.results_for(session, job.id)]
    return schemas.JobSummary(
        id=job.id, status=job.status, attempts=job.attempts, error=job.error, results=results
    )


def scan_out(session: Session, scan: Scan) -> schemas.ScanOut:
    holder = session.get(User, scan.leased_to) if scan.leased_to else None
    leased_to = holder.name if holder else None
    return schemas.ScanOut(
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
        leased_to=leased_to,
        lease_expires_at=scan.lease_expires_at,
        grid_state=scan.grid_state,
        grid_version=scan.grid_version,
        job=job_summary(session, scan.id),
    )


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
