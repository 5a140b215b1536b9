"""`pickgrid demo` (what `make run` starts): the server with the UI, and a simulated robot cell that
keeps the labelling queue fed and carries out the jobs labellers submit.

The server runs as a `pickgrid serve` child process; this process is the cell (`run_worker` with the
sim arm and camera, feeding on). The admin token is `PICKGRID_ADMIN_TOKEN`, else one kept in the data
dir (`admin-token`); the cell's robot token (acting as the worker name only) is kept there too
(`robot-token`) and made again when the database no longer knows it. The admin token is also the
cell's operator token: it sets the product's requested rotation, which a robot token may not.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx

from pickgrid.serve_process import ServerDidNotStart, stop, wait_healthy

logger = logging.getLogger(__name__)

START_TIMEOUT = 90.0  # seconds for the server's /api/health to answer
WORKER_NAME = "sim-cell-1"
CELL = "demo-cell"


@dataclass(frozen=True)
class DemoOptions:
    """Where the demo serves, keeps its data, and how it feeds (seconds, scans)."""

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path = Path("data")
    admin_token: str | None = None
    feed_interval: float = 20.0  # seconds between looks at the queue
    queue_low: int = 3  # a new tray while fewer scans than this wait untaken

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"


def run_demo(options: DemoOptions) -> int:
    """Serve and run the simulated cell until SIGINT/SIGTERM; returns the jobs the cell reported."""
    from pickgrid.worker.main import run_worker

    options.data_dir.mkdir(parents=True, exist_ok=True)
    admin = options.admin_token or _kept_secret(options.data_dir / "admin-token", "pg_admin_")
    with _server(options, admin):
        robot = _robot_token(options, admin)
        print(_banner(options, admin), flush=True)
        return run_worker(
            options.url,
            robot,
            "sim",
            "sim",
            worker_name=WORKER_NAME,
            cell=CELL,
            operator_token=admin,
            feed_interval=options.feed_interval,
            queue_low=options.queue_low,
        )


def _kept_secret(path: Path, prefix: str) -> str:
    """The token stored at `path`, or a new one written there (readable by its owner only)."""
    if path.is_file() and path.read_text().strip():
        return path.read_text().strip()
    token = prefix + secrets.token_urlsafe(18)
    path.write_text(token + "\n")
    path.chmod(0o600)
    return token


@contextlib.contextmanager
def _server(options: DemoOptions, admin: str) -> Iterator[subprocess.Popen[bytes]]:
    """`pickgrid serve` as a child (its output goes where ours does), stopped on the way out."""
    env = {
        **os.environ,
        "PICKGRID_DATA_DIR": str(options.data_dir),
        "PICKGRID_ADMIN_TOKEN": admin,
    }
    args = ["serve", "--host", options.host, "--port", str(options.port)]
    proc = subprocess.Popen([sys.executable, "-m", "pickgrid.cli", *args], env=env)
    try:
        try:
            wait_healthy(options.url, proc, START_TIMEOUT)
        except ServerDidNotStart as error:
            raise SystemExit(str(error)) from None
        yield proc
    finally:
        stop(proc)


def _robot_token(options: DemoOptions, admin: str) -> str:
    """The cell's robot token: the kept one if the server knows it, else a new one (kept)."""
    path = options.data_dir / "robot-token"
    if path.is_file():
        kept = path.read_text().strip()
        headers = {"Authorization": f"Bearer {kept}"}
        if httpx.get(f"{options.url}/api/workers/me", headers=headers, timeout=10).is_success:
            return kept
    body = {"name": f"{WORKER_NAME}-{secrets.token_hex(3)}", "role": "robot", "worker": WORKER_NAME}
    made = httpx.post(
        f"{options.url}/api/tokens",
        json=body,
        headers={"Authorization": f"Bearer {admin}"},
        timeout=10,
    )
    made.raise_for_status()
    token = str(made.json()["token"])
    path.write_text(token + "\n")
    path.chmod(0o600)
    return token


def _banner(options: DemoOptions, admin: str) -> str:
    url = options.url
    return f"""
  pickgrid is running.
    UI:           {url}/?token={admin}
    numbers:      {url}/apm
    admin token:  {admin}
    API docs:     {url}/docs
  A simulated robot cell ({WORKER_NAME}) carries out the jobs you submit and brings a new tray
  every {options.feed_interval:g} s while fewer than {options.queue_low} scans wait. Ctrl-C stops all.
  More sign-in tokens:
    PICKGRID_DATA_DIR={options.data_dir} .venv/bin/pickgrid token create --role labeller --name NAME
"""
