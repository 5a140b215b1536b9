"""PostgreSQL token lookups on the event loop: the same user as `token_owner`, and a kept
connection that the server dropped is replaced without failing the request."""

from __future__ import annotations

import asyncio

from sqlalchemy import text
from sqlalchemy.orm import Session

from pickgrid.store.db import make_engine, reader
from pickgrid.store.migrate import upgrade
from pickgrid.store.users import TokenLookups, create_user, token_owner
from tests.conftest import postgres_database


def test_lookups_match_token_owner_and_survive_a_dropped_connection() -> None:
    with postgres_database() as url:
        engine = make_engine(url)
        try:
            upgrade(engine)
            with Session(engine) as session:
                _, token = create_user(session, "ann", "labeller")
                session.execute(text("UPDATE users SET keymap = '{\"a\": 1}' WHERE name = 'ann'"))
                session.commit()
            expected = token_owner(reader(engine), token)
            assert expected is not None
            lookups = TokenLookups(engine)

            async def scenario() -> list[object]:
                first = await lookups.owner(token)
                with engine.connect() as conn:  # drop every other connection, the kept one too
                    conn.execute(
                        text(
                            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                            "WHERE datname = current_database() AND pid <> pg_backend_pid()"
                        )
                    )
                second = await lookups.owner(token)
                unknown = await lookups.owner("pg_no_such_token")
                await lookups.close()
                return [first, second, unknown]

            first, second, unknown = asyncio.run(scenario())
            for user in (first, second):
                assert user is not None
                columns = ("id", "name", "role", "token_hash", "keymap", "active", "created_at")
                assert {c: getattr(user, c) for c in columns} == {
                    c: getattr(expected, c) for c in columns
                }
            assert unknown is None
        finally:
            engine.dispose()
