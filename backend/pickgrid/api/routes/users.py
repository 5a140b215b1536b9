"""The signed-in user, their key map, and tokens (admin)."""

from __future__ import annotations

from fastapi import APIRouter

from pickgrid.api import schemas
from pickgrid.api.deps import Admin, CurrentUser, SessionDep
from pickgrid.api.errors import InvalidRequest
from pickgrid.store import users
from pickgrid.store.models import User

router = APIRouter(prefix="/api", tags=["users"])


def _me(user: User) -> schemas.MeOut:
    return schemas.MeOut(id=user.id, name=user.name, role=user.role, keymap=user.keymap)


@router.get("/me", response_model=schemas.MeOut)
def me(user: CurrentUser) -> schemas.MeOut:
    return _me(user)


@router.put("/me/keymap", response_model=schemas.MeOut)
def put_keymap(session: SessionDep, user: CurrentUser, body: schemas.KeymapIn) -> schemas.MeOut:
    """Save this user's remapped keys (action -> key)."""
    keys = [key for key in body.keymap.values() if key]
    duplicates = sorted({key for key in keys if keys.count(key) > 1})
    if duplicates:
        raise InvalidRequest(f"keys bound to more than one action: {duplicates}")
    row = session.get(User, user.id)
    assert row is not None
    row.keymap = body.keymap
    session.commit()
    return _me(row)


@router.post("/tokens", status_code=201, response_model=schemas.TokenOut)
def create_token(session: SessionDep, _admin: Admin, body: schemas.TokenIn) -> schemas.TokenOut:
    """Create a user with a role and return its token (shown only once)."""
    user, token = users.create_user(session, body.name, body.role, worker=body.worker)
    session.commit()
    return schemas.TokenOut(
        id=user.id, name=user.name, role=user.role, token=token, worker=user.worker
    )
