"""Engine and session factory for SQLite (the embedded default) and PostgreSQL.

SQLite allows one writer at a time. Left to itself, a writer that finds the database locked sleeps in
SQLite's busy handler (up to 100 ms a time) and retries, and under load the unlucky ones keep losing:
that was the one-second tail. So within a process every write transaction first takes the engine's
writer lock (threads queue on it and go in turn the moment it is free); the busy timeout only matters
for another process (the CLI). WAL lets readers run beside the writer, and `synchronous=FULL` syncs
the WAL at every commit, so that an acknowledged write survives a power cut too (`NORMAL` saved that
fsync, but a power cut could then lose the last acknowledged commits; the writer lock, not the
fsync, was what removed the one-second tail).

PostgreSQL connections are not pinged before each use (`pool_pre_ping` cost a round trip on every
checkout, two per request: the token lookup's and the route's). A pooled connection is instead
checked at checkout without any round trip: if its socket became readable while it sat idle, the
server sent something unasked, which for an idle connection is its closing (a restart,
`pg_terminate_backend`, an idle timeout), and only then is it pinged, and replaced when dead.
"""

from __future__ import annotations

import select
import sqlite3
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from sqlalchemy import Connection, Engine, create_engine, event, exc
from sqlalchemy.engine import make_url
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, sessionmaker

SQLITE_BUSY_TIMEOUT_MS = 15000  # milliseconds a writer waits for SQLite's lock (or the writer lock)
SQLITE_PRAGMAS = {
    "journal_mode": "wal",
    "synchronous": "2",  # FULL: the WAL synced at every commit (an acknowledged write is durable)
    "foreign_keys": "1",
    "busy_timeout": str(SQLITE_BUSY_TIMEOUT_MS),
    "temp_store": "2",  # MEMORY
}
SQLITE_POOL_SIZE = 20  # connections kept open; cheap for SQLite, and requests never wait for one
# PostgreSQL connections kept open per process. Past these the pool opens overflow connections
# and closes them again on return, and a new one costs a server process (about 40 ms of wall time
# under load, against about 1 ms per query): with 10 kept, every burst of more than 10 concurrent
# requests of 64 labellers opened connections anew. 20 kept and 20 more at most: two API
# processes stay within PostgreSQL's default 100 connections.
POSTGRES_POOL_SIZE = 20
POSTGRES_OVERFLOW = 20
READER_POOL_SIZE = 4  # PostgreSQL connections kept for single reads (`reader`), per engine
WRITE_STATEMENTS = ("INSERT", "UPDATE", "DELETE", "REPLACE")
T = TypeVar("T")


class SerialisedWritesConnection(sqlite3.Connection):
    """A sqlite3 connection that holds its engine's writer lock from its first write to commit/rollback."""

    writer_lock: threading.Lock
    holds_writer_lock = False

    def take_writer_lock(self) -> None:
        if not self.holds_writer_lock:
            # after the busy timeout go ahead anyway: SQLite's own lock still keeps writes apart
            self.holds_writer_lock = self.writer_lock.acquire(timeout=SQLITE_BUSY_TIMEOUT_MS / 1000)

    def _release(self) -> None:
        if self.holds_writer_lock:
            self.holds_writer_lock = False
            self.writer_lock.release()

    def commit(self) -> None:
        try:
            super().commit()
        finally:
            self._release()

    def rollback(self) -> None:
        try:
            super().rollback()
        finally:
            self._release()

    def close(self) -> None:
        try:
            super().close()
        finally:
            self._release()


def make_engine(url: str) -> Engine:
    """An engine for `url`; SQLite gets WAL, the pragmas above and a writer lock per engine."""
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        engine = create_engine(url, pool_size=POSTGRES_POOL_SIZE, max_overflow=POSTGRES_OVERFLOW)
        event.listen(engine, "checkout", _replace_if_closed_by_server)
        return engine
    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(
        url,
        connect_args={
            "check_same_thread": False,
            "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000,
            "factory": SerialisedWritesConnection,
        },
        pool_size=SQLITE_POOL_SIZE,
        max_overflow=2 * SQLITE_POOL_SIZE,
    )
    writer_lock = threading.Lock()

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.writer_lock = writer_lock
        cursor = dbapi_connection.cursor()
        for name, value in SQLITE_PRAGMAS.items():
            cursor.execute(f"PRAGMA {name}={value}")
        cursor.close()

    @event.listens_for(engine, "before_cursor_execute")
    def _before_execute(
        _conn: Any, cursor: Any, statement: str, _params: Any, _context: Any, _many: bool
    ) -> None:
        if statement.lstrip()[:7].upper().startswith(WRITE_STATEMENTS):
            cursor.connection.take_writer_lock()

    return engine


