"""Prometheus metrics at /metrics."""

from __future__ import annotations

from fastapi import APIRouter, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from pickgrid.api.deps import Admin, SessionDep
from pickgrid.api.metrics import QUEUE_DEPTH, REGISTRY
from pickgrid.store import jobs

router = APIRouter(tags=["metrics"])


@router.get(
    "/metrics", response_class=Response, responses={200: {"content": {CONTENT_TYPE_LATEST: {}}}}
)
def prometheus(session: SessionDep, _admin: Admin) -> Response:
    """Queue depth, job latency, orient and grid latency, in Prometheus text format (admin token)."""
    QUEUE_DEPTH.set(jobs.queue_depth(session))
    return Response(generate_latest(REGISTRY), media_type=CONTENT_TYPE_LATEST)
