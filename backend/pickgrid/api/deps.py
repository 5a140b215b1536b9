"""Request dependencies: the database session, the signed-in user and role checks."""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated

import anyio
from fastapi import Depends, HTTPException, Path, Request, WebSocket
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from pickgrid.api.broadcast import Hub
from pickgrid.api.caches import ObjectModels
from pickgrid.api.limits import AUTHENTICATED, TokenCache, owner_of_token
from pickgrid.api.scan_data import ScanImages
from pickgrid.config import Settings
from pickgrid.store.blobs import BlobStore
from pickgrid.store.db import reads_inline
from pickgrid.store.loop_db import LoopDatabase
from pickgrid.store.models import Role, User
from pickgrid.store.users import user_for_token

if TYPE_CHECKING:
    from pickgrid.api.compute import ComputePool
    from pickgrid.api.repeat_runner import RepeatRunner

IdPath = Annotated[int, Path(ge=1, le=2**31 - 1, description="a row id")]

bearer = HTTPBearer(auto_error=False, description="a pickgrid token (`pickgrid token create`)")


@dataclass
class AppState:
    """Everything the routes share, built once by create_app."""

    settings: Settings
    sessions: sessionmaker[Session]
    blobs: BlobStore
    hub: Hub
    images: ScanImages
    models: ObjectModels
    reader: Engine  # single reads outside a transaction (autocommit on PostgreSQL, store.db.reader)
    engine: (
        Engine  # the sessions' engine: the single-label routes write on a plain connection of it
    )
    # PostgreSQL: single statements on the event loop itself (store.loop_db: token lookups,
    # label clicks, the label list); None on SQLite
    loop_db: LoopDatabase | None = None
    repeat: RepeatRunner | None = None  # background repeat suggestions (set by create_app)
    compute: ComputePool | None = None  # grid suggestions in worker processes (set by create_app)
    tokens: TokenCache = field(default_factory=TokenCache)  # PostgreSQL: users of recent tokens


async def get_state(request: Request) -> AppState:
    """(async: no I/O, so FastAPI need not hand it to a worker thread)"""
    return request.app.state.pickgrid


async def get_session(request: Request) -> AsyncIterator[Session]:
    """A session per request; routes commit what they change, anything else rolls back.

    (async: making a session does no I/O, and closing one does only while it holds a PostgreSQL
    connection, i.e. when the route did not commit; then it goes to a worker thread. A sync
    dependency would cost two thread hops per request. The state is read from the request, not
    through `get_state`: every sub-dependency FastAPI solves costs CPU on every request.)
    """
    session = request.app.state.pickgrid.sessions()
    try:
        yield session
    finally:
        if session.in_transaction() and not _local(session):
            await anyio.to_thread.run_sync(session.close)  # rolls back and returns the connection
        else:
            session.close()  # SQLite rolls back in microseconds, without any I/O wait


def _local(session: Session) -> bool:
    return reads_inline(session.get_bind())


StateDep = Annotated[AppState, Depends(get_state)]
SessionDep = Annotated[Session, Depends(get_session)]


async def get_current_user(
    request: Request,
    session: SessionDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> User:
    token = _bearer_token(credentials)
    known = request.scope.get(AUTHENTICATED)
    if known is not None and known[0] == token and not known[2]:
        # RequestLimits looked this token up a moment ago: adopt its detached row, no query (a
        # user from its token cache is not trusted here: looked up below)
        session.add(known[1])
        return known[1]
    if _local(session):  # an indexed SQLite read: cheaper here than a thread hop
        return _known(user_for_token(session, token))
    user = _known(await owner_of_token(request.app.state.pickgrid, token))  # on the loop
    session.add(user)  # adopted detached, as above: no query
    return user


def _bearer_token(credentials: HTTPAuthorizationCredentials | None) -> str:
    """The request's bearer token; 401 when there is none."""
    if credentials is None or credentials.scheme.lower() != "bearer" or not credentials.credentials:
        raise HTTPException(401, "missing bearer token", headers={"WWW-Authenticate": "Bearer"})
    return credentials.credentials


def _known(user: User | None) -> User:
    if user is None:
        raise HTTPException(401, "unknown token", headers={"WWW-Authenticate": "Bearer"})
    return user


def _check_role(user: User, allowed: set[str]) -> User:
    if user.role not in allowed:
        raise HTTPException(
            403, f"role {user.role!r} may not do this; needs one of {sorted(allowed)}"
        )
    return user


CurrentUser = Annotated[User, Depends(get_current_user)]


def require(*roles: Role) -> Callable[..., Awaitable[User]]:
    """A dependency that lets through users with one of `roles` (admin always)."""
    allowed = {role.value for role in roles} | {Role.admin.value}

    async def check(
        request: Request,
        session: SessionDep,
        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
    ) -> User:
        # get_current_user called, not depended on: one sub-dependency less to solve per request
        return _check_role(await get_current_user(request, session, credentials), allowed)

    return check


def require_detached(*roles: Role, cached: bool = False) -> Callable[..., Awaitable[User]]:
    """Like `require`, for routes that open their own session in their worker thread (the label
    routes' hot path): the user comes back detached, in no session, and no request session is made.
    FastAPI solves one dependency instead of three (the session's async generator, its exit stack
    and the adoption of the user into it cost more than the route's own statements).

    `cached`: the route may get the user from the request gate's token cache (api/limits.py), not
    looked up for this request; only for routes whose statement checks the token again (the label
    clicks, store/labels_one_trip.py) and that call `recheck` before anything else runs."""
    allowed = {role.value for role in roles} | {Role.admin.value}

    async def check(
        request: Request,
        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
    ) -> User:
        token = _bearer_token(credentials)
        known = request.scope.get(AUTHENTICATED)
        if known is not None and known[0] == token and (cached or not known[2]):
            user: User | None = known[1]  # RequestLimits looked it up a moment ago (or cached it)
        else:  # a GET: looked up here, as RequestLimits does
            user = await owner_of_token(request.app.state.pickgrid, token)
        return _check_role(_known(user), allowed)

    return check


async def recheck(request: Request, user: User, *roles: Role) -> User:
    """The user of the request's token looked up now (not from the token cache): before a label
    click's general path, which runs when its one statement (the one that checks the token
    again) changed nothing, so a revoked token is refused (401) and a changed role checked (403)."""
    token = _bearer_token(await bearer(request))
    fresh = _known(await owner_of_token(request.app.state.pickgrid, token))
    return _check_role(fresh, {role.value for role in roles} | {Role.admin.value})


Labeller = Annotated[User, Depends(require(Role.labeller))]
# the label clicks: the user may come from the token cache (their statement checks the token)
LabellerClick = Annotated[User, Depends(require_detached(Role.labeller, cached=True))]
Robot = Annotated[User, Depends(require(Role.robot))]
Admin = Annotated[User, Depends(require())]
AnyRole = Annotated[User, Depends(require(Role.labeller, Role.robot))]
AnyRoleDetached = Annotated[User, Depends(require_detached(Role.labeller, Role.robot))]


def websocket_user(websocket: WebSocket, token: str | None) -> User | None:
    state: AppState = websocket.app.state.pickgrid
    if not token:
        return None
    with state.sessions() as session:
        user = user_for_token(session, token)
        if user is not None:
            session.expunge(user)
        return user
