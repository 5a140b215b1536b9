"""The robot job queue: claim under a lease, heartbeat, complete, fail."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response

from pickgrid.api import schemas
from pickgrid.api.deps import Admin, AnyRole, IdPath, Robot, SessionDep, StateDep
from pickgrid.api.metrics import JOB_LATENCY, JOBS_FINISHED
from pickgrid.store import jobs, users
from pickgrid.store.models import utcnow

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


def _publish_sweep(state: StateDep, changes: list[jobs.JobChange]) -> None:
    for change in changes:
        state.hub.publish(
            "job.updated", job_id=change.job_id, scan_id=change.scan_id, status=change.status
        )


@router.post("/claim", responses={204: {"description": "the queue is empty"}})
def claim(state: StateDep, session: SessionDep, robot: Robot, body: schemas.ClaimIn) -> Any:
    """Hand the oldest queued job to this worker under a lease of `lease_seconds` (clamped)."""
    swept = jobs.sweep_expired(session)
    job = jobs.claim(
        session,
        body.worker,
        body.lease_seconds,
        by=robot,
        max_lease_seconds=state.settings.max_job_lease_seconds,
    )
    session.commit()
    _publish_sweep(state, swept)
    if job is None:
        return Response(status_code=204)
    state.hub.publish(
        "job.updated", job_id=job.id, scan_id=job.scan_id, status=job.status, worker=body.worker
    )
    return jobs.to_dict(job)


@router.get("/{job_id}")
def get_job(session: SessionDep, _user: AnyRole, job_id: IdPath) -> dict[str, Any]:
    job = jobs.get_job(session, job_id)
    out = jobs.to_dict(job)
    out["results"] = [
        {
            "label_id": r.label_id,
            "success": r.success,
            "measured_yaw": r.measured_yaw,
            "place_yaw": r.place_yaw,
            "error": r.error,
            **(r.extra or {}),
        }
        for r in jobs.results_for(session, job_id)
    ]
    return out


@router.post("/{job_id}/heartbeat")
def heartbeat(
    state: StateDep, session: SessionDep, robot: Robot, job_id: IdPath, body: schemas.WorkerIn
) -> dict[str, Any]:
    """Extend the lease; 409 when this worker no longer holds it."""
    job = jobs.heartbeat(
        session,
        job_id,
        body.worker,
        body.lease_seconds,
        by=robot,
        max_lease_seconds=state.settings.max_job_lease_seconds,
    )
    session.commit()
    return {
        "id": job.id,
        "lease_expires_at": job.lease_expires_at.isoformat() if job.lease_expires_at else None,
    }


@router.post("/{job_id}/complete")
def complete(
    state: StateDep, session: SessionDep, robot: Robot, job_id: IdPath, body: schemas.CompleteIn
) -> dict[str, Any]:
    """Store the results (at most one per pick) and finish the job; 409 once the lease is gone."""
    results = [r.model_dump() for r in body.results]
    job = jobs.complete(session, job_id, body.worker, results, by=robot)
    session.commit()
    _observe_finish(job)
    state.hub.publish(
        "job.updated",
        job_id=job.id,
        scan_id=job.scan_id,
        status=job.status,
        results=results,
    )
    return jobs.to_dict(job)


@router.post("/{job_id}/fail")
def fail(
    state: StateDep, session: SessionDep, robot: Robot, job_id: IdPath, body: schemas.FailIn
) -> dict[str, Any]:
    """Give the job up; with `halt` the worker claims nothing more until an admin clears it."""
    job = jobs.fail(session, job_id, body.worker, body.error, body.retry, by=robot)
    if body.halt:
        users.halt(robot, body.error)
    session.commit()
    _observe_finish(job)
    state.hub.publish(
        "job.updated", job_id=job.id, scan_id=job.scan_id, status=job.status, error=job.error
    )
    return jobs.to_dict(job)


@router.post("/{job_id}/release")
def release(state: StateDep, session: SessionDep, _admin: Admin, job_id: IdPath) -> dict[str, Any]:
    """Free a running job's lease (admin): it goes back to the queue; 409 when it is not leased."""
    job = jobs.release(session, job_id)
    session.commit()
    state.hub.publish("job.updated", job_id=job.id, scan_id=job.scan_id, status=job.status)
    return jobs.to_dict(job)


def _observe_finish(job: Any) -> None:
    JOBS_FINISHED.labels(status=job.status).inc()
    if job.finished_at is not None:
        JOB_LATENCY.observe((utcnow() - job.created_at).total_seconds())
