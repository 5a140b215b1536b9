"""The wire contract: one pydantic model per value that crosses a process boundary.

The API answers with these models (`response_model` on every JSON route, so /openapi.json describes
every body) and the worker reads its jobs back into the same models, so the two cannot drift apart.
Request bodies the worker never builds stay in `pickgrid.api.schemas`.

    ScanCreated . the answer of a scan upload; ProductOut, a product as every route shows it
    Job ......... the robot job (claim, get, complete, fail): picks, places, product, lease
    JobTarget ... one pick or place target of a job (pixel, yaw, world position)
    PickResult .. the outcome of one pick, as the worker reports it (extras kept)
    GridSpec .... a grid as the UI edits it; GridSuggestion, GridSuggestOut, GridRenderOut, GridApplyOut
    Orientation . the answer of in-hand orientation; ModelBuilt, the answer of an object-scan upload
    Event ....... the JSON events on `WS /api/ws` (one model per `type`)

Only pydantic and the standard library here: the worker imports this module, and it must stay free of
web, database and numeric code.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PlainSerializer

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]
Coord = Annotated[
    float, Field(ge=-1e4, le=1e4, allow_inf_nan=False)
]  # metres, or a unit vector's part
Point3 = Annotated[list[Coord], Field(min_length=3, max_length=3)]
Step = Annotated[float, Field(ge=1e-6, le=100.0, allow_inf_nan=False)]  # metres between cells
Count = Annotated[int, Field(ge=1, le=1000)]  # cells along one grid axis
Index2 = Annotated[list[int], Field(min_length=2, max_length=2)]
# Job times keep the form the queue has always answered with (`datetime.isoformat()`).
IsoTime = Annotated[datetime, PlainSerializer(lambda t: t.isoformat(), return_type=str)]
JobStatusName = Literal["queued", "running", "done", "failed"]


class Open(BaseModel):
    """A body that keeps fields this version does not know (extras the worker reports, for one)."""

    model_config = ConfigDict(extra="allow")


# -- scans and products ------------------------------------------------------------------------------


class ScanCreated(BaseModel):
    """`POST /api/scans`: the new scan's id and image size, pixels."""

    id: int
    width: int
    height: int


class ProductOut(BaseModel):
    id: int
    name: str
    width: float
    length: float
    height: float
    requested_rotation: float | None
    ring_marker: list[float] | None = None
    has_model: bool
    model_status: str
    model_summary: dict[str, Any] | None = None
    reference_image: str | None = None
    ring_image: str | None = None


class ModelBuilt(Open):
    """`POST /api/products/{id}/model`: what the object scan produced."""

    product_id: int
    views: int
    keypoints: int
    keypoints_per_view: list[int]
    measured_size: list[float]
    stated_size: list[float]
    size_ok: bool
    ring_size: list[int]


class Orientation(Open):
    """`POST /api/products/{id}/orient`: p_gripper = Rz(object_yaw) p_canonical + t.

    object_yaw is None (or confidence below 0.5) when no reliable answer exists; `symmetric` marks a
    half-turn-symmetric print, with both candidates in `alternatives`.
    """

    object_yaw: float | None
    confidence: Annotated[float, Field(ge=0, le=1)]
    inliers: int
    symmetric: bool = False
    alternatives: list[float] = []
    method: str = "ours"
    matches: int = 0
    keypoints: int = 0
    latency_ms: float = 0.0
    reason: str | None = None


# -- jobs ------------------------------------------------------------------------------------------


class JobTarget(BaseModel):
    """A pick (or place) of a job: the label's pixel and yaw and its world position, metres."""

    label_id: int
    u: float
    v: float
    yaw: float
    position: Vec3
    grid_index: Index2 | None = None


class PickResult(Open):
    """The outcome of one pick; the worker's extras (attempted, duration_s, orient_*) are kept."""

    label_id: int | None
    success: bool
    measured_yaw: float | None = None
    place_yaw: float | None = None
    error: str | None = None


class JobPayload(BaseModel):
    """What a job carries, fixed when the scan is submitted (stored with the job)."""

    picks: list[JobTarget]
    unlocatable: list[int] = []
    places: list[JobTarget] = []
    product: ProductOut | None = None
    cell: str | None = None
    cell_config: dict[str, Any] = {}
    camera: dict[str, Any] = {}


