"""Browser-test fixtures: the real server (`pickgrid serve` in a subprocess, temp data dir, SQLite),
Debian's Chromium driven by Playwright, simulated tray scans uploaded through the API, and a
counter of the labeller's actions (clicks and key presses).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from tests.served import CHROMIUM, CHROMIUM_ARGS, PICKGRID, serve_process

ADMIN_TOKEN = "browser-test-admin"


@dataclass
class LiveServer:
    url: str
    admin: httpx.Client
    log: Path
    parking: httpx.Client | None = None  # labeller that holds scans earlier tests left waiting

    def client(self, token: str) -> httpx.Client:
        return httpx.Client(
            base_url=self.url, headers={"Authorization": f"Bearer {token}"}, timeout=30
        )

    def labeller(self, name: str | None = None) -> str:
        """A new labeller's token."""
        body = {"name": name or f"labeller-{uuid.uuid4().hex[:6]}", "role": "labeller"}
        r = self.admin.post("/api/tokens", json=body)
        assert r.status_code == 201, r.text
        return r.json()["token"]


@contextlib.contextmanager
def serve(data_dir: Path) -> Iterator[LiveServer]:
    """`pickgrid serve` on a free port with its own data dir and the default SQLite database."""
    if not PICKGRID.exists():
        pytest.fail(f"{PICKGRID} is missing: run scripts/bootstrap.sh first")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PICKGRID_")}
    env |= {"PICKGRID_DATA_DIR": str(data_dir / "data"), "PICKGRID_ADMIN_TOKEN": ADMIN_TOKEN}
    with serve_process(env, log=data_dir / "server.log") as served:
        admin = httpx.Client(
            base_url=served.url, headers={"Authorization": f"Bearer {ADMIN_TOKEN}"}, timeout=30
        )
        server = LiveServer(url=served.url, admin=admin, log=data_dir / "server.log")
        try:
            yield server
        finally:
            admin.close()
            if server.parking is not None:
                server.parking.close()


@pytest.fixture
def fresh_server(tmp_path: Path) -> Iterator[LiveServer]:
    """A server of this test's own (costs a server start): nothing on it but what the test makes."""
    with serve(tmp_path) as server:
        yield server


@pytest.fixture(scope="module")
def module_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """One server for a whole module, for tests that open their scans by id (not from the queue)."""
    with serve(tmp_path_factory.mktemp("server")) as server:
        yield server


@pytest.fixture
def live_server(module_server: LiveServer) -> LiveServer:
    """The module's server with an empty labelling queue: it holds only what this test uploads
    (scans earlier tests left waiting are leased for a day to a parking labeller)."""
    park_waiting_scans(module_server)
    return module_server


PARK_SECONDS = 86400.0  # seconds; the server clamps it to its longest scan lease


def park_waiting_scans(server: LiveServer) -> None:
    if server.parking is None:
        server.parking = server.client(server.labeller("parking"))
    parked: list[int] = []  # its own leases come first unless skipped: skip them until they recur
    while True:
        body = {"lease_seconds": PARK_SECONDS, "skip": parked}
        r = server.parking.post("/api/queue/next", json=body)
        if r.status_code == 204:
            return
        assert r.status_code == 200, r.text
        if r.json()["id"] in parked:
            return
        parked.append(r.json()["id"])


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium (headless) through Playwright."""
    if not shutil.which(CHROMIUM) and not Path(CHROMIUM).exists():
        pytest.fail(
            f"{CHROMIUM} is missing: `apt-get install chromium` (WANT_BROWSER=1 scripts/bootstrap.sh)"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()
