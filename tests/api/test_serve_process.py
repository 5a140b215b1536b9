"""The real `pickgrid serve` process: its memory under hostile bodies, and what it prints and logs.

Memory is the kernel's high-water mark of the server's resident set (VmHWM), so no peak between two
samples is missed. Logs and memory do not depend on the database; this runs on SQLite only.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.api import scanfactory as sf
from tests.api.bombs import png_bomb
from tests.own_loop import run_on_own_loop
from tests.served import Served, serve_process

ADMIN = "pg_admin_from_the_environment_4d1f"
MB = 1024 * 1024


def _serve(tmp: Path, env_token: str | None, level: str = "DEBUG") -> Iterator[Served]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PICKGRID_")}
    env |= {"PICKGRID_DATA_DIR": str(tmp / "data"), "PICKGRID_LOG_LEVEL": level}
    env["PYTHONPATH"] = os.environ.get(
        "PICKGRID_TEST_BACKEND", str(Path(__file__).resolve().parents[2] / "backend")
    )
    if env_token:
        env["PICKGRID_ADMIN_TOKEN"] = env_token
    with serve_process(env, log=tmp / "serve.log") as served:
        yield served


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    yield from _serve(tmp_path_factory.mktemp("serve"), ADMIN)


def _kib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise AssertionError(f"{field} missing from /proc/{pid}/status")


def _reset_peak(pid: int) -> None:
    """Start VmHWM afresh at the current RSS (Linux >= 4.0: write 5 to clear_refs)."""
    Path(f"/proc/{pid}/clear_refs").write_text("5")


def test_memory_stays_flat_for_a_100_mb_unauthenticated_body(served: Served) -> None:
    with httpx.Client(base_url=served.url, timeout=60) as warm:  # routes and pools warmed up
        warm.get("/api/scans", headers={"Authorization": f"Bearer {ADMIN}"})
    _reset_peak(served.pid)
    idle = _kib(served.pid, "VmRSS")
    host, port = served.url.removeprefix("http://").split(":")
    size = 100 * MB
    with socket.create_connection((host, int(port)), timeout=60) as sock:
        sock.sendall(
            f"POST /api/products HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {size}\r\n\r\n".encode()
        )
        chunk, sent = b"[" * MB, 0
        try:
            while sent < size:
                sent += sock.send(chunk)
        except OSError:
            pass  # refused and closed before the body: that is the point
        status = sock.recv(1024).split(b" ", 2)[1]
    assert status == b"401"
    growth = (_kib(served.pid, "VmHWM") - idle) / 1024
    print(f"100 MB unauthenticated body: peak RSS +{growth:.1f} MB over idle")
    assert growth <= 150


def test_memory_stays_bounded_for_a_20000_square_png_bomb(served: Served) -> None:
    bomb = png_bomb(20000, 20000)  # ~1.2 MB of file, 1.2 GB decoded
    headers = {"Authorization": f"Bearer {ADMIN}"}
    with httpx.Client(base_url=served.url, headers=headers, timeout=60) as admin:
        sf.new_scan(admin)  # decoding and storing warmed up
        _reset_peak(served.pid)
        idle = _kib(served.pid, "VmRSS")
        response = sf.upload(admin, rgb=bomb)
    assert response.status_code == 413, response.text
    growth = (_kib(served.pid, "VmHWM") - idle) / 1024
    print(f"20000x20000 PNG bomb ({len(bomb) / MB:.1f} MB): peak RSS +{growth:.1f} MB over idle")
    assert growth <= 300


def test_tokens_never_reach_the_log(served: Served) -> None:
    from websockets.sync.client import connect

    secret = "pg_secret_in_a_query_9f3a"
    httpx.get(f"{served.url}/?token={secret}")  # the sign-in link, logged at DEBUG
    httpx.get(f"{served.url}/api/scans?token={secret}")
    ws_url = served.url.replace("http://", "ws://")
    from websockets.exceptions import ConnectionClosed

    with connect(f"{ws_url}/api/ws?token={secret}") as ws, pytest.raises(ConnectionClosed):
        ws.recv(timeout=5)  # unknown token: closed with 4401
    with connect(f"{ws_url}/api/ws?token={ADMIN}") as ws:
        assert "hello" in ws.recv(timeout=5)
    time.sleep(0.5)
    text = served.text()
    assert "token=***" in text  # the lines are there, masked
    assert secret not in text and ADMIN not in text


def test_an_admin_token_from_the_environment_is_never_printed(served: Served) -> None:
    assert "from PICKGRID_ADMIN_TOKEN" in served.text()
    assert ADMIN not in served.text()


def test_a_generated_admin_token_is_printed_once(tmp_path: Path) -> None:
    for live in _serve(tmp_path, None, level="INFO"):
        text = live.text()
        line = next(line for line in text.splitlines() if "admin token:" in line)
        token = line.rsplit(" ", 1)[1].rstrip(")")
        assert token.startswith("pg_admin_")
        headers = {"Authorization": f"Bearer {token}"}
        assert httpx.get(f"{live.url}/api/me", headers=headers).status_code == 200


def test_websocket_events_are_sent_uncompressed_though_the_client_offers_deflate(
    served: Served,
) -> None:
    """Events are small JSON sent to every browser: `pickgrid serve` declines permessage-deflate
    (which browsers and the websockets client offer), so no frame costs a compression."""
    import json

    import websockets

    async def handshake() -> tuple[str | None, str]:
        url = served.url.replace("http", "ws", 1) + f"/api/ws?token={ADMIN}"
        async with websockets.connect(url, compression="deflate") as ws:
            assert ws.request is not None and ws.response is not None
            assert "permessage-deflate" in ws.request.headers["Sec-WebSocket-Extensions"]
            hello = json.loads(await ws.recv())
            return ws.response.headers.get("Sec-WebSocket-Extensions"), hello["type"]

    extensions, first = run_on_own_loop(handshake)
    assert first == "hello"
    assert extensions is None
