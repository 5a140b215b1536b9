"""Annotations per minute (the study's figure) from the event log and the robot's outcomes.

A labeller's scan-on-screen time is the sum of the intervals from `scan.shown` to `scan.left` (an
interval never closed ends at that labeller's last event on the scan, at most `OPEN_INTERVAL_CAP`
later). An annotation is an accepted pick label of a submitted scan, credited to who made it:
  successful   the robot picked and placed it;
  accurate     successful, and placed within 30 degrees of the requested orientation;
  inaccurate   successful, and placed more than 30 degrees off.
Rates are counts divided by minutes on screen, per labeller and condition (grid on/off,
auto-orientation on/off, as the UI reported them), optionally per period (hour or day).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from pickgrid.store.models import Event, Job, Label, PickResult, User

OPEN_INTERVAL_CAP = timedelta(
    minutes=10
)  # an interval with no `scan.left` counts at most this long
ACCURACY_LIMIT = math.radians(30.0)  # radians: the study's bar for an accurate placement


@dataclass
class _Interval:
    user_id: int
    scan_id: int
    start: datetime
    end: datetime
    condition: tuple[bool, bool]


@dataclass
class _Tally:
    seconds: float = 0.0
    annotations: int = 0
    successful: int = 0
    accurate: int = 0
    inaccurate: int = 0
    scans: set[int] = field(default_factory=set)


def _condition(tools: dict[str, Any]) -> tuple[bool, bool]:
    return bool(tools.get("grid")), bool(tools.get("orient") or tools.get("auto_orientation"))


def screen_intervals(events: list[Event]) -> list[_Interval]:
    """Shown->left intervals per (labeller, scan) from events sorted by time."""
    intervals: list[_Interval] = []
    open_at: dict[tuple[int, int], tuple[datetime, tuple[bool, bool]]] = {}
    last_seen: dict[tuple[int, int], datetime] = {}
    tools_now: dict[int, tuple[bool, bool]] = {}
    for event in events:
        if event.user_id is None:
            continue
        if event.type == "tools":
            tools_now[event.user_id] = _condition(event.payload.get("tools") or {})
        if event.scan_id is None:
            continue
        key = (event.user_id, event.scan_id)
        last_seen[key] = event.at
        if event.type == "scan.shown":
            if key in open_at:  # shown again without leaving: close the earlier interval here
                start, cond = open_at.pop(key)
                intervals.append(_Interval(*key, start, event.at, cond))
            tools = event.payload.get("tools") or {}
            cond = _condition(tools) if tools else tools_now.get(event.user_id, (False, False))
            tools_now[event.user_id] = cond
            open_at[key] = (event.at, cond)
        elif event.type == "scan.left" and key in open_at:
            start, cond = open_at.pop(key)
            intervals.append(_Interval(*key, start, event.at, cond))
    for key, (start, cond) in open_at.items():
        intervals.append(
            _Interval(*key, start, min(last_seen[key], start + OPEN_INTERVAL_CAP), cond)
        )
    return intervals


def period_of(moment: datetime, bucket: str | None) -> str:
    """The period label of `moment`: its minute, hour, day, or "all" (no bucket)."""
    if bucket == "minute":
        return moment.strftime("%Y-%m-%dT%H:%MZ")
    if bucket == "hour":
        return moment.strftime("%Y-%m-%dT%H:00Z")
    if bucket == "day":
        return moment.strftime("%Y-%m-%d")
    return "all"


def annotation_rates(
    session: Session,
    since: datetime | None = None,
    until: datetime | None = None,
    bucket: str | None = None,
) -> list[dict[str, Any]]:
    """One row per (labeller, condition, period) with minutes, counts and the three APM rates."""
    query = (
        select(Event)
        .where(Event.type.in_(("scan.shown", "scan.left", "tools")))
        .order_by(Event.at, Event.id)
    )
    if since is not None:
        query = query.where(Event.at >= since)
    if until is not None:
        query = query.where(Event.at <= until)
    intervals = screen_intervals(list(session.scalars(query)))
    tallies: dict[tuple[int, tuple[bool, bool], str], _Tally] = defaultdict(_Tally)
    last_interval: dict[tuple[int, int], _Interval] = {}
    for interval in intervals:
        key = (interval.user_id, interval.condition, period_of(interval.start, bucket))
        tallies[key].seconds += max((interval.end - interval.start).total_seconds(), 0.0)
        tallies[key].scans.add(interval.scan_id)
        pair = (interval.user_id, interval.scan_id)
        if pair not in last_interval or interval.start > last_interval[pair].start:
            last_interval[pair] = interval
    _count_outcomes(session, last_interval, tallies, bucket)
    names = {row.id: row.name for row in session.execute(select(User.id, User.name))}
    return [
        _row(names.get(user_id, str(user_id)), cond, period, tally)
        for (user_id, cond, period), tally in sorted(
            tallies.items(), key=lambda kv: (kv[0][2], kv[0][0])
        )
    ]


def _count_outcomes(
    session: Session,
    last_interval: dict[tuple[int, int], _Interval],
    tallies: dict[tuple[int, tuple[bool, bool], str], _Tally],
    bucket: str | None,
) -> None:
    scan_ids = {scan_id for _, scan_id in last_interval}
    if not scan_ids:
        return
    rows = session.execute(
        select(Label.id, Label.scan_id, Label.created_by, PickResult.success, PickResult.extra)
        .join(Job, Job.scan_id == Label.scan_id)
        .outerjoin(PickResult, (PickResult.label_id == Label.id) & (PickResult.job_id == Job.id))
        .where(Label.scan_id.in_(scan_ids), Label.status == "accepted", Label.kind == "pick")
    ).all()
    for _label_id, scan_id, created_by, success, extra in rows:
        interval = None if created_by is None else last_interval.get((created_by, scan_id))
        if interval is None:
            continue
        tally = tallies[(interval.user_id, interval.condition, period_of(interval.start, bucket))]
        tally.annotations += 1
        if not success:
            continue
        tally.successful += 1
        error = (extra or {}).get("orientation_error")
        if error is not None:
            if abs(float(error)) <= ACCURACY_LIMIT:
                tally.accurate += 1
            else:
                tally.inaccurate += 1


def _row(name: str, cond: tuple[bool, bool], period: str, tally: _Tally) -> dict[str, Any]:
    minutes = tally.seconds / 60.0

    def rate(count: int) -> float | None:
        return round(count / minutes, 3) if minutes > 0 else None

    return {
        "labeller": name,
        "grid": cond[0],
        "orient": cond[1],
        "period": period,
        "minutes": round(minutes, 4),
        "seconds": round(tally.seconds, 3),
        "scans": len(tally.scans),
        "annotations": tally.annotations,
        "successful": tally.successful,
        "accurate": tally.accurate,
        "inaccurate": tally.inaccurate,
        "successful_apm": rate(tally.successful),
        "accurate_apm": rate(tally.accurate),
        "inaccurate_apm": rate(tally.inaccurate),
    }
