"""The robot job queue: claim under a lease, heartbeat, complete, fail."""

from __future__ import annotations

from fastapi import APIRouter, Response

from pickgrid.api import schemas
from pickgrid.api.deps import AnyRole, IdPath, Robot, SessionDep, StateDep
from pickgrid.services import jobs

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


@router.post(
    "/claim",
    response_model=schemas.Job,
    responses={204: {"description": "the queue is empty"}},
)
def claim(
    state: StateDep, session: SessionDep, _robot: Robot, body: schemas.ClaimIn
) -> schemas.Job | Response:
    """Hand the oldest queued job to this worker under a lease of `lease_seconds`."""
    job = jobs.claim(state, session, body.worker, body.lease_seconds)
    return Response(status_code=204) if job is None else job


@router.get("/{job_id}", response_model=schemas.JobWithResults)
def get_job(session: SessionDep, _user: AnyRole, job_id: IdPath) -> schemas.JobWithResults:
    return jobs.get(session, job_id)


@router.post(
    "/{job_id}/heartbeat",
    response_model=schemas.JobLease,
    responses={409: {"description": "this worker no longer holds the lease"}},
)
def heartbeat(
    session: SessionDep, _robot: Robot, job_id: IdPath, body: schemas.WorkerIn
) -> schemas.JobLease:
    """Extend the lease; 409 when this worker no longer holds it."""
    return jobs.heartbeat(session, job_id, body.worker, body.lease_seconds)


@router.post(
    "/{job_id}/complete",
    response_model=schemas.Job,
    responses={409: {"description": "this worker no longer holds the lease"}},
)
def complete(
    state: StateDep, session: SessionDep, _robot: Robot, job_id: IdPath, body: schemas.CompleteIn
) -> schemas.Job:
    return jobs.complete(state, session, job_id, body.worker, list(body.results))


@router.post(
    "/{job_id}/fail",
    response_model=schemas.Job,
    responses={409: {"description": "this worker no longer holds the lease"}},
)
def fail(
    state: StateDep, session: SessionDep, _robot: Robot, job_id: IdPath, body: schemas.FailIn
) -> schemas.Job:
    return jobs.fail(state, session, job_id, body.worker, body.error, body.retry)
