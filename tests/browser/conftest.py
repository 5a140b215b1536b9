"""Browser-test fixtures: the real server (`pickgrid serve` in a subprocess, temp data dir, SQLite),
Debian's Chromium driven by Playwright, simulated tray scans uploaded through the API, and a
counter of the labeller's actions (clicks and key presses).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

REPO = Path(__file__).resolve().parents[2]
PICKGRID = REPO / ".venv" / "bin" / "pickgrid"
CHROMIUM = os.environ.get("PICKGRID_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ADMIN_TOKEN = "browser-test-admin"
START_TIMEOUT = (
    90.0  # seconds for the server to answer /api/health (a loaded 2-core CI box is slow)
)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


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
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PICKGRID_")}
    env |= {"PICKGRID_DATA_DIR": str(data_dir / "data"), "PICKGRID_ADMIN_TOKEN": ADMIN_TOKEN}
    log = data_dir / "server.log"
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [str(PICKGRID), "serve", "--host", "127.0.0.1", "--port", str(port)],
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    url = f"http://127.0.0.1:{port}"
    admin = httpx.Client(
        base_url=url, headers={"Authorization": f"Bearer {ADMIN_TOKEN}"}, timeout=30
    )
    server = LiveServer(url=url, admin=admin, log=log)
    try:
        _wait_healthy(url, proc, log)
        yield server
    finally:
        admin.close()
        if server.parking is not None:
            server.parking.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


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


PARK_SECONDS = 86400.0  # seconds, the longest lease the server grants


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


def _wait_healthy(url: str, proc: subprocess.Popen, log: Path) -> None:
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"pickgrid serve exited with {proc.returncode}:\n{log.read_text()[-3000:]}")
        try:
            if httpx.get(f"{url}/api/health", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    pytest.fail(
        f"pickgrid serve did not answer within {START_TIMEOUT} s:\n{log.read_text()[-3000:]}"
    )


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
