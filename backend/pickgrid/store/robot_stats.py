"""The robot's outcomes over time and its failures by reason, for the numbers page (`/apm`).

A pick counts when the robot reported on it (a `PickResult`): attempted or not. Its time is the
report's. A failure's reason is the first clause of its error (`failure_reason`), so that
"arm error: 31 collision; the product was put back" and "arm error: 22 ..." both count as
"arm error", and "not attempted: worker stopped" keeps what stopped it.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from pickgrid.store.apm import period_of
from pickgrid.store.models import PickResult

NO_REASON = "no reason given"
NOT_ATTEMPTED = "not attempted"


@dataclass(frozen=True)
class RobotPeriod:
    """The picks reported in one period (hour, day or "all") and how many succeeded."""

    period: str
    picks: int
    succeeded: int


@dataclass(frozen=True)
class FailureCount:
    reason: str
    count: int


def failure_reason(error: str | None) -> str:
    """The kind of a failed pick from its error text (first clause; "not attempted: why")."""
    if not error or not error.strip():
        return NO_REASON
    first = error.split(";")[0].strip()
    head, _, rest = first.partition(":")
    if head.strip() == NOT_ATTEMPTED and rest.strip():
        return f"{NOT_ATTEMPTED}: {rest.strip().split(':')[0].strip()}"
    return head.strip() or NO_REASON


def robot_outcomes(
    session: Session,
    since: datetime | None = None,
    until: datetime | None = None,
    bucket: str | None = None,
) -> tuple[list[RobotPeriod], list[FailureCount]]:
    """Picks and successes per period (oldest first), and failures by reason (commonest first)."""
    query = select(PickResult.success, PickResult.error, PickResult.created_at)
    if since is not None:
        query = query.where(PickResult.created_at >= since)
    if until is not None:
        query = query.where(PickResult.created_at <= until)
    picks: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    failures: Counter[str] = Counter()
    for success, error, at in session.execute(query):
        tally = picks[period_of(at, bucket)]
        tally[0] += 1
        if success:
            tally[1] += 1
        else:
            failures[failure_reason(error)] += 1
    periods = [RobotPeriod(p, n, ok) for p, (n, ok) in sorted(picks.items())]
    ranked = sorted(failures.items(), key=lambda kv: (-kv[1], kv[0]))
    return periods, [FailureCount(reason, count) for reason, count in ranked]