class Job(JobPayload):
    """A robot job as the queue hands it out (claim) and reports it (get, complete, fail)."""

    id: int
    scan_id: int
    status: JobStatusName
    attempts: int
    max_attempts: int
    worker: str | None
    lease_expires_at: IsoTime | None
    error: str | None


class JobWithResults(Job):
    results: list[PickResult]


class JobLease(BaseModel):
    """`POST /api/jobs/{id}/heartbeat`: the lease now runs until `lease_expires_at`."""

    id: int
    lease_expires_at: IsoTime | None


class JobSummary(BaseModel):
    """A scan's job as the labelling UI shows it."""

    id: int
    status: str
    attempts: int
    error: str | None
    results: list[PickResult]


# -- grids -------------------------------------------------------------------------------------------


class PlaneSpec(BaseModel):
    point: Point3
    normal: Point3


class GridSpec(BaseModel):
    """A grid in the world frame, metres: cell (i, j) at
    origin + (i + stagger * (j mod 2)) * steps[0] * axes[0] + j * steps[1] * axes[1]."""

    origin: Point3
    axes: Annotated[list[Point3], Field(min_length=2, max_length=2)]
    steps: Annotated[list[Step], Field(min_length=2, max_length=2)]
    counts: Annotated[list[Count], Field(min_length=2, max_length=2)]
    plane: PlaneSpec
    stagger: Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)] = 0.0
    yaw: Finite = 0.0
    object_size: Annotated[list[Step], Field(min_length=3, max_length=3)] | None = None
    method: str = "ours"


class GridSuggestion(BaseModel):
    """One suggested pick: pixel, yaw, world position (metres) and cell index (i, j)."""

    u: float
    v: float
    yaw: float
    position: Vec3
    index: Index2
    score: float | None = None


class GridRenderOut(BaseModel):
    grid: GridSpec
    suggestions: list[GridSuggestion]


class GridSuggestOut(GridRenderOut):
    axis_support: dict[str, Any] = {}
    warnings: list[str] = []
    method: str = "ours"
    # one line for the labeller on what the suggestions rest on ("no depth: suggestions from the
    # image alone"), and which cues the scan had (depth share, appearance used, extent from the scan)
    notice: str | None = None
    evidence: dict[str, Any] = {}


class GridApplyOut(GridSuggestOut):
    template_id: int


# -- events on the WebSocket ---------------------------------------------------------------------------


class HelloEvent(BaseModel):
    type: Literal["hello"] = "hello"
    user: str
    role: str


class PingEvent(BaseModel):
    type: Literal["ping"] = "ping"


class ScanCreatedEvent(BaseModel):
    type: Literal["scan.created"] = "scan.created"
    scan_id: int
    cell: str | None
    product_id: int | None


class LabelsChangedEvent(BaseModel):
    type: Literal["labels.changed"] = "labels.changed"
    scan_id: int
    action: Literal["created", "updated", "deleted"]
    label_ids: list[int]
    by: str


class JobUpdatedEvent(BaseModel):
    type: Literal["job.updated"] = "job.updated"
    job_id: int
    scan_id: int
    status: JobStatusName
    worker: str | None = None
    results: list[PickResult] | None = None
    error: str | None = None


class ScanReopenedEvent(BaseModel):
    """A labeller took a submitted scan back before any robot claimed it: its job `job_id` left
    the queue (the next submit makes the scan's one job again)."""

    type: Literal["scan.reopened"] = "scan.reopened"
    scan_id: int
    job_id: int
    by: str


class ModelProgressEvent(BaseModel):
    type: Literal["model.progress"] = "model.progress"
    product_id: int
    done: int
    total: int
    status: Literal["ready"] | None = None


class ProductUpdatedEvent(BaseModel):
    type: Literal["product.updated"] = "product.updated"
    product_id: int
    requested_rotation: float | None  # None: the face was cleared


class SuggestionsReadyEvent(BaseModel):
    """Suggestions on arrival for a scan were computed: `ready` (GET .../suggestions) or `none`."""

    type: Literal["suggestions.ready"] = "suggestions.ready"
    scan_id: int
    status: Literal["ready", "none"]
    source: str | None = None  # "model:<version>" when an outside model posted them


Event = Annotated[
    HelloEvent
    | PingEvent
    | ScanCreatedEvent
    | LabelsChangedEvent
    | JobUpdatedEvent
    | ScanReopenedEvent
    | ModelProgressEvent
    | ProductUpdatedEvent
    | SuggestionsReadyEvent,
    Field(discriminator="type"),
]
