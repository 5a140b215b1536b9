"""A labeller's own work: reopening a scan they submitted, their recent submissions with the robot's
outcome, and how many scans they could take next.

Reopening takes the scan's job back out of the robot queue (`jobs.withdraw`, one conditional DELETE
that a concurrent claim either beats or loses to) and gives the scan back to the labeller under a
fresh lease, in the same transaction: the scan is `new` again with its labels as they were, and the
next submit makes the one job it then has. A job is therefore replaced, never doubled.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from pickgrid.store import events, jobs
from pickgrid.store.errors import Conflict, Forbidden
from pickgrid.store.models import (
    Event,
    Job,
    JobStatus,
    PickResult,
    Role,
    Scan,
    ScanStatus,
    User,
    utcnow,
)
from pickgrid.store.scans import get_scan

SUBMISSIONS_SCANNED = (
    200  # newest scan.submitted events looked at for one list of recent submissions
)


@dataclass(frozen=True)
class Reopened:
    """A scan given back to its labeller, and the job that was taken out of the queue for it."""

    scan: Scan
    withdrawn_job_id: int


@dataclass(frozen=True)
class Submission:
    """One of a labeller's submitted scans and where its job stands (`job` None: reopened since)."""

    scan_id: int
    submitted_at: datetime
    picks: int
    job: Job | None
    succeeded: int
    failed: int
    reasons: list[str]


def reopen(
    session: Session, scan_id: int, user: User, lease_seconds: float, now: datetime | None = None
) -> Reopened:
    """Give a submitted scan back to `user` (who submitted it, or an admin) while no robot took it.

    Forbidden for another labeller; Conflict when the scan is not submitted or a worker has its job.
    """
    now = now or utcnow()
    scan = get_scan(session, scan_id)
    last = events.last_of(session, "scan.submitted", scan_id)
    if scan.status == ScanStatus.new.value:
        raise Conflict(f"scan {scan_id} is not submitted: there is nothing to reopen")
    if user.role != Role.admin.value and (last is None or last[0].user_id != user.id):
        who = last[1] if last and last[1] else "someone else"
        raise Forbidden(
            f"scan {scan_id} was submitted by {who}; only they or an admin may reopen it"
        )
    job = jobs.withdraw(session, scan_id)
    session.execute(
        update(Scan)
        .where(Scan.id == scan_id, Scan.status == ScanStatus.submitted.value)
        .values(
            status=ScanStatus.new.value,
            leased_to=user.id,
            lease_expires_at=now + timedelta(seconds=lease_seconds),
        )
        .execution_options(synchronize_session=False)
    )
    events.record(session, "scan.reopened", user.id, scan_id, job_id=job.id)
    session.flush()
    session.refresh(scan)
    return Reopened(scan=scan, withdrawn_job_id=job.id)


def recent_submissions(session: Session, user_id: int, limit: int) -> list[Submission]:
    """The labeller's last `limit` submitted scans, newest first, each with its current job."""
    rows = session.execute(
        select(Event.scan_id, Event.at, Event.payload)
        .where(Event.user_id == user_id, Event.type == "scan.submitted")
        .order_by(Event.at.desc(), Event.id.desc())
        .limit(SUBMISSIONS_SCANNED)
    ).all()
    newest: dict[int, tuple[datetime, int]] = {}
    for scan_id, at, payload in rows:
        if scan_id is not None and scan_id not in newest:
            newest[scan_id] = (at, int((payload or {}).get("picks") or 0))
        if len(newest) == limit:
            break
    if not newest:
        return []
    by_scan = {
        job.scan_id: job for job in session.scalars(select(Job).where(Job.scan_id.in_(newest)))
    }
    tallies = _result_tallies(session, [job.id for job in by_scan.values()])
    out = []
    for scan_id, (at, picks) in newest.items():
        job = by_scan.get(scan_id)
        ok, bad, reasons = tallies.get(job.id, (0, 0, [])) if job else (0, 0, [])
        out.append(Submission(scan_id, at, picks, job, ok, bad, reasons))
    return out


def _result_tallies(session: Session, job_ids: list[int]) -> dict[int, tuple[int, int, list[str]]]:
    """Per job: picks that succeeded, that failed, and the distinct reasons the robot gave."""
    tallies: dict[int, tuple[int, int, list[str]]] = {}
    if not job_ids:
        return tallies
    for job_id, success, error in session.execute(
        select(PickResult.job_id, PickResult.success, PickResult.error)
        .where(PickResult.job_id.in_(job_ids))
        .order_by(PickResult.id)
    ):
        ok, bad, reasons = tallies.get(job_id, (0, 0, []))
        if success:
            ok += 1
        else:
            bad += 1
            if error and error not in reasons:
                reasons.append(error)
        tallies[job_id] = (ok, bad, reasons)
    return tallies


def reopenable(job: Job | None) -> bool:
    """True while no worker has taken the job (it can still be withdrawn)."""
    return job is not None and job.status == JobStatus.queued.value and job.attempts == 0


def count_available(session: Session, user_id: int, now: datetime | None = None) -> tuple[int, int]:
    """(scans the labeller could take from the queue now, scans leased to them): the same rule as
    `scans.lease_next_scan` (new pick scans not under another labeller's live lease)."""
    now = now or utcnow()
    free = (Scan.leased_to.is_(None)) | (Scan.lease_expires_at < now)
    mine = (Scan.leased_to == user_id) & (Scan.lease_expires_at >= now)
    base = (
        select(func.count())
        .select_from(Scan)
        .where(Scan.status == ScanStatus.new.value, Scan.kind == "pick")
    )
    return int(session.scalar(base.where(free)) or 0), int(session.scalar(base.where(mine)) or 0)
