"""Response bodies of the numbers page's robot statistics (`GET /api/metrics/robot`)."""

from __future__ import annotations

from pydantic import BaseModel


class RobotPeriodOut(BaseModel):
    """Picks the robot reported in one period and how many succeeded."""

    period: str
    picks: int
    succeeded: int


class FailureOut(BaseModel):
    """Failed picks of one kind (`pickgrid.store.robot_stats.failure_reason`)."""

    reason: str
    count: int


class RobotStatsOut(BaseModel):
    bucket: str
    periods: list[RobotPeriodOut]
    failures: list[FailureOut]
