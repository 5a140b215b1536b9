"""`store.direct.Direct` runs Core statements on the driver's cursor with SQLAlchemy's conversions:
what it writes and reads is what `Session.execute` writes and reads, on both databases."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, cast

import pytest
from sqlalchemy import Table, bindparam, insert, select, text, update
from sqlalchemy.orm import Session

from pickgrid.store.db import make_engine, make_session_factory
from pickgrid.store.direct import Direct, integrity_errors
from pickgrid.store.migrate import upgrade
from pickgrid.store.models import Event
from tests.conftest import DATABASES, database_url

EVENTS = cast(Table, Event.__table__)
COLUMNS = ("type", "user_id", "scan_id", "payload", "at")
VALUES = {name: bindparam(name, type_=EVENTS.c[name].type) for name in COLUMNS}
INSERT = Direct(insert(EVENTS).values(VALUES).returning(*EVENTS.c), write=True)
INSERT_NO_ROWS = Direct(insert(EVENTS).values(VALUES), write=True)
BY_TYPE = Direct(select(EVENTS).where(EVENTS.c.type == bindparam("type")), write=False)
AT = datetime(2026, 12, 19, 21, 0, 0, 123456, tzinfo=UTC)


@pytest.fixture(params=DATABASES)
def session(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Session]:
    with database_url(request.param, tmp_path) as url:
        engine = make_engine(url)
        upgrade(engine)
        with make_session_factory(engine)() as s:
            yield s
        engine.dispose()


@pytest.mark.parametrize("payload", [{"label_id": 3, "fields": ["u", "v"]}, None])
def test_direct_writes_and_reads_values_as_the_session_does(
    session: Session, payload: dict[str, Any] | None
) -> None:
    params = {"type": "label.updated", "user_id": None, "scan_id": None, "at": AT}
    (direct,) = INSERT.rows(session, **params, payload=payload)
    via_session = session.execute(
        insert(EVENTS).returning(*EVENTS.c), {**params, "payload": payload}
    ).one()
    session.commit()
    assert direct["payload"] == payload and direct["at"] == AT
    stored = [
        session.execute(text("SELECT payload, at FROM events WHERE id = :id"), {"id": row_id}).one()
        for row_id in (direct["id"], via_session.id)
    ]
    assert stored[0] == stored[1]  # the same text for JSON (None too) and the same timestamp
    read_back = BY_TYPE.rows(session, type="label.updated")
    assert [row["payload"] for row in read_back] == [payload, payload]
    assert [row["at"] for row in read_back] == [AT, AT]  # aware UTC, as the ORM reads it


def test_run_says_how_many_rows_changed(session: Session) -> None:
    params = {"type": "tools", "user_id": None, "scan_id": None, "payload": {}, "at": AT}
    assert INSERT_NO_ROWS.run(session, **params) == 1
    session.rollback()
    assert BY_TYPE.rows(session, type="tools") == []


def test_constraint_violations_are_the_drivers_own_errors_and_named(session: Session) -> None:
    params = {"type": "tools", "user_id": 999, "scan_id": None, "payload": {}, "at": AT}
    if session.get_bind().dialect.name == "sqlite":
        session.execute(text("PRAGMA foreign_keys=ON"))
    with pytest.raises(integrity_errors(session)):
        INSERT_NO_ROWS.run(session, **params)  # no user 999


def test_a_direct_write_on_sqlite_holds_the_writer_lock_until_commit(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'db.sqlite'}")
    upgrade(engine)
    params = {"type": "tools", "user_id": None, "scan_id": None, "payload": {}, "at": AT}
    with make_session_factory(engine)() as session:
        INSERT_NO_ROWS.run(session, **params)
        lock: threading.Lock = session.connection().connection.dbapi_connection.writer_lock  # type: ignore[union-attr]
        assert lock.locked()  # another thread's write now waits here, not in SQLite's busy loop
        session.commit()
        assert not lock.locked()
    engine.dispose()


@pytest.mark.parametrize("kind", DATABASES)
def test_a_direct_write_on_a_connection_is_committed_by_its_commit(
    kind: str, tmp_path: Path
) -> None:
    with database_url(kind, tmp_path) as url:
        engine = make_engine(url)
        upgrade(engine)
        params = {"type": "tools", "user_id": None, "scan_id": None, "payload": {}, "at": AT}
        try:
            with engine.connect() as connection:
                assert INSERT_NO_ROWS.run(connection, **params) == 1
                connection.commit()
            with engine.connect() as connection:
                assert len(BY_TYPE.rows(connection, type="tools")) == 1
        finally:
            engine.dispose()


SET_TYPE = Direct(
    update(EVENTS).where(EVENTS.c.id == bindparam("event_id")).values(type=bindparam("new_type")),
    write=True,
)


def test_run_many_changes_every_row_given_and_counts_them_all(session: Session) -> None:
    params = {"type": "label.updated", "user_id": None, "scan_id": None, "at": AT, "payload": {}}
    ids = [INSERT.rows(session, **params)[0]["id"] for _ in range(4)]
    changes = [{"event_id": event_id, "new_type": f"label.deleted.{event_id}"} for event_id in ids]
    changes.append({"event_id": 10**9, "new_type": "nothing"})  # no such row: counts 0
    assert SET_TYPE.run_many(session, changes) == 4
    session.commit()
    stored = dict(session.execute(select(EVENTS.c.id, EVENTS.c.type)).all())
    assert stored == {event_id: f"label.deleted.{event_id}" for event_id in ids}
