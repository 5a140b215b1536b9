"""The real `pickgrid serve` in a subprocess, for tests that need the process itself (several
processes, its memory, its logs, the browser tests): started on a free port, waited for until
`/api/health` answers, and always stopped again. Also the Chromium that browser tests and
benchmarks drive (Debian's, headless)."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from pickgrid.serve_process import ServerDidNotStart, stop, wait_healthy

PICKGRID = Path(sys.executable).with_name("pickgrid")  # the venv's console script
START_TIMEOUT = 90.0  # seconds for /api/health to answer (a loaded 2-core CI box is slow)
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


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@dataclass
class Served:
    """A running `pickgrid serve`: its address, its process and where its output goes."""

    url: str
    proc: subprocess.Popen[bytes]
    log: Path | None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def text(self) -> str:
        """What the process has printed and logged so far ("" when its output is discarded)."""
        return self.log.read_text(errors="replace") if self.log else ""


@contextlib.contextmanager
def serve_process(
    env: dict[str, str], *extra: str, log: Path | None = None, port: int | None = None
) -> Iterator[Served]:
    """`pickgrid serve --host 127.0.0.1 --port <port or a free one> *extra` with `env`, output to
    `log` (or none); a given port lets a test stop a server and start it again at one address."""
    port = port or free_port()
    args = [str(PICKGRID), "serve", "--host", "127.0.0.1", "--port", str(port), *extra]
    with contextlib.ExitStack() as files:
        out = files.enter_context(log.open("wb")) if log else subprocess.DEVNULL
        proc = subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT)
    served = Served(url=f"http://127.0.0.1:{port}", proc=proc, log=log)
    try:
        try:
            wait_healthy(served.url, proc, START_TIMEOUT)
        except ServerDidNotStart as error:
            raise AssertionError(f"{error}:\n{served.text()[-3000:]}") from None
        yield served
    finally:
        stop(proc)
