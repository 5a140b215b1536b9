"""The SQLite engine: its pragmas are in force, and writers queue on the engine's writer lock;
the PostgreSQL engine: no ping per checkout, a connection the server closed is replaced."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import pytest
from sqlalchemy import Connection, Engine, create_engine, event, func, select, text

from pickgrid.store.db import SQLITE_BUSY_TIMEOUT_MS, make_engine, read, reader, sqlite_settings
from pickgrid.store.direct import Direct
from tests.conftest import postgres_database
from tests.own_loop import run_on_own_loop


def test_sqlite_connections_use_wal_normal_sync_foreign_keys_and_a_busy_timeout(
    tmp_path: Path,
) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'x.db'}")
    try:
        assert sqlite_settings(engine) == {
            "journal_mode": "wal",
            "synchronous": "2",  # FULL: a commit is on disk before its request is answered
            "foreign_keys": "1",
            "busy_timeout": str(SQLITE_BUSY_TIMEOUT_MS),
            "temp_store": "2",
        }
    finally:
        engine.dispose()


def test_a_write_transaction_holds_the_writer_lock_until_it_ends(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'x.db'}")
    try:
        with engine.begin() as conn:
            conn.execute(text("CREATE TABLE t (x INTEGER)"))
        with engine.connect() as conn:
            raw = conn.connection.dbapi_connection
            conn.execute(text("SELECT count(*) FROM t"))
            assert not raw.holds_writer_lock  # readers never wait for it
            conn.execute(text("INSERT INTO t VALUES (1)"))
            assert raw.holds_writer_lock and raw.writer_lock.locked()
            conn.rollback()
            assert not raw.writer_lock.locked()
            conn.execute(text("INSERT INTO t VALUES (2)"))
            conn.commit()
            assert not raw.writer_lock.locked()
    finally:
        engine.dispose()


def test_concurrent_writers_all_commit(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'x.db'}")
    try:
        with engine.begin() as conn:
            conn.execute(text("CREATE TABLE t (x INTEGER)"))
        errors: list[BaseException] = []

        def write(worker: int) -> None:
            try:
                for i in range(50):
                    with engine.begin() as conn:
                        conn.execute(text("SELECT count(*) FROM t"))
                        conn.execute(text("INSERT INTO t VALUES (:x)"), {"x": worker * 100 + i})
            except BaseException as exc:  # collected and asserted below
                errors.append(exc)

        threads = [threading.Thread(target=write, args=(w,)) for w in range(8)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert errors == []
        with engine.connect() as conn:
            assert conn.execute(text("SELECT count(DISTINCT x) FROM t")).scalar() == 400
    finally:
        engine.dispose()


def _round_trips(engine: Engine, trace: Path, trace_file: BinaryIO) -> Callable[[], int]:
    """Counts the round trips (a simple Query, or an extended query's Sync) that the engine's
    connections opened from now on send, read from libpq's protocol trace."""

    @event.listens_for(engine, "connect")
    def _trace(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.pgconn.trace(trace_file.fileno())

    seen = [0]

    def since_last() -> int:
        trace_file.flush()
        lines = trace.read_bytes().decode(errors="replace").splitlines()
        sent = [
            line for line in lines if "\tF\t" in line and ("\tQuery\t" in line or "\tSync" in line)
        ]
        count, seen[0] = len(sent) - seen[0], len(sent)
        return count

    return since_last


def _terminate(url: str, backend_pid: int) -> None:
    """End the server process of one connection and wait until it is gone."""
    killer = create_engine(url, isolation_level="AUTOCOMMIT")
    try:
        with killer.connect() as conn:
            conn.execute(text("SELECT pg_terminate_backend(:pid)"), {"pid": backend_pid})
            for _ in range(100):
                alive = conn.execute(
                    text("SELECT count(*) FROM pg_stat_activity WHERE pid = :pid"),
                    {"pid": backend_pid},
                ).scalar()
                if not alive:
                    break
                time.sleep(0.05)
        time.sleep(0.1)  # its socket closes as the process exits, just after it leaves the list
    finally:
        killer.dispose()


def test_postgresql_checkout_sends_no_ping_and_replaces_a_connection_the_server_closed(
    tmp_path: Path,
) -> None:
    with postgres_database() as url:
        engine = make_engine(url)
        trace_file = (tmp_path / "trace").open("wb")
        try:
            round_trips = _round_trips(engine, tmp_path / "trace", trace_file)
            with engine.connect() as conn:
                conn.execute(text("SELECT 1"))
                backend_pid = conn.execute(text("SELECT pg_backend_pid()")).scalar()
            round_trips()
            with engine.connect() as conn:  # the pooled connection again, no ping first:
                assert conn.execute(text("SELECT pg_backend_pid()")).scalar() == backend_pid
            assert round_trips() == 3  # BEGIN, the statement, the ROLLBACK on return
            with engine.connect() as conn:  # BEGIN, the statement, COMMIT
                conn.execute(text("SELECT 3"))
                conn.commit()
            assert round_trips() == 3
            _terminate(url, backend_pid)  # as a restart or an idle timeout would
            with engine.connect() as conn:  # the dead one is noticed at checkout and replaced
                assert conn.execute(text("SELECT 2")).scalar() == 2
                assert conn.execute(text("SELECT pg_backend_pid()")).scalar() != backend_pid
        finally:
            engine.dispose()
            trace_file.close()


def test_postgresql_keeps_the_connections_of_a_burst_of_fifteen_requests_open() -> None:
    """A new PostgreSQL connection is a server process: a second burst opens none."""
    with postgres_database() as url:
        engine = make_engine(url)
        opened: list[int] = []
        event.listen(engine, "connect", lambda *_: opened.append(1))
        try:
            for _ in range(2):
                held = [engine.connect() for _ in range(15)]
                for conn in held:
                    conn.execute(text("SELECT 1"))
                for conn in held:
                    conn.close()
            assert len(opened) == 15
        finally:
            engine.dispose()


BACKEND_PID = Direct(select(func.pg_backend_pid().label("pid")), write=False)


def test_a_reader_replaces_connections_the_database_dropped() -> None:
    """The reader pool does not ping before each use (one round trip per lookup): after the
    server dropped its connections (a restart), a read still answers, on a new connection,
    whether it ran through SQLAlchemy or on the driver's cursor (store.direct)."""
    with postgres_database() as url:
        engine, lookups = make_engine(url), None
        try:
            lookups = reader(engine)
            for read_pid in (_backend_pid, lambda c: int(BACKEND_PID.rows(c)[0]["pid"])):
                before = read(lookups, read_pid)
                assert read(lookups, read_pid) == before  # the pooled connection, reused
                with engine.connect() as admin:
                    admin.execute(text("SELECT pg_terminate_backend(:pid)"), {"pid": before})
                assert read(lookups, read_pid) != before
        finally:
            if lookups is not None:
                lookups.dispose()
            engine.dispose()


def _backend_pid(connection: Connection) -> int:
    return int(connection.execute(text("SELECT pg_backend_pid()")).scalar_one())


def test_a_loop_db_reads_on_the_loop_and_replaces_connections_the_database_dropped() -> None:
    """store.loop_db: a read on the event loop gives what the reader engine's gives, reuses its
    connection, and after the server dropped it (a restart) answers on a new one; a wrong
    statement is raised, not retried."""
    import asyncio

    from pickgrid.store.loop_db import LoopDatabase

    with postgres_database() as url:
        engine = make_engine(url)
        loop_db = LoopDatabase(engine, size=2)

        async def pids() -> list[int]:
            async def pid() -> int:
                return int((await loop_db.rows(BACKEND_PID))[0]["pid"])

            first = await pid()
            again = await pid()
            with engine.connect() as admin:
                admin.execute(text("SELECT pg_terminate_backend(:pid)"), {"pid": first})
            await asyncio.sleep(0.2)
            replaced = await pid()
            with pytest.raises(Exception, match="does_not_exist"):
                await loop_db.rows(Direct(text("SELECT does_not_exist"), write=False))
            after_error = await pid()
            await loop_db.close()
            return [first, again, replaced, after_error]

        try:
            first, again, replaced, after_error = run_on_own_loop(pids)
        finally:
            engine.dispose()
    assert again == first
    assert replaced != first
    assert after_error == replaced  # a refused statement leaves its connection usable
