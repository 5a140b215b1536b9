"""Single statements on the event loop itself, on PostgreSQL: a few psycopg `AsyncConnection`s.

A statement handed to a worker thread (`anyio.to_thread`, or FastAPI running a sync route) costs
the API process two thread hand-overs (futex wake-ups, the loop's wake-up pipe, the GIL passed back
and forth): more CPU than a one-round-trip statement itself. Here it is sent on a connection the
event loop waits on like any socket: no thread, no hand-over. Its users: the request gate's token
lookup, which must answer before a byte of the body is read (api/limits.py), a labeller's click, one
statement (store/labels_one_trip.py), and the scan's label list (api/routes/labels.py).

A `store.direct.Direct` statement (compiled by SQLAlchemy for the engine's dialect, its parameters
and columns converted by SQLAlchemy's type processors, exactly as on the engine's own connections)
runs in autocommit: one round trip, its own transaction. At most `size` statements run at once (the
rest wait for a connection); every connection opened is kept. An idle connection whose socket
became readable (the server closed it: a restart, an idle timeout) is replaced before use, with no
round trip, as `store.db` does for its pools. `read` also runs once more on a new connection when
the one it used turns out dead; `write_alone` never sends a statement twice. Every statement of one
`LoopDatabase` must run on one event loop.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from typing import Any

from sqlalchemy import Engine

from pickgrid.store.db import server_spoke
from pickgrid.store.direct import Direct

LOOP_POOL_SIZE = 12  # connections (statements at once) per process: a write holds one through its
# commit's WAL flush (10-15 ms on a loaded machine), so 16 closed-loop labellers keep ~10 busy


class LoopDatabase:
    """A small pool of autocommit `psycopg.AsyncConnection`s to the database of a PostgreSQL
    `engine`, opened as the engine opens its own (same arguments, same adapters)."""

    def __init__(self, engine: Engine, size: int = LOOP_POOL_SIZE) -> None:
        if engine.dialect.name != "postgresql" or engine.dialect.driver != "psycopg":
            raise ValueError("LoopDatabase runs PostgreSQL through psycopg only")
        self.dialect = engine.dialect
        self.integrity_error: type[Exception] = engine.dialect.loaded_dbapi.IntegrityError
        self._args, self._kwargs = engine.dialect.create_connect_args(engine.url)
        self._size = size
        self._idle: list[Any] = []  # psycopg.AsyncConnection, each idle in autocommit
        self._slots: asyncio.Semaphore | None = None  # made on the loop of the first statement

    async def rows(self, statement: Direct, **params: Any) -> list[dict[str, Any]]:
        """A read's rows as dicts by column key (see `Direct.rows`); retried once on a new
        connection when the one it used was dead."""
        async with self._slot():
            for attempt in range(2):
                try:
                    return await self._run(statement, params)
                except _Lost:
                    if attempt:
                        raise
                    await self._drop_idle()  # gone with the server, most likely
        raise AssertionError("unreachable")

    async def tuples(self, statement: Direct, **params: Any) -> Sequence[Sequence[Any]]:
        """`rows` as tuples in the statement's column order (`Direct.tuples_async`)."""
        async with self._slot():
            for attempt in range(2):
                try:
                    return await self._run(statement, params, tuples=True)
                except _Lost:
                    if attempt:
                        raise
                    await self._drop_idle()
        raise AssertionError("unreachable")

    async def write_alone(self, statement: Direct, **params: Any) -> list[dict[str, Any]]:
        """A write (its own transaction: autocommit) and the rows it returns; sent once."""
        async with self._slot():
            try:
                return await self._run(statement, params)
            except _Lost as lost:
                assert lost.__cause__ is not None
                raise lost.__cause__ from None

    async def close(self) -> None:
        await self._drop_idle()

    def _slot(self) -> asyncio.Semaphore:
        if self._slots is None:
            self._slots = asyncio.Semaphore(self._size)
        return self._slots

    async def _run(self, statement: Direct, params: dict[str, Any], tuples: bool = False) -> Any:
        connection = await self._connection()
        try:
            if tuples:
                rows: Any = await statement.tuples_async(connection, self.dialect, **params)
            else:
                rows = await statement.rows_async(connection, self.dialect, **params)
        except BaseException as error:
            if _idle_after(connection, error):  # the server refused the statement: no harm
                self._idle.append(connection)
                raise
            lost = _lost(connection, error)
            await connection.close()  # in an unknown state (cancelled?): never reused
            if lost:
                raise _Lost(str(error)) from error
            raise
        self._idle.append(connection)
        return rows

    async def _connection(self) -> Any:
        while self._idle:
            connection = self._idle.pop()
            if not server_spoke(connection):
                return connection
            await connection.close()  # closed by the server while idle
        import psycopg

        return await psycopg.AsyncConnection.connect(*self._args, **self._kwargs, autocommit=True)

    async def _drop_idle(self) -> None:
        idle, self._idle = self._idle, []
        for connection in idle:
            await connection.close()


class _Lost(Exception):
    """The connection died under a statement (raised as the driver's OperationalError's cause)."""


def _idle_after(connection: Any, error: BaseException) -> bool:
    """Whether the connection is idle and usable after `error` (a statement the server refused)."""
    import psycopg

    return (
        isinstance(error, psycopg.Error)
        and not isinstance(error, psycopg.OperationalError)
        and not (connection.closed or connection.broken)
        and connection.info.transaction_status == psycopg.pq.TransactionStatus.IDLE
    )


def _lost(connection: Any, error: BaseException) -> bool:
    """Whether `error` says the connection is gone (rather than the statement being wrong)."""
    import psycopg

    return isinstance(error, psycopg.OperationalError) and bool(
        connection.closed or connection.broken
    )
