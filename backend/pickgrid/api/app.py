"""The FastAPI application: routers, error mapping, request ids, the UI, and start-up (migrations)."""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Response
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from pydantic import TypeAdapter

from pickgrid.api.broadcast import make_hub
from pickgrid.api.caches import ObjectModels
from pickgrid.api.compute import ComputePool
from pickgrid.api.deps import AppState
from pickgrid.api.errors import ERROR_RESPONSES, install_error_handlers
from pickgrid.api.limits import RequestLimits
from pickgrid.api.repeat_runner import RepeatRunner
from pickgrid.api.request_log import RequestLog
from pickgrid.api.routes import (
    apm,
    export,
    grid,
    health,
    jobs,
    labels,
    metrics,
    products,
    review,
    scans,
    suggestions,
    users,
    workers,
    ws,
)
from pickgrid.api.scan_data import ScanImages
from pickgrid.config import Settings, get_settings
from pickgrid.contract import Event
from pickgrid.services import notify
from pickgrid.store import jobs as job_queue
from pickgrid.store.blobs import BlobStore
from pickgrid.store.db import make_engine, make_session_factory, reader
from pickgrid.store.loop_db import LoopDatabase
from pickgrid.store.migrate import upgrade
from pickgrid.store.users import ensure_admin

logger = logging.getLogger(__name__)


# FastAPI 0.168 and later trace every request with OpenTelemetry once a provider is configured, and
# look for one on every request until then; pickgrid configures none (its logs and /metrics are its
# own), so the look-up is switched off where FastAPI has it.
_NO_TELEMETRY: dict[str, Any] = (
    {"telemetry": {"tracing": False, "metrics": False, "logs": False, "operation_spans": False}}
    if "telemetry" in inspect.signature(FastAPI.__init__).parameters
    else {}
)


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app; the schema is migrated and the admin token registered at start-up."""
    settings = settings or get_settings()
    app = FastAPI(
        **_NO_TELEMETRY,
        title="pickgrid",
        version="0.1.0",
        lifespan=_lifespan,
        responses=ERROR_RESPONSES,
        description="Labelling pick-and-place scans for cobots: grid inference, auto-orientation, "
        "and the robot job queue.",
    )
    engine = make_engine(settings.resolved_database_url)
    blobs = BlobStore(settings.blob_dir)
    app.state.engine = engine
    app.state.reader = reader(engine)  # the request gate's token lookups
    app.state.pickgrid = AppState(
        settings=settings,
        sessions=make_session_factory(engine),
        blobs=blobs,
        hub=make_hub(settings.resolved_database_url),
        images=ScanImages(blobs),
        models=ObjectModels(blobs),
        reader=app.state.reader,
        engine=engine,
    )
    state = app.state.pickgrid
    if engine.dialect.name == "postgresql":
        state.loop_db = LoopDatabase(engine)
    state.compute = ComputePool(settings.blob_dir, state.images, settings.compute_workers)
    state.repeat = RepeatRunner(state.sessions, state.images, state.hub, compute=state.compute)
    install_error_handlers(app)
    for module in (
        health,
        scans,
        labels,
        suggestions,
        grid,
        products,
        jobs,
        users,
        workers,
        ws,
        metrics,
        apm,
        review,
        export,
    ):
        app.include_router(module.router)
    # RequestLimits sits inside the request log (so refusals are logged) and raises its 413s from
    # the app's own task; it reads no body byte before the token is known.
    app.add_middleware(RequestLimits)
    app.add_middleware(RequestLog)  # outermost: every response carries its request id
    _mount_frontend(app, settings.frontend_dir)
    _document_events(app)
    return app


def _document_events(app: FastAPI) -> None:
    """Add the WebSocket's event models to /openapi.json (as `WebSocketEvent`, one per `type`):
    OpenAPI has no operation for a WebSocket, but its messages are part of the contract too."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            document = build()
            events = TypeAdapter(Event).json_schema(
                ref_template="#/components/schemas/{model}", mode="serialization"
            )
            schemas = document.setdefault("components", {}).setdefault("schemas", {})
            for name, schema in events.pop("$defs", {}).items():
                schemas.setdefault(name, schema)  # models the routes answer with are there already
            schemas["WebSocketEvent"] = events
        return app.openapi_schema  # type: ignore[return-value]

    app.openapi = openapi  # type: ignore[method-assign]


@asynccontextmanager
async def _lifespan(app: FastAPI) -> AsyncIterator[None]:
    state: AppState = app.state.pickgrid
    await asyncio.to_thread(_prepare_database, app)
    await asyncio.to_thread(state.hub.bind, asyncio.get_running_loop())
    if state.repeat is not None:
        state.repeat.start()
    stopping = asyncio.Event()
    sweeper = asyncio.create_task(_sweep_leases(state, stopping))
    logger.info(
        "pickgrid ready (database %s)", app.state.engine.url.render_as_string(hide_password=True)
    )
    try:
        yield
    finally:
        stopping.set()
        await sweeper  # a sweep running in its thread finishes before the pool goes
        if state.repeat is not None:
            await asyncio.to_thread(state.repeat.stop)
        await asyncio.to_thread(state.hub.close)
        if state.compute is not None:
            await asyncio.to_thread(state.compute.shutdown)
        app.state.engine.dispose()
        app.state.reader.dispose()  # on PostgreSQL a pool of its own (store.db.reader)
        if state.loop_db is not None:
            await state.loop_db.close()


def _prepare_database(app: FastAPI) -> None:
    state: AppState = app.state.pickgrid
    upgrade(app.state.engine)
    with state.sessions() as session:
        removed = state.blobs.sweep(session)
    if removed:
        logger.info("removed %d leftover blob files (partial writes, files without rows)", removed)
    if state.settings.admin_token:
        with state.sessions() as session:
            ensure_admin(session, state.settings.admin_token)
            session.commit()


async def _sweep_leases(state: AppState, stopping: asyncio.Event) -> None:
    """Put jobs with expired leases back in the queue (or fail them) even when no robot is claiming."""
    while not stopping.is_set():
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stopping.wait(), timeout=state.settings.lease_sweep_seconds)
        if stopping.is_set():
            return
        try:
            changes = await asyncio.to_thread(_sweep_once, state)
        except Exception:
            logger.exception("lease sweep failed")
            continue
        for change in changes:
            logger.info(
                "job %s lease expired: now %s",
                change.job_id,
                change.status,
                extra={"job_id": change.job_id, "status": change.status},
            )
        notify.jobs_swept(state.hub, changes)


def _sweep_once(state: AppState) -> list[job_queue.JobChange]:
    with state.sessions() as session:
        changes = job_queue.sweep_expired(session)
        session.commit()
        return changes


def _mount_frontend(app: FastAPI, frontend_dir: Path) -> None:
    index = frontend_dir / "index.html"

    @app.get("/", include_in_schema=False)
    def ui() -> Response:
        if not index.exists():
            return Response("pickgrid UI is not built into this checkout", media_type="text/plain")
        return FileResponse(index, headers={"Cache-Control": "no-cache"})

    if frontend_dir.is_dir():
        app.mount("/static", StaticFiles(directory=frontend_dir), name="static")
