"""The robot job queue: submit, claim under a lease, heartbeat, complete, fail, and lease expiry.

Claiming is one statement, ``UPDATE jobs ... WHERE id = (SELECT id ... LIMIT 1 FOR UPDATE SKIP LOCKED)
RETURNING id``: on PostgreSQL concurrent claimers skip each other's locked rows; on SQLite the whole
statement runs under the database write lock. A worker "holds the lease" while the job is running under
its name; an expired lease is swept back to the queue (attempts count claims) until `max_attempts`,
then the job fails.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import case, func, select, update
from sqlalchemy.orm import Session

from pickgrid.store.errors import Conflict, LeaseLost, NotFound
from pickgrid.store.models import Job, JobStatus, PickResult, Scan, ScanStatus, utcnow

MAX_LEASE_SECONDS = 3600.0  # seconds; longer leases are clamped


@dataclass(frozen=True)
class JobChange:
    """A job whose status changed, for the `job.updated` event."""

    job_id: int
    scan_id: int
    status: str


def get_job(session: Session, job_id: int) -> Job:
    job = session.get(Job, job_id)
    if job is None:
        raise NotFound(f"job {job_id} does not exist")
    return job


def job_for_scan(session: Session, scan_id: int) -> Job | None:
    return session.scalar(select(Job).where(Job.scan_id == scan_id))


def submit(session: Session, scan: Scan, payload: dict[str, Any], max_attempts: int) -> Job:
    """Turn a scan's accepted picks (already in `payload`) into one queued job."""
    if scan.status != ScanStatus.new.value or job_for_scan(session, scan.id) is not None:
        raise Conflict(f"scan {scan.id} was already submitted")
    if not payload.get("picks"):
        raise Conflict(f"scan {scan.id} has no accepted pick labels to submit")
    job = Job(
        scan_id=scan.id, payload=payload, max_attempts=max_attempts, status=JobStatus.queued.value
    )
    scan.status = ScanStatus.submitted.value
    scan.leased_to = None
    scan.lease_expires_at = None
    session.add(job)
    session.flush()
    return job


def sweep_expired(session: Session, now: datetime | None = None) -> list[JobChange]:
    """Requeue running jobs whose lease ran out, or fail them once they used every attempt."""
    now = now or utcnow()
    exhausted = Job.attempts >= Job.max_attempts
    rows = session.execute(
        update(Job)
        .where(Job.status == JobStatus.running.value, Job.lease_expires_at < now)
        .values(
            status=case((exhausted, JobStatus.failed.value), else_=JobStatus.queued.value),
            error=case((exhausted, "lease expired on the last attempt"), else_=Job.error),
            finished_at=case((exhausted, now), else_=None),
            worker=None,
            lease_expires_at=None,
        )
        .returning(Job.id, Job.scan_id, Job.status)
    ).all()
    return [JobChange(row.id, row.scan_id, row.status) for row in rows]


def claim(
    session: Session, worker: str, lease_seconds: float, now: datetime | None = None
) -> Job | None:
    """Lease the oldest queued job to `worker`; None when the queue is empty."""
    now = now or utcnow()
    lease = timedelta(seconds=min(lease_seconds, MAX_LEASE_SECONDS))
    candidate = (
        select(Job.id)
        .where(Job.status == JobStatus.queued.value)
        .order_by(Job.created_at, Job.id)
        .limit(1)
        .with_for_update(skip_locked=True)
        .scalar_subquery()
    )
    job_id = session.scalar(
        update(Job)
        .where(Job.id == candidate)
        .values(
            status=JobStatus.running.value,
            worker=worker,
            lease_expires_at=now + lease,
            attempts=Job.attempts + 1,
            claimed_at=now,
        )
        .returning(Job.id)
    )
    if job_id is None:
        return None
    session.expire_all()
    return get_job(session, job_id)


def _held(session: Session, job_id: int, worker: str) -> Job:
    job = get_job(session, job_id)
    if job.status != JobStatus.running.value or job.worker != worker:
        raise LeaseLost(f"worker {worker!r} does not hold the lease on job {job_id}")
    return job


def heartbeat(
    session: Session, job_id: int, worker: str, lease_seconds: float, now: datetime | None = None
) -> Job:
    """Extend the lease of the holder; LeaseLost for anyone else."""
    now = now or utcnow()
    lease = timedelta(seconds=min(lease_seconds, MAX_LEASE_SECONDS))
    updated = session.scalar(
        update(Job)
        .where(Job.id == job_id, Job.worker == worker, Job.status == JobStatus.running.value)
        .values(lease_expires_at=now + lease)
        .returning(Job.id)
    )
    if updated is None:
        get_job(session, job_id)
        raise LeaseLost(f"worker {worker!r} does not hold the lease on job {job_id}")
    session.expire_all()
    return get_job(session, job_id)


def complete(session: Session, job_id: int, worker: str, results: list[dict[str, Any]]) -> Job:
    """Store per-label results and mark the job done; only the lease holder may."""
    job = _held(session, job_id, worker)
    known = {pick["label_id"] for pick in job.payload.get("picks", [])}
    for result in results:
        extra = {
            k: v
            for k, v in result.items()
            if k not in ("label_id", "success", "measured_yaw", "place_yaw", "error")
        }
        session.add(
            PickResult(
                job_id=job.id,
                label_id=result["label_id"] if result["label_id"] in known else None,
                success=bool(result["success"]),
                measured_yaw=result.get("measured_yaw"),
                place_yaw=result.get("place_yaw"),
                error=result.get("error"),
                extra={**extra, "reported_label_id": result["label_id"]},
            )
        )
    job.status = JobStatus.done.value
    job.finished_at = utcnow()
    job.lease_expires_at = None
    scan = session.get(Scan, job.scan_id)
    if scan is not None:
        scan.status = ScanStatus.done.value
    session.flush()
    return job


def fail(session: Session, job_id: int, worker: str, error: str, retry: bool) -> Job:
    """The holder gives the job up: back to the queue when `retry` and attempts remain, else failed."""
    job = _held(session, job_id, worker)
    job.error = error
    job.worker = None
    job.lease_expires_at = None
    if retry and job.attempts < job.max_attempts:
        job.status = JobStatus.queued.value
    else:
        job.status = JobStatus.failed.value
        job.finished_at = utcnow()
    session.flush()
    return job


def results_for(session: Session, job_id: int) -> list[PickResult]:
    return list(
        session.scalars(
            select(PickResult).where(PickResult.job_id == job_id).order_by(PickResult.id)
        )
    )


def queue_depth(session: Session) -> int:
    return int(
        session.scalar(
            select(func.count()).select_from(Job).where(Job.status == JobStatus.queued.value)
        )
        or 0
    )
