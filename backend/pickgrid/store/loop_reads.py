"""Single reads on the event loop itself, on PostgreSQL: a few psycopg `AsyncConnection`s.

The request gate looks up the bearer token of every request with a body (api/limits.py) before it
reads a byte of that body, so the lookup cannot wait for the route's own worker thread. Handed to a
worker thread of its own (`anyio.to_thread`), the lookup cost the API process two thread hand-overs
(futex wake-ups, the loop's wake-up pipe, the GIL passed back and forth): more CPU than the query.
Here it is sent on a connection the event loop waits on like any socket: no thread, no hand-over.

`LoopReader.rows` runs a `store.direct.Direct` statement (compiled by SQLAlchemy for the engine's
dialect, its parameters and columns converted by SQLAlchemy's type processors, exactly as on the
engine's own connections) in autocommit: one round trip. At most `size` reads run at once (the rest
wait for a connection); every connection opened is kept. A connection found dead (the database
restarted) is dropped with every idle one, and the read runs once more on a new one. Only for
reads: a write must not be sent twice. Every read of one `LoopReader` must run on one event loop.
"""

from __future__ import annotations

import asyncio
from typing import Any

from sqlalchemy import Engine

from pickgrid.store.direct import Direct

LOOP_READER_SIZE = 4  # connections (and reads at once) per process; a lookup takes ~0.3 ms


class LoopReader:
    """A small pool of autocommit `psycopg.AsyncConnection`s to the database of a PostgreSQL
    `engine`, opened as the engine opens its own (same arguments, same adapters)."""

    def __init__(self, engine: Engine, size: int = LOOP_READER_SIZE) -> None:
        if engine.dialect.name != "postgresql" or engine.dialect.driver != "psycopg":
            raise ValueError("LoopReader reads PostgreSQL through psycopg only")
        self.dialect = engine.dialect
        self._args, self._kwargs = engine.dialect.create_connect_args(engine.url)
        self._size = size
        self._idle: list[Any] = []  # psycopg.AsyncConnection, each idle in autocommit
        self._slots: asyncio.Semaphore | None = None  # made on the loop that first reads

    async def rows(self, statement: Direct, **params: Any) -> list[dict[str, Any]]:
        """`statement`'s rows as dicts by column key (see `Direct.rows`), read on this loop."""
        if self._slots is None:
            self._slots = asyncio.Semaphore(self._size)
        async with self._slots:
            for attempt in range(2):
                connection = self._idle.pop() if self._idle else await self._connect()
                try:
                    rows = await statement.rows_async(connection, self.dialect, **params)
                except BaseException as error:
                    if _idle_after(connection, error):  # the statement was refused: no harm
                        self._idle.append(connection)
                        raise
                    lost = _lost(connection, error)
                    await connection.close()  # in an unknown state (cancelled?): never reused
                    if attempt or not lost:
                        raise
                    await self._drop_idle()  # gone with the server, most likely
                    continue
                self._idle.append(connection)
                return rows
        raise AssertionError("unreachable")

    async def close(self) -> None:
        await self._drop_idle()

    async def _connect(self) -> Any:
        import psycopg

        return await psycopg.AsyncConnection.connect(*self._args, **self._kwargs, autocommit=True)

    async def _drop_idle(self) -> None:
        idle, self._idle = self._idle, []
        for connection in idle:
            await connection.close()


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
