"""The numbers page: annotations per minute per labeller and condition, the robot's outcomes over
time and its failures by reason, as JSON and as a page of charts (`/apm`)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Literal

from fastapi import APIRouter, Response
from fastapi.responses import FileResponse

from pickgrid.api import schemas, stats_schemas
from pickgrid.api.deps import Labeller, SessionDep, StateDep
from pickgrid.store.apm import annotation_rates
from pickgrid.store.robot_stats import robot_outcomes

router = APIRouter(tags=["metrics"])


@router.get("/api/metrics/apm", response_model=schemas.ApmOut)
def apm(
    session: SessionDep,
    _user: Labeller,
    since: datetime | None = None,
    until: datetime | None = None,
    bucket: Literal["hour", "day"] | None = None,
) -> schemas.ApmOut:
    """Successful, accurate and inaccurate annotations per minute of scan-on-screen time."""
    since, until = (_utc(moment) for moment in (since, until))
    rows = annotation_rates(session, since, until, bucket)
    return schemas.ApmOut(bucket=bucket or "all", rows=[schemas.ApmRow(**row) for row in rows])


@router.get("/api/metrics/robot", response_model=stats_schemas.RobotStatsOut)
def robot(
    session: SessionDep,
    _user: Labeller,
    since: datetime | None = None,
    until: datetime | None = None,
    bucket: Literal["minute", "hour", "day"] = "hour",
) -> stats_schemas.RobotStatsOut:
    """Picks and successes per period, and the failed picks by reason."""
    since, until = (_utc(moment) for moment in (since, until))
    periods, failures = robot_outcomes(session, since, until, bucket)
    return stats_schemas.RobotStatsOut(
        bucket=bucket,
        periods=[stats_schemas.RobotPeriodOut(**vars(p)) for p in periods],
        failures=[stats_schemas.FailureOut(**vars(f)) for f in failures],
    )


def _utc(moment: datetime | None) -> datetime | None:
    """Query times without a zone are taken as UTC."""
    return moment.replace(tzinfo=UTC) if moment is not None and moment.tzinfo is None else moment


@router.get("/apm", include_in_schema=False)
def apm_page(state: StateDep) -> Response:
    page = state.settings.frontend_dir / "apm.html"
    return FileResponse(page, headers={"Cache-Control": "no-cache"})
