"""The gate in front of every HTTP request: authenticate before any body byte is read, then meter it.

`RequestLimits` is a pure ASGI middleware, so nothing is buffered or spooled before it decides:

1. A NUL character in the path or query (`%00`) is a 422: PostgreSQL cannot hold one in text.
2. A request that may carry a body (POST, PUT, PATCH, DELETE) under `/api/` must present a known
   bearer token first: 401 without reading a byte of the body (the role is checked later, by the
   route's dependency, which reuses the user found here rather than looking the token up again).
   On PostgreSQL a token let in lately is taken from the process's `TokenCache` without a lookup;
   then only the label clicks, whose statement checks the token again, use that user, and every
   other route looks the token up itself (a revoked token still cached gets its 401 there, after
   the body was read).
   `GET /api/health` and the UI's pages need no token.
3. Bodies are counted while they stream in, 413 past a limit (a `Content-Length` over it is refused
   before reading): JSON and other bodies up to `max_json_bytes` (then checked by
   `jsonsafe.check` and parsed strictly: NaN, Infinity, 1e400, huge integers, deep nesting and NUL
   are a 422 here, once for every route); multipart bodies part by part, each at most
   `max_upload_bytes` (plus its part headers), and at most `max_form_parts` parts.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import anyio
from fastapi import HTTPException
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from pickgrid.api import jsonsafe
from pickgrid.store.db import reads_inline
from pickgrid.store.models import User
from pickgrid.store.users import detached_copy, hash_token, token_owner, token_owner_on_loop

if TYPE_CHECKING:
    from pickgrid.api.deps import AppState

logger = logging.getLogger(__name__)

BODY_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
PUBLIC_PATHS = frozenset({"/api/health"})
PART_HEADER_ALLOWANCE = 16 * 1024  # bytes of part headers allowed on top of a file's size
AUTHENTICATED = "pickgrid.authenticated"  # scope key: (token, its detached User, from the cache?)
TOKEN_CACHE_SIZE = 4096  # tokens remembered per API process (PostgreSQL)


class BodyTooLarge(HTTPException):
    """Raised from `receive` while the app reads the body; FastAPI answers it as a 413."""

    def __init__(self, detail: str) -> None:
        super().__init__(413, detail, headers={"Connection": "close"})


class PartMeter:
    """Counts the bytes of each part of a multipart body as it streams, without parsing it.

    A part is everything between two delimiters (`\\r\\n--boundary`); raise BodyTooLarge as soon as
    one part exceeds `part_limit` bytes or the body has more than `max_parts` parts.
    """

    def __init__(self, boundary: bytes, part_limit: int, max_parts: int) -> None:
        self.delimiter = b"\r\n--" + boundary
        self.part_limit = part_limit
        self.max_parts = max_parts
        self.tail = b"\r\n"  # the first delimiter has no line break before it
        self.current = 0  # bytes of the current part counted so far
        self.parts = 0

    def feed(self, chunk: bytes) -> None:
        data = self.tail + chunk
        position = 0
        while (found := data.find(self.delimiter, position)) != -1:
            self._count(found - position)
            self.current = 0
            self.parts += 1
            if self.parts > self.max_parts + 1:  # n parts have n + 1 delimiters
                raise BodyTooLarge(f"a form may have at most {self.max_parts} parts")
            position = found + len(self.delimiter)
        keep = min(len(data) - position, len(self.delimiter) - 1)
        self._count(len(data) - position - keep)
        self.tail = data[len(data) - keep :]

    def _count(self, n: int) -> None:
        self.current += n
        if self.current > self.part_limit:
            limit = self.part_limit - PART_HEADER_ALLOWANCE
            raise BodyTooLarge(f"an uploaded file is larger than {limit} bytes")


def _reply(status: int, detail: str, headers: dict[str, str] | None = None) -> JSONResponse:
    """A refusal sent before the body was read: the connection closes, so the rest is never read."""
    return JSONResponse(
        {"detail": detail}, status_code=status, headers={**(headers or {}), "Connection": "close"}
    )


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return value.decode("latin-1")
    return None


class RequestLimits:
    """ASGI middleware; see the module docstring. Settings are read from the app's state."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        query: bytes = scope.get("query_string", b"")
        if (
            b"%00" in query
            or "\x00" in scope.get("path", "")
            or b"%00" in scope.get("raw_path", b"")
        ):
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 4422})
                return
            await _reply(422, "the address may not contain NUL characters (%00)")(
                scope, receive, send
            )
            return
        if scope["type"] == "websocket" or scope["method"] not in BODY_METHODS:
            await self.app(scope, receive, send)
            return
        path: str = scope["path"]
        if path.startswith("/api/") and path not in PUBLIC_PATHS:
            refusal = await self._authenticate(scope)
            if refusal is not None:
                await refusal(scope, receive, send)
                return
        await self._metered(scope, receive, send)

    async def _authenticate(self, scope: Scope) -> JSONResponse | None:
        challenge = {"WWW-Authenticate": "Bearer"}
        scheme, _, token = (_header(scope, b"authorization") or "").partition(" ")
        token = token.strip()
        if scheme.lower() != "bearer" or not token:
            return _reply(401, "missing bearer token", challenge)
        if "\x00" in token:
            return _reply(401, "unknown token", challenge)
        user, cached = await owner_of_token_cached(scope["app"].state.pickgrid, token)
        if user is None:
            return _reply(401, "unknown token", challenge)
        scope[AUTHENTICATED] = (token, user, cached)  # deps.get_current_user takes it from here
        return None

    async def _metered(self, scope: Scope, receive: Receive, send: Send) -> None:
        settings = scope["app"].state.pickgrid.settings
        raw_type = _header(scope, b"content-type") or ""
        content_type = raw_type.lower()
        length = _content_length(scope)
        if content_type.startswith("multipart/form-data"):
            boundary = _boundary(raw_type)  # case matters: it is matched byte for byte
            part_limit = settings.max_upload_bytes + PART_HEADER_ALLOWANCE
            total = (settings.max_form_parts + 1) * part_limit
            if length is not None and length > total:
                await _reply(413, f"the form is larger than {total} bytes")(scope, receive, send)
                return
            if boundary is None:
                await _reply(400, "multipart body without a boundary")(scope, receive, send)
                return
            meter = PartMeter(boundary, part_limit, settings.max_form_parts)
            await self.app(scope, _multipart_receive(receive, meter), send)
            return
        limit = settings.max_json_bytes
        if length is not None and length > limit:
            await _reply(413, f"the request body is larger than {limit} bytes")(
                scope, receive, send
            )
            return
        try:
            body = await _read_body(receive, limit)
        except BodyTooLarge as exc:
            await _reply(413, exc.detail)(scope, receive, send)
            return
        if body is None:
            return  # the client went away
        if body and ("json" in content_type or not content_type):
            try:
                jsonsafe.loads(body)
            except jsonsafe.UnsafeJSON as exc:
                await _reply(422, f"body: {exc}")(scope, receive, send)
                return
            except ValueError:  # malformed JSON: FastAPI answers it with its own 422
                pass
        await self.app(scope, _replay(body, receive), send)


