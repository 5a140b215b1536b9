"""Shared fixtures: a real pickgrid server (uvicorn in a thread) on SQLite and on PostgreSQL.

Every storage and API test that takes `server` runs twice, once per database. PostgreSQL tests get a
fresh database of their own (dropped afterwards) on PICKGRID_TEST_POSTGRES (default: the local server).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
import uvicorn
from sqlalchemy import create_engine, text

from pickgrid.api.app import create_app
from pickgrid.config import Settings
from tests.served import free_port

POSTGRES_ADMIN_URL = os.environ.get(
    "PICKGRID_TEST_POSTGRES", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
)
ADMIN_TOKEN = "test-admin-token"
DATABASES = ["sqlite", "postgresql"]


@contextlib.contextmanager
def postgres_database() -> Iterator[str]:
    """A new, empty PostgreSQL database; yields its SQLAlchemy URL and drops it afterwards."""
    name = f"pickgrid_test_{uuid.uuid4().hex[:10]}"
    admin = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as conn:
            conn.execute(text(f'CREATE DATABASE "{name}"'))
    except Exception as exc:  # pragma: no cover - environment problem, said loudly
        admin.dispose()
        pytest.fail(
            f"PostgreSQL at {POSTGRES_ADMIN_URL} is not reachable ({exc}); `.ci/run` starts it"
        )
    base = POSTGRES_ADMIN_URL.rsplit("/", 1)[0]
    try:
        yield f"{base}/{name}"
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@contextlib.contextmanager
def database_url(kind: str, tmp: Path) -> Iterator[str]:
    if kind == "sqlite":
        yield f"sqlite:///{tmp / 'pickgrid.db'}"
    else:
        with postgres_database() as url:
            yield url


@dataclass
class LiveServer:
    """A running pickgrid server and clients for it."""

    url: str
    database: str
    settings: Settings
    app: object

    def client(self, token: str | None = ADMIN_TOKEN) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=60.0)

    def token(self, role: str, name: str | None = None, worker: str | None = None) -> str:
        body = {"name": name or f"{role}-{uuid.uuid4().hex[:6]}", "role": role}
        if worker is not None:
            body["worker"] = worker
        with self.client() as admin:
            response = admin.post("/api/tokens", json=body)
            response.raise_for_status()
            return response.json()["token"]


@contextlib.contextmanager
def run_server(kind: str, tmp: Path, **overrides: object) -> Iterator[LiveServer]:
    given = overrides.pop("database_url", None)
    with contextlib.nullcontext(given) if given else database_url(kind, tmp) as url:
        settings = Settings(
            **{
                "data_dir": tmp / "data",
                "database_url": url,
                "admin_token": ADMIN_TOKEN,
                "lease_sweep_seconds": 0.2,
                **overrides,
            }
        )
        app = create_app(settings)
        port = free_port()
        server = uvicorn.Server(
            uvicorn.Config(
                app,
                host="127.0.0.1",
                port=port,
                log_config=None,
                ws="websockets-sansio",
                lifespan="on",
            )
        )
        thread = threading.Thread(target=server.run, name=f"pickgrid-{kind}", daemon=True)
        thread.start()
        deadline = time.monotonic() + 60
        while not server.started:
            if not thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the test server did not start")
            time.sleep(0.02)
        try:
            yield LiveServer(
                url=f"http://127.0.0.1:{port}", database=kind, settings=settings, app=app
            )
        finally:
            server.should_exit = True
            thread.join(timeout=30)


@pytest.fixture(scope="module", params=DATABASES)
def server(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[LiveServer]:
    """A server shared by one test module, once on SQLite and once on PostgreSQL."""
    with run_server(request.param, tmp_path_factory.mktemp(f"server-{request.param}")) as live:
        yield live


@pytest.fixture(params=DATABASES)
def fresh_server(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[LiveServer]:
    """A server with an empty database of its own, for tests that need the whole queue to themselves."""
    with run_server(request.param, tmp_path) as live:
        yield live


@pytest.fixture
def admin(server: LiveServer) -> Iterator[httpx.Client]:
    with server.client() as client:
        yield client
