"""Robot workers as the server sees them: their names, and a halt an operator clears (admin)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path
from sqlalchemy import select

from pickgrid.api import schemas
from pickgrid.api.deps import Admin, Robot, SessionDep
from pickgrid.store import users
from pickgrid.store.models import Role, User

router = APIRouter(prefix="/api/workers", tags=["workers"])

WorkerName = Annotated[str, Path(min_length=1, max_length=120)]


def _out(user: User) -> schemas.WorkerOut:
    return schemas.WorkerOut(id=user.id, name=user.name, worker=user.worker, halted=user.halted)


@router.get("", response_model=list[schemas.WorkerOut])
def list_workers(session: SessionDep, _admin: Admin) -> list[schemas.WorkerOut]:
    """Every robot token, with its worker name and why it is halted (if it is)."""
    rows = session.scalars(select(User).where(User.role == Role.robot.value).order_by(User.id))
    return [_out(user) for user in rows]


@router.get("/me", response_model=schemas.WorkerOut)
def me(robot: Robot) -> schemas.WorkerOut:
    """The calling token's worker state: a halted worker polls this until an operator clears it."""
    return _out(robot)


@router.post("/{name}/clear", response_model=schemas.WorkerOut)
def clear(session: SessionDep, _admin: Admin, name: WorkerName) -> schemas.WorkerOut:
    """The operator has seen to the cell (e.g. taken the held product): the worker may claim again."""
    user = users.worker_user(session, name)
    users.clear_halt(user)
    session.commit()
    return _out(user)