def _replace_if_closed_by_server(dbapi_connection: Any, _record: Any, _proxy: Any) -> None:
    """(pool checkout) DisconnectionError, so that the pool opens another connection, when the
    server closed this one while it was idle; one `poll` of its socket, no round trip unless the
    server sent something."""
    if not server_spoke(dbapi_connection):
        return
    try:  # something arrived unasked: most likely the server's goodbye; ask it once
        with dbapi_connection.cursor() as cursor:
            cursor.execute("SELECT 1")
        if not dbapi_connection.autocommit:
            dbapi_connection.rollback()
    except Exception as error:
        raise exc.DisconnectionError(f"the server closed this connection: {error}") from error


def server_spoke(dbapi_connection: Any) -> bool:
    """Whether the idle connection's socket has anything to read (or is no longer usable)."""
    if dbapi_connection.closed:
        return True
    try:
        fd = dbapi_connection.fileno()
    except Exception:
        return True
    poller = select.poll()
    poller.register(fd, select.POLLIN | select.POLLPRI)
    return bool(poller.poll(0))


def sqlite_settings(engine: Engine) -> dict[str, str]:
    """The pragmas in force on a connection of a SQLite `engine` (for tests and diagnostics)."""
    with engine.connect() as conn:
        return {
            name: str(conn.exec_driver_sql(f"PRAGMA {name}").scalar()).lower()
            for name in SQLITE_PRAGMAS
        }


def reads_inline(engine: Engine | Connection) -> bool:
    """Whether one indexed read may run on the event loop itself rather than in a worker thread
    (a thread hop costs about 50 us of CPU): SQLite's are, in WAL mode never waiting for a writer,
    tens of microseconds of CPU with no network wait; PostgreSQL's wait for a round trip."""
    return engine.dialect.name == "sqlite"


def reader(engine: Engine) -> Engine:
    """An engine for single reads outside any transaction, run through `read`: on PostgreSQL a
    small pool of its own in autocommit and without the pre-ping, so that a lookup (the request
    gate's, before every request with a body) is one round trip, not a ping, BEGIN, the SELECT and
    ROLLBACK; `read` replaces a connection found dead instead. SQLite: `engine` itself (it opens no
    transaction for a read, and its pings cost no round trip)."""
    if engine.dialect.name == "postgresql":
        return create_engine(
            engine.url,
            isolation_level="AUTOCOMMIT",
            pool_size=READER_POOL_SIZE,
            max_overflow=2 * READER_POOL_SIZE,
        )
    return engine


def read(engine: Engine, read_with: Callable[[Connection], T]) -> T:
    """`read_with(connection)` on a connection of a `reader` engine; when that connection turns
    out to be dead (the database restarted since it was last used), the pool is emptied and the
    read runs once more on a new one. Only for reads: a write must not be sent twice."""
    for attempt in range(2):
        with engine.connect() as connection:
            try:
                return read_with(connection)
            except Exception as error:
                if attempt or not _lost(engine, connection, error):
                    raise
                connection.invalidate()
        engine.dispose()  # the other pooled connections went with the server
    raise AssertionError("unreachable")


def _lost(engine: Engine, connection: Connection, error: Exception) -> bool:
    if isinstance(error, DBAPIError):  # SQLAlchemy's execution: it told already
        return bool(error.connection_invalidated)
    dbapi = engine.dialect.loaded_dbapi
    if not isinstance(error, dbapi.Error):  # store.direct's: the driver's own error
        return False
    return bool(engine.dialect.is_disconnect(error, connection.connection.dbapi_connection, None))


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)


def is_postgres(session_or_engine: Session | Engine) -> bool:
    bind = (
        session_or_engine.get_bind()
        if isinstance(session_or_engine, Session)
        else session_or_engine
    )
    return bind.dialect.name == "postgresql"
