"""`WS /api/ws`: browsers hear scan.created, labels.changed and job.updated as they happen."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Coroutine
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest
import websockets
from pydantic import TypeAdapter

from pickgrid.contract import Event
from tests.api import scanfactory as sf
from tests.conftest import ADMIN_TOKEN, LiveServer


def run_async(coroutine: Coroutine[Any, Any, Any]) -> Any:
    """Run `coroutine` on a fresh event loop in its own thread (a sync Playwright may own this one)."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coroutine).result()


async def _events_until(url: str, wanted: set[str], action) -> list[dict]:  # type: ignore[no-untyped-def]
    seen: list[dict] = []
    async with websockets.connect(url) as ws:
        hello = json.loads(await asyncio.wait_for(ws.recv(), 10))
        assert hello["type"] == "hello"
        await asyncio.to_thread(action)
        while not wanted <= {event["type"] for event in seen}:
            seen.append(json.loads(await asyncio.wait_for(ws.recv(), 10)))
    return seen


def test_events_reach_connected_browsers(server: LiveServer) -> None:
    url = server.url.replace("http", "ws") + f"/api/ws?token={ADMIN_TOKEN}"

    def act() -> None:
        with server.client() as admin:
            scan_id = sf.new_scan(admin)
            admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 3, "v": 3})
            admin.post(f"/api/scans/{scan_id}/submit")

    seen = run_async(_events_until(url, {"scan.created", "labels.changed", "job.updated"}, act))
    events = TypeAdapter(list[Event])  # every event is one of the contract's models, exactly
    assert events.dump_python(events.validate_python(seen), mode="json", exclude_unset=True) == seen
    by_type = {event["type"]: event for event in seen}
    assert by_type["labels.changed"]["scan_id"] == by_type["scan.created"]["scan_id"]
    assert by_type["job.updated"]["status"] == "queued"


def test_socket_without_a_known_token_is_closed(server: LiveServer) -> None:
    async def connect() -> None:
        async with websockets.connect(
            server.url.replace("http", "ws") + "/api/ws?token=nope"
        ) as ws:
            await asyncio.wait_for(ws.recv(), 5)

    with pytest.raises(websockets.ConnectionClosed) as info:
        run_async(connect())
    assert info.value.rcvd is not None and info.value.rcvd.code == 4401
