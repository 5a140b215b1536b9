"""Rows to response bodies."""

from __future__ import annotations

from sqlalchemy.orm import Session

from pickgrid.api import schemas
from pickgrid.store import jobs
from pickgrid.store.models import Label, ModelStatus, Product, Scan, User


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
    results = [
        schemas.PickResultOut(
            label_id=r.label_id,
            success=r.success,
            measured_yaw=r.measured_yaw,
            place_yaw=r.place_yaw,
            error=r.error,
            extra=r.extra or {},
        )
        for r in jobs.results_for(session, job.id)
    ]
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
