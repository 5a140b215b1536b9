"""Alembic builds the schema from empty, and it matches the SQLAlchemy models exactly."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import inspect

from pickgrid.store.db import make_engine
from pickgrid.store.migrate import upgrade
from pickgrid.store.models import Base
from tests.conftest import DATABASES, database_url


@pytest.mark.parametrize("kind", DATABASES)
def test_migrations_build_the_models_schema_from_empty(kind: str, tmp_path: Path) -> None:
    with database_url(kind, tmp_path) as url:
        engine = make_engine(url)
        try:
            upgrade(engine)
            upgrade(engine)  # idempotent: a second start-up changes nothing
            with engine.connect() as conn:
                context = MigrationContext.configure(conn, opts={"compare_type": True})
                differences = compare_metadata(context, Base.metadata)
                tables = set(inspect(conn).get_table_names())
        finally:
            engine.dispose()
    assert differences == []
    assert tables >= {
        "users",
        "cells",
        "products",
        "scans",
        "labels",
        "grids",
        "jobs",
        "pick_results",
        "events",
        "blobs",
        "alembic_version",
    }
