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
    try:
        hello = contract.HelloEvent(user=user.name, role=user.role)
        await websocket.send_json(hello.model_dump(mode="json"))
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
                await websocket.send_json(contract.PingEvent().model_dump(mode="json"))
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
