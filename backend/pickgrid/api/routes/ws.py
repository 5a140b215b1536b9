"""`WS /api/ws?token=T`: JSON events (scan.created, labels.changed, job.updated, model.progress)."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from pickgrid.api.deps import websocket_user

router = APIRouter(tags=["events"])

PING_SECONDS = 20.0  # seconds between keep-alive pings when nothing happens


@router.websocket("/api/ws")
async def events(websocket: WebSocket, token: str | None = None) -> None:
    user = await asyncio.to_thread(websocket_user, websocket, token)
    await websocket.accept()
    if user is None:  # accepted first so that browsers can read the close code
        await websocket.close(code=4401, reason="missing or unknown token")
        return
    hub = websocket.app.state.pickgrid.hub
    queue = hub.subscribe()
    receiver = asyncio.create_task(_drain(websocket))
    try:
        await websocket.send_json({"type": "hello", "user": user.name, "role": user.role})
        while not receiver.done():
            getter = asyncio.ensure_future(queue.get())
            done, _ = await asyncio.wait(
                {getter, receiver}, timeout=PING_SECONDS, return_when=asyncio.FIRST_COMPLETED
            )
            if getter in done:
                await websocket.send_text(getter.result())  # serialised once by the hub
                while not queue.empty():  # a burst goes out without a wait per event
                    await websocket.send_text(queue.get_nowait())
                continue
            getter.cancel()
            if not done:
                await websocket.send_json({"type": "ping"})
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        hub.unsubscribe(queue)
        receiver.cancel()
        with contextlib.suppress(BaseException):
            await receiver


async def _drain(websocket: WebSocket) -> None:
    """Read (and ignore) client messages so that a disconnect is noticed."""
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while True:
            await websocket.receive_text()
