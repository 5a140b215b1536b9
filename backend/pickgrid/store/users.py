"""Users and their bearer tokens (stored as SHA-256, never in clear), robot tokens' worker names.

A robot token may belong to one cell or worker name (`User.worker`, unique): it then acts under that
name only. A token without one (admin tokens, robot tokens made before names existed) acts under
the name given in each request; its leases are still its own (store/jobs checks the token too).
A worker can be halted (`User.halted`: why) - it claims nothing until an admin clears it.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from typing import TYPE_CHECKING, Any

from sqlalchemy import Engine, bindparam, select
from sqlalchemy.orm import Session, make_transient_to_detached

from pickgrid.store.db import read
from pickgrid.store.direct import Direct
from pickgrid.store.errors import Conflict, Forbidden, Invalid, NotFound
from pickgrid.store.models import Role, User

if TYPE_CHECKING:
    from pickgrid.store.loop_db import LoopDatabase

ADMIN_NAME = "admin"


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def new_token() -> str:
    return "pg_" + secrets.token_urlsafe(24)


def create_user(
    session: Session, name: str, role: str, token: str | None = None, worker: str | None = None
) -> tuple[User, str]:
    """Create a user with `role` (a robot: optionally bound to `worker`); return it with its token."""
    if role not in Role.__members__:
        raise Invalid(f"role must be one of {sorted(Role.__members__)}, got {role!r}")
    if worker is not None and role != Role.robot.value:
        raise Invalid(f"only robot tokens belong to a worker name, not {role!r} tokens")
    if session.scalar(select(User).where(User.name == name)) is not None:
        raise Conflict(f"a user named {name!r} already exists")
    if worker is not None and session.scalar(select(User).where(User.worker == worker)):
        raise Conflict(f"worker {worker!r} already has a token")
    token = token or new_token()
    user = User(name=name, role=role, token_hash=hash_token(token), worker=worker)
    session.add(user)
    session.flush()
    return user, token


# Built once: every request with a token runs it, and building the statement anew costs more
# CPU than running it (SQLAlchemy derives its cache key from the statement each time).
_USER_BY_TOKEN = select(User).where(
    User.token_hash == bindparam("token_hash"), User.active.is_(True)
)


def user_for_token(session: Session, token: str) -> User | None:
    token_hash = hash_token(token)
    user = session.scalar(_USER_BY_TOKEN, {"token_hash": token_hash})
    if user is not None and hmac.compare_digest(user.token_hash, token_hash):
        return user
    return None


_TOKEN_OWNER = Direct(  # on the driver's cursor (store/direct.py): one per request with a body
    select(User.__table__).where(
        User.__table__.c.token_hash == bindparam("token_hash"), User.__table__.c.active.is_(True)
    ),
    write=False,
)


def token_owner(engine: Engine, token: str) -> User | None:
    """The active user of `token` as a detached row (in no session; `Session.add` adopts it
    without a query). Read on a bare connection of `engine` (a `store.db.reader`), without a
    session or the ORM's loading: the request gate runs this before every request with a body."""
    token_hash = hash_token(token)
    rows = read(engine, lambda connection: _TOKEN_OWNER.rows(connection, token_hash=token_hash))
    return _owner(rows, token_hash)


async def token_owner_on_loop(reader: LoopDatabase, token: str) -> User | None:
    """`token_owner`, read on the event loop (PostgreSQL, store/loop_db.py): no thread."""
    token_hash = hash_token(token)
    return _owner(await reader.rows(_TOKEN_OWNER, token_hash=token_hash), token_hash)


def detached_copy(user: User) -> User:
    """Another detached instance of `user`'s row (its loaded columns), in no session: one that
    many requests may read at once while each adopts its own."""
    columns = {column.key: getattr(user, column.key) for column in User.__table__.c}
    copy = User(**columns)
    make_transient_to_detached(copy)
    return copy


def _owner(rows: list[dict[str, Any]], token_hash: str) -> User | None:
    if not rows or not hmac.compare_digest(rows[0]["token_hash"], token_hash):
        return None
    (row,) = rows
    user = User(**row)
    make_transient_to_detached(user)  # as if loaded: no pending changes, an identity key
    return user


def ensure_admin(session: Session, token: str) -> User:
    """Make sure the configured admin token maps to the admin user (rotating the stored hash)."""
    user = session.scalar(select(User).where(User.name == ADMIN_NAME))
    if user is None:
        user, _ = create_user(session, ADMIN_NAME, Role.admin.value, token)
    elif user.token_hash != hash_token(token):
        user.token_hash = hash_token(token)
        user.role = Role.admin.value
    return user


def acting_worker(session: Session, user: User | None, claimed: str) -> str:
    """The worker name `user`'s token acts under: its own, or (without one) the one it `claimed`.

    Forbidden when the token belongs to another name, or when it names a worker another token
    belongs to.
    """
    if user is None:
        return claimed
    if user.worker is not None:
        if claimed != user.worker:
            raise Forbidden(f"this token belongs to worker {user.worker!r}, not {claimed!r}")
        return claimed
    owner = session.scalar(select(User.id).where(User.worker == claimed))
    if owner is not None and owner != user.id:
        raise Forbidden(f"worker name {claimed!r} belongs to another token")
    return claimed


def worker_user(session: Session, worker: str) -> User:
    """The robot token bound to `worker`, else the user of that name."""
    user = session.scalar(select(User).where(User.worker == worker))
    user = user or session.scalar(select(User).where(User.name == worker))
    if user is None:
        raise NotFound(f"no worker or token named {worker!r}")
    return user


def halt(user: User, reason: str) -> None:
    """Stop `user` from claiming jobs until `clear_halt` (an operator has seen to the cell)."""
    user.halted = reason


def clear_halt(user: User) -> None:
    user.halted = None


def check_not_halted(user: User) -> None:
    if user.halted:
        name = user.worker or user.name
        raise Conflict(
            f"worker {name!r} is halted: {user.halted}; an admin clears it with "
            f"POST /api/workers/{name}/clear"
        )