class TokenCache:
    """The users of the tokens this process let in lately (PostgreSQL), by token hash: a hit saves
    the request gate its lookup, a statement of the database's for every click.

    Only for routes whose own statement checks the token again, atomically with the change
    (`store.labels_one_trip`: the user row still active, with that token and role; the label
    clicks): a revoked token's click changes nothing from the moment the revocation committed, in
    every process, and its general path, which runs when the statement changed nothing, looks the
    token up afresh (401). Every other route looks the token up itself (`deps`): a cached user is
    never trusted there. Every lookup refreshes or evicts its entry; at most `size` entries, the
    oldest dropped first."""

    def __init__(self, size: int = TOKEN_CACHE_SIZE) -> None:
        self._size = size
        self._users: dict[str, User] = {}

    def get(self, token: str) -> User | None:
        return self._users.get(hash_token(token))

    def put(self, token: str, user: User | None) -> None:
        key = hash_token(token)
        if user is not None and _same_row(self._users.get(key), user):
            return  # unchanged: no copy (making one costs ~50 us, more than the lookup's reply)
        self._users.pop(key, None)
        if user is None:
            return
        if len(self._users) >= self._size:
            del self._users[next(iter(self._users))]
        self._users[key] = detached_copy(user)  # the caller's own may join a session

    def __len__(self) -> int:
        return len(self._users)


def _same_row(cached: User | None, user: User) -> bool:
    if cached is None:
        return False
    return all(
        getattr(cached, column.key) == getattr(user, column.key) for column in User.__table__.c
    )


async def owner_of_token(state: AppState, token: str) -> User | None:
    """The active user of `token` (detached), looked up without blocking the event loop: on
    PostgreSQL on the loop's own connections (store/loop_db.py: no thread hand-over; the token
    cache refreshed), on SQLite inline (an indexed local read, cheaper than a hand-over); in a
    worker thread otherwise."""
    if state.loop_db is not None:
        user = await token_owner_on_loop(state.loop_db, token)
        state.tokens.put(token, user)
        return user
    if reads_inline(state.reader):
        return token_owner(state.reader, token)
    return await anyio.to_thread.run_sync(token_owner, state.reader, token)


async def owner_of_token_cached(state: AppState, token: str) -> tuple[User | None, bool]:
    """`owner_of_token`, or on PostgreSQL the user the token cache holds for it; and whether it
    came from the cache (then only a route that checks the token again may trust it)."""
    if state.loop_db is not None:
        user = state.tokens.get(token)
        if user is not None:
            return user, True
    return await owner_of_token(state, token), False


def _content_length(scope: Scope) -> int | None:
    value = _header(scope, b"content-length")
    if value is None or not (value.isascii() and value.isdigit()):
        return None  # absent or malformed: the body is counted as it streams anyway
    return int(value)


def _boundary(content_type: str) -> bytes | None:
    for param in content_type.split(";")[1:]:
        key, _, value = param.strip().partition("=")
        if key.lower() == "boundary" and value:
            return value.strip('"').encode("latin-1")
    return None


async def _read_body(receive: Receive, limit: int) -> bytes | None:
    """The whole body (at most `limit` bytes, else BodyTooLarge); None when the client left."""
    chunks: list[bytes] = []
    size = 0
    while True:
        message = await receive()
        if message["type"] != "http.request":
            return None
        chunk = message.get("body", b"")
        size += len(chunk)
        if size > limit:
            raise BodyTooLarge(f"the request body is larger than {limit} bytes")
        chunks.append(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks)


def _replay(body: bytes, receive: Receive) -> Receive:
    sent = False

    async def replay() -> Message:
        nonlocal sent
        if sent:
            return await receive()
        sent = True
        return {"type": "http.request", "body": body, "more_body": False}

    return replay


def _multipart_receive(receive: Receive, meter: PartMeter) -> Receive:
    async def metered() -> Message:
        message = await receive()
        if message["type"] == "http.request":
            meter.feed(message.get("body", b""))
        return message

    return metered
