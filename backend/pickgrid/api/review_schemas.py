"""Response bodies of a labeller's own review endpoints: their recent submissions and the queue
they could take from (api/routes/review.py)."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel

Outcome = Literal["waiting", "running", "succeeded", "partly failed", "failed", "reopened"]


class SubmissionOut(BaseModel):
    """One of the caller's submitted scans and the robot's outcome so far."""

    scan_id: int
    submitted_at: datetime
    picks: int  # picks sent with the submission
    job_id: int | None  # None: the scan was reopened since (and not submitted again)
    job_status: str | None  # queued | running | done | failed
    outcome: Outcome
    succeeded: int  # picks the robot reported as done
    failed: int  # picks the robot reported as failed
    error: str | None  # the job's error (a failed job) or the robot's reasons for failed picks
    taken_at: datetime | None  # when a worker claimed the job
    worker: str | None
    reopenable: bool  # no worker took the job yet: POST /api/scans/{id}/reopen may take it back


class QueueOut(BaseModel):
    """Scans the caller could be given by `POST /api/queue/next` now."""

    waiting: int  # new pick scans not under a live lease of anyone
    mine: int  # new pick scans under the caller's own live lease (the one open, a reopened one)
