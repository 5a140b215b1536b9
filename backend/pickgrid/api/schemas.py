"""Pydantic request and response bodies (tables live apart, in store/models.py).

The bodies the worker shares (jobs, results, products, grids, orientation, events) are defined in
`pickgrid.contract` and re-exported here, so that routes name every model as `schemas.X`.
"""

from __future__ import annotations

import math
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from pickgrid.contract import (
    GridApplyOut,
    GridRenderOut,
    GridSpec,
    GridSuggestOut,
    Job,
    JobLease,
    JobSummary,
    JobWithResults,
    ModelBuilt,
    Orientation,
    PickResult,
    ProductOut,
    ScanCreated,
)

__all__ = [  # the contract's models, used through this module by the routes
    "GridApplyOut",
    "GridRenderOut",
    "GridSuggestOut",
    "Job",
    "JobLease",
    "JobWithResults",
    "ModelBuilt",
    "Orientation",
    "PickResult",
    "ScanCreated",
]

MAX_ID = 2**31 - 1  # ids are 32-bit on every database we support
RowId = Annotated[int, Field(ge=1, le=MAX_ID)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
LabelKind = Literal["pick", "place"]
LabelStatusName = Literal["suggested", "accepted", "rejected"]
LabelSourceName = Literal["manual", "grid"]

_TWO_PI = 2.0 * math.pi


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# -- cameras and scans ---------------------------------------------------------------------------


class CameraIn(BaseModel):
    K: list[list[Finite]]
    depth_scale: Positive = 0.001
    T_world_camera: list[list[Finite]]
    distortion: list[Finite] | None = None


class ScanMeta(BaseModel):
    camera: CameraIn
    kind: LabelKind = "pick"
    product_id: RowId | str | None = None
    cell: Annotated[str, Field(min_length=1, max_length=120)] | None = None


class ScanOut(BaseModel):
    id: int
    width: int
    height: int
    kind: str
    status: str
    cell: str | None
    product_id: int | None
    product: ProductOut | None
    camera: dict[str, Any]
    created_at: datetime
    leased_to: str | None = None
    lease_expires_at: datetime | None = None
    grid_state: dict[str, Any] | None = None
    grid_version: int = 0  # counts the writes of grid_state (PUT /api/scans/{id}/grid)
    job: JobSummary | None = None


class LeaseIn(Strict):
    lease_seconds: Annotated[float, Field(gt=0, le=86400)] | None = None
    skip: Annotated[list[RowId], Field(max_length=1000)] = []


class EventLogged(BaseModel):
    id: int


class ScanEventIn(Strict):
    type: Literal["shown", "left", "tools"]
    tools: dict[str, bool] = {}


# -- labels ----------------------------------------------------------------------------------------


class LabelIn(Strict):
    kind: LabelKind
    u: Finite
    v: Finite
    yaw: Finite = 0.0
    status: LabelStatusName | None = None
    source: LabelSourceName | None = None
    grid_index: (
        Annotated[
            list[Annotated[int, Field(ge=-100000, le=100000)]], Field(min_length=2, max_length=2)
        ]
        | None
    ) = None
    position: Annotated[list[Finite], Field(min_length=3, max_length=3)] | None = None
    # the client's key of this label: sending the same create again returns the label it made
    client_key: (
        Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$")] | None
    ) = None


class LabelsIn(Strict):
    labels: Annotated[list[LabelIn], Field(min_length=1, max_length=5000)]


class LabelPatch(Strict):
    u: Finite | None = None
    v: Finite | None = None
    yaw: Finite | None = None
    status: LabelStatusName | None = None


class LabelPatchItem(LabelPatch):
    id: RowId


class LabelPatches(Strict):
    labels: Annotated[list[LabelPatchItem], Field(min_length=1, max_length=5000)]


class LabelIds(Strict):
    ids: Annotated[list[RowId], Field(min_length=1, max_length=5000)]


class LabelOut(BaseModel):
    id: int
    scan_id: int
    kind: str
    u: float
    v: float
    yaw: float
    status: str
    source: str
    grid_index: list[int] | None
    position: list[float] | None
    created_at: datetime
    updated_at: datetime

    @field_validator("yaw")
    @classmethod
    def _wrap(cls, value: float) -> float:
        return math.pi - (math.pi - value) % _TWO_PI  # wrap_angle's (-pi, pi], without numpy


class BulkStatusIn(Strict):
    ids: Annotated[list[RowId], Field(min_length=1, max_length=5000)]
    status: LabelStatusName


class Deleted(BaseModel):
    deleted: int


class SubmitOut(BaseModel):
    job_id: int


# -- grid ------------------------------------------------------------------------------------------


Pixel = Annotated[float, Field(ge=-1e5, le=1e5, allow_inf_nan=False)]


class SeedIn(BaseModel):
    u: Pixel
    v: Pixel
    yaw: Finite = 0.0


class ObjectSize(BaseModel):
    width: Positive
    length: Positive
    height: Positive


class GridSuggestIn(BaseModel):
    seeds: Annotated[list[SeedIn], Field(min_length=2, max_length=1000)]
    object: ObjectSize | None = None
    method: Literal["ours", "thesis"] = "ours"
    snap: bool = True


class GridRenderIn(BaseModel):
    grid: GridSpec
    snap: bool = False


class GridTemplateIn(Strict):
    name: Annotated[str, Field(min_length=1, max_length=200)] = "grid"
    scan_id: RowId | None = None
    grid: GridSpec


class GridTemplateOut(BaseModel):
    id: int
    name: str
    scan_id: int | None
    product_id: int | None
    grid: GridSpec
    created_at: datetime


class GridStateIn(Strict):
    """The grid tool's state on one scan: the grid (as from suggest/render) and the UI's extras."""

    grid: dict[str, Any] | None
    yaw_offset: Finite = 0.0
    # the grid_version this write is based on (None: write whatever the scan holds)
    version: Annotated[int, Field(ge=0, le=MAX_ID)] | None = None


class GridStateCurrent(BaseModel):
    grid_state: dict[str, Any] | None
    grid_version: int


class GridStateConflict(BaseModel):
    """409 of a grid write: based on an older version, with the grid as it is now (`current`), or
    refused because another labeller holds the scan's lease (no `current`)."""

    detail: str
    current: GridStateCurrent | None = None


class GridApplyIn(Strict):
    template_id: RowId | None = None
    seeds: list[SeedIn] | None = None


# -- products and orientation ------------------------------------------------------------------------


class ProductIn(BaseModel):
    name: Annotated[str, Field(min_length=1, max_length=200)]
    width: Positive
    length: Positive
    height: Positive


class FaceIn(Strict):
    angle: Finite | None = None
    ring_x: Finite | None = None
    ring_y: Finite | None = None
    clear: bool = False  # no face chosen any more (the labeller undid the first choice)


class ModelViewIn(BaseModel):
    T_world_gripper: list[list[Finite]]


class ModelMeta(BaseModel):
    camera: CameraIn
    views: Annotated[list[ModelViewIn], Field(min_length=1)]


class OrientMeta(BaseModel):
    camera: CameraIn
    T_world_gripper: list[list[Finite]]
    method: Literal["ours", "thesis"] = "ours"


# -- jobs ------------------------------------------------------------------------------------------


class ClaimIn(BaseModel):
    worker: Annotated[str, Field(min_length=1, max_length=120)]
    lease_seconds: Annotated[float, Field(gt=0, le=3600)] = 30.0


class WorkerIn(BaseModel):
    worker: Annotated[str, Field(min_length=1, max_length=120)]
    lease_seconds: Annotated[float, Field(gt=0, le=3600)] = 30.0


class PickResultIn(PickResult):
    """One pick's outcome as the worker reports it (extras such as `attempted` are kept)."""

    label_id: RowId  # type: ignore[assignment]
    success: bool
    measured_yaw: Finite | None = None
    place_yaw: Finite | None = None
    error: str | None = None


class CompleteIn(BaseModel):
    worker: Annotated[str, Field(min_length=1, max_length=120)]
    results: Annotated[list[PickResultIn], Field(max_length=5000)]


class FailIn(BaseModel):
    worker: Annotated[str, Field(min_length=1, max_length=120)]
    error: Annotated[str, Field(max_length=10000)]
    retry: bool = False
    halt: bool = Field(
        default=False,
        description="claim nothing more until an admin clears it (e.g. a product is still held)",
    )


# -- users -----------------------------------------------------------------------------------------


class ApmRow(BaseModel):
    """Annotations per minute of one labeller under one condition (grid tool, orientation on)."""

    labeller: str
    grid: bool
    orient: bool
    period: str
    minutes: float
    seconds: float
    scans: int
    annotations: int
    successful: int
    accurate: int
    inaccurate: int
    successful_apm: float | None
    accurate_apm: float | None
    inaccurate_apm: float | None


class ApmOut(BaseModel):
    bucket: str
    rows: list[ApmRow]


class MeOut(BaseModel):
    id: int
    name: str
    role: str
    keymap: dict[str, Any] | None


class KeymapIn(Strict):
    keymap: dict[str, Annotated[str, Field(max_length=40)]]


class TokenIn(Strict):
    name: Annotated[str, Field(min_length=1, max_length=120)]
    role: Literal["admin", "labeller", "robot", "model"]
    worker: Annotated[
        str | None,
        Field(
            min_length=1,
            max_length=120,
            description="robot tokens: the cell/worker name this token acts as, and only that",
        ),
    ] = None


class TokenOut(BaseModel):
    id: int
    name: str
    role: str
    token: str
    worker: str | None = None


class WorkerOut(BaseModel):
    id: int
    name: str
    worker: str | None
    halted: str | None
