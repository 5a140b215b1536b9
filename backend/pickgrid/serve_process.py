"""Waiting for a `pickgrid serve` subprocess to answer, and stopping it again: shared by the demo
(`pickgrid demo` starts its own server), the tests that need the real process and the load
benchmark."""

from __future__ import annotations

import contextlib
import subprocess
import time

import httpx


class ServerDidNotStart(RuntimeError):
    """The server process exited, or did not answer `/api/health` in time."""


def wait_healthy(
    url: str, proc: subprocess.Popen[bytes], timeout: float, poll: float = 0.2
) -> None:
    """Return once `GET {url}/api/health` answers 200; raise ServerDidNotStart when `proc` exits
    first or `timeout` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise ServerDidNotStart(f"pickgrid serve exited with {proc.returncode}")
        with contextlib.suppress(httpx.HTTPError):
            if httpx.get(f"{url}/api/health", timeout=2).status_code == 200:
                return
        time.sleep(poll)
    raise ServerDidNotStart(f"pickgrid serve did not answer at {url} within {timeout:.0f} s")


def stop(proc: subprocess.Popen[bytes], timeout: float = 20.0) -> None:
    """Terminate `proc` and wait for it; kill it if it has not exited after `timeout` seconds."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
