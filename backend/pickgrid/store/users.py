"""Users and their bearer tokens (stored as SHA-256, never in clear)."""

from __future__ import annotations

import hashlib
import hmac
import secrets

from sqlalchemy import select
from sqlalchemy.orm import Session

from pickgrid.store.errors import Conflict, Invalid
from pickgrid.store.models import Role, User

ADMIN_NAME = "admin"


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def new_token() -> str:
    return "pg_" + secrets.token_urlsafe(24)


def create_user(
    session: Session, name: str, role: str, token: str | None = None
) -> tuple[User, str]:
    """Create a user with `role`; return it with its clear token (shown once)."""
    if role not in Role.__members__:
        raise Invalid(f"role must be one of {sorted(Role.__members__)}, got {role!r}")
    if session.scalar(select(User).where(User.name == name)) is not None:
        raise Conflict(f"a user named {name!r} already exists")
    token = token or new_token()
    user = User(name=name, role=role, token_hash=hash_token(token))
    session.add(user)
    session.flush()
    return user, token


def user_for_token(session: Session, token: str) -> User | None:
    user = session.scalar(
        select(User).where(User.token_hash == hash_token(token), User.active.is_(True))
    )
    if user is not None and hmac.compare_digest(user.token_hash, hash_token(token)):
        return user
    return None


def ensure_admin(session: Session, token: str) -> User:
    """Make sure the configured admin token maps to the admin user (rotating the stored hash)."""
    user = session.scalar(select(User).where(User.name == ADMIN_NAME))
    if user is None:
        user, _ = create_user(session, ADMIN_NAME, Role.admin.value, token)
    elif user.token_hash != hash_token(token):
        user.token_hash = hash_token(token)
        user.role = Role.admin.value
    return user
