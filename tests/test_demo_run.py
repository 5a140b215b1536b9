"""`pickgrid demo` (what `make run` starts), run for real: it comes up without alarming log lines,
sets the demo product's requested rotation with the operator's token, and keeps the queue fed."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import httpx

from tests.served import PICKGRID, free_port

ADMIN = "demo-test-admin"
DEMO_TIMEOUT = 120.0  # seconds for the demo to come up and feed (a loaded 2-core box is slow)
QUEUE_LOW = 2
ALARMING = re.compile(r"\b(WARNING|ERROR|CRITICAL)\b|Traceback")


def _wait(what: str, check, proc: subprocess.Popen[bytes], log: Path):
    deadline = time.monotonic() + DEMO_TIMEOUT
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"the demo exited:\n{log.read_text()[-3000:]}"
        try:
            found = check()
        except httpx.HTTPError:
            found = None
        if found:
            return found
        time.sleep(0.25)
    raise AssertionError(f"{what}: not within {DEMO_TIMEOUT} s:\n{log.read_text()[-3000:]}")


def test_the_demo_starts_cleanly_and_keeps_the_queue_fed(tmp_path: Path) -> None:
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PICKGRID_")}
    env |= {"PICKGRID_DATA_DIR": str(tmp_path / "data"), "PICKGRID_ADMIN_TOKEN": ADMIN}
    args = [str(PICKGRID), "demo", "--port", str(port), "--feed-interval", "0.5"]
    log = tmp_path / "demo.log"
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [*args, "--queue-low", str(QUEUE_LOW)], env=env, stdout=out, stderr=subprocess.STDOUT
        )
    http = httpx.Client(
        base_url=f"http://127.0.0.1:{port}", headers={"Authorization": f"Bearer {ADMIN}"}
    )
    try:
        waiting = _wait(
            "the queue fed to queue-low",
            lambda: (
                (s := http.get("/api/scans", params={"status": "new"}).json())
                and len(s) >= QUEUE_LOW
                and s
            ),
            proc,
            log,
        )
        (product,) = http.get("/api/products").json()
        assert product["requested_rotation"] == 0.0  # set with the operator's (admin) token
        assert {s["cell"] for s in waiting} == {"demo-cell"}
        assert len(waiting) == QUEUE_LOW  # fed up to the mark, not beyond
        assert (tmp_path / "data" / "robot-token").exists()
    finally:
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        http.close()
    text = log.read_text()
    assert proc.returncode == 0, text[-3000:]
    assert [line for line in text.splitlines() if ALARMING.search(line)] == []
    assert "pickgrid is running" in text and "pickgrid token create" in text
