"""The robot job queue: claim under a lease, heartbeat, complete, fail."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response

from pickgrid.api import schemas
from pickgrid.api.deps import Admin, AnyRole, IdPath, Robot, SessionDep, StateDep
from pickgrid.services import jobs

router = APIRouter(prefix="/api/jobs", tags=["jobs"])

LEASE_LOST: dict[int | str, dict[str, Any]] = {
    409: {"description": "this worker no longer holds the lease"}
}


@router.post(
    "/claim",
    response_model=schemas.Job,
    responses={204: {"description": "the queue is empty"}},
)
def claim(
    state: StateDep, session: SessionDep, robot: Robot, body: schemas.ClaimIn
) -> schemas.Job | Response:
    """Hand the oldest queued job to this worker under a lease of `lease_seconds` (clamped)."""
    job = jobs.claim(state, session, robot, body.worker, body.lease_seconds)
    return Response(status_code=204) if job is None else job


@router.get("/{job_id}", response_model=schemas.JobWithResults)
def get_job(session: SessionDep, _user: AnyRole, job_id: IdPath) -> schemas.JobWithResults:
    return jobs.get(session, job_id)


@router.post("/{job_id}/heartbeat", response_model=schemas.JobLease, responses=LEASE_LOST)
def heartbeat(
    state: StateDep, session: SessionDep, robot: Robot, job_id: IdPath, body: schemas.WorkerIn
) -> schemas.JobLease:
    """Extend the lease; 409 when this worker no longer holds it."""
    return jobs.heartbeat(state, session, robot, job_id, body.worker, body.lease_seconds)


@router.post("/{job_id}/complete", response_model=schemas.Job, responses=LEASE_LOST)
def complete(
    state: StateDep, session: SessionDep, robot: Robot, job_id: IdPath, body: schemas.CompleteIn
) -> schemas.Job:
    """Store the results (at most one per pick) and finish the job; 409 once the lease is gone."""
    return jobs.complete(state, session, robot, job_id, body.worker, list(body.results))


@router.post("/{job_id}/fail", response_model=schemas.Job, responses=LEASE_LOST)
def fail(
    state: StateDep, session: SessionDep, robot: Robot, job_id: IdPath, body: schemas.FailIn
) -> schemas.Job:
    """Give the job up; with `halt` the worker claims nothing more until an admin clears it."""
    return jobs.fail(
        state, session, robot, job_id, body.worker, body.error, retry=body.retry, halt=body.halt
    )


@router.post("/{job_id}/release", response_model=schemas.Job)
def release(state: StateDep, session: SessionDep, _admin: Admin, job_id: IdPath) -> schemas.Job:
    """Free a running job's lease (admin): it goes back to the queue; 409 when it is not leased."""
    return jobs.release(state, session, job_id)
