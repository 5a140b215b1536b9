"""A labeller's own work: reopen the last submitted scan, list their recent submissions, count
the scans they could take next. An extension beside the contract's routes (docs/ui.md)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from pickgrid.api import review_schemas, schemas
from pickgrid.api.deps import IdPath, Labeller, SessionDep, StateDep
from pickgrid.services import scans as service

router = APIRouter(prefix="/api", tags=["review"])


@router.post("/scans/{scan_id}/reopen", response_model=schemas.ScanOut)
def reopen_scan(
    state: StateDep, session: SessionDep, user: Labeller, scan_id: IdPath
) -> schemas.ScanOut:
    """Take a scan the caller submitted back from the robot queue to correct it, leased to them.

    409 (with `taken_at`) once a robot has claimed its job; 403 for a scan someone else submitted.
    The next submit makes the scan's one job again: the job is replaced, never doubled.
    """
    return service.reopen(state, session, user, scan_id)


@router.get("/me/submissions", response_model=list[review_schemas.SubmissionOut])
def my_submissions(
    session: SessionDep, user: Labeller, limit: Annotated[int, Query(ge=1, le=100)] = 8
) -> list[review_schemas.SubmissionOut]:
    """The caller's recent submissions, newest first, with the robot's outcome of each."""
    return service.submissions(session, user, limit)


@router.get("/queue", response_model=review_schemas.QueueOut)
def queue_count(session: SessionDep, user: Labeller) -> review_schemas.QueueOut:
    """How many scans the caller could take from the queue now (not those others hold)."""
    return service.queue_count(session, user)
