"""The worker's view of a job: the contract's `Job`, read back from the server's JSON.

A malformed pick or place does not refuse the whole job: it is kept as an `InvalidTarget` carrying
what is wrong, reported as not attempted, and the arm never moves for it; the other picks go on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError, ValidationInfo, field_validator

from pickgrid import contract


class InvalidTarget(BaseModel):
    """A pick or place of a job that cannot be carried out as given; `error` says why."""

    label_id: int | None = None
    error: str


Target = contract.JobTarget | InvalidTarget


def _target(item: Any, what: str) -> Target:
    if isinstance(item, contract.JobTarget | InvalidTarget):
        return item
    try:
        return contract.JobTarget.model_validate(item)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"]) or "value"
        label_id = item.get("label_id") if isinstance(item, dict) else None
        return InvalidTarget(
            label_id=label_id if isinstance(label_id, int) else None,
            error=f"{what} {where}: {first['msg']}, got {item!r}",
        )


class Job(contract.Job):
    """A claimed job: `picks` and `places` hold a JobTarget each, or an InvalidTarget."""

    picks: list[Target]  # type: ignore[assignment]
    places: list[Target] = []  # type: ignore[assignment]

    @field_validator("picks", "places", mode="before")
    @classmethod
    def _each_target(cls, items: Any, info: ValidationInfo) -> Any:
        if not isinstance(items, list):
            return items
        what = "pick" if info.field_name == "picks" else "place"
        return [_target(item, what) for item in items]


@dataclass(frozen=True)
class Place:
    """Where a pick goes: [x, y, z] metres in the robot base frame, and the yaw (radians) at release."""

    position: Any
    yaw: float | None
