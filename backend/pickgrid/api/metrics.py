"""Prometheus metrics exposed at /metrics: queue depth, job latency, orient latency, request counts."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

REGISTRY = CollectorRegistry(auto_describe=True)

QUEUE_DEPTH = Gauge("pickgrid_queue_depth", "robot jobs waiting to be claimed", registry=REGISTRY)
JOB_LATENCY = Histogram(
    "pickgrid_job_latency_seconds",
    "submit to finish of robot jobs",
    registry=REGISTRY,
    buckets=(1, 5, 15, 30, 60, 120, 300, 600, 1800, 3600),
)
JOBS_FINISHED = Counter(
    "pickgrid_jobs_finished_total", "robot jobs finished", ["status"], registry=REGISTRY
)
ORIENT_LATENCY = Histogram(
    "pickgrid_orient_latency_seconds",
    "in-hand orientation estimates",
    registry=REGISTRY,
    buckets=(0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2, 5),
)
GRID_LATENCY = Histogram(
    "pickgrid_grid_suggest_latency_seconds",
    "grid suggestions",
    registry=REGISTRY,
    buckets=(0.005, 0.01, 0.02, 0.03, 0.05, 0.1, 0.25, 0.5, 1),
)
