"""`WS /api/ws?token=T`: JSON events, each one of the `pickgrid.contract` event models
(hello, ping, scan.created, labels.changed, job.updated, model.progress, product.updated)."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from starlette.concurrency import run_in_threadpool

from pickgrid import contract
from pickgrid.api.deps import websocket_user
from pickgrid.store.models import Role

router = APIRouter(tags=["events"])

PING_SECONDS = 20.0  # seconds between keep-alive pings when nothing happens


@router.websocket("/api/ws")
async def events(websocket: WebSocket, token: str | None = None) -> None:
    user = await run_in_threadpool(websocket_user, websocket, token)
    await websocket.accept()
    if user is None:  # accepted first so that browsers can read the close code
        await websocket.close(code=4401, reason="missing or unknown token")
        return
    if user.role == Role.model.value:  # an external model may post predictions and nothing else
        await websocket.close(code=4403, reason="role 'model' may not listen to events")
        return
    hub = websocket.app.state.pickgrid.hub
    queue = hub.subscribe()
    receiver = asyncio.create_task(_drain(websocket))
    receiver.add_done_callback(lambda _: _wake(queue))
    try:
        hello = contract.HelloEvent(user=user.name, role=user.role)
        await websocket.send_json(hello.model_dump(mode="json"))
        while not receiver.done():
            try:  # (a timeout scope, not asyncio.wait: no task and future per event and client)
                async with asyncio.timeout(PING_SECONDS):
                    text = await queue.get()
            except TimeoutError:
                await websocket.send_json(contract.PingEvent().model_dump(mode="json"))
                continue
            while text:  # "" is _wake's: the client went away
                await websocket.send_text(text)  # serialised once by the hub
                text = queue.get_nowait() if not queue.empty() else ""  # a burst goes at once
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        hub.unsubscribe(queue)
        receiver.cancel()
        with contextlib.suppress(BaseException):
            await receiver


def _wake(queue: asyncio.Queue[str]) -> None:
    """Wake the sender loop when the client has gone (a full queue wakes it anyway)."""
    with contextlib.suppress(asyncio.QueueFull):
        queue.put_nowait("")


async def _drain(websocket: WebSocket) -> None:
    """Read (and ignore) client messages so that a disconnect is noticed."""
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while True:
            await websocket.receive_text()
