"""Pydantic request and response bodies (tables live apart, in store/models.py)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from pickgrid.geometry import wrap_angle

MAX_ID = 2**31 - 1  # ids are 32-bit on every database we support
RowId = Annotated[int, Field(ge=1, le=MAX_ID)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
LabelKind = Literal["pick", "place"]
LabelStatusName = Literal["suggested", "accepted", "rejected"]
LabelSourceName = Literal["manual", "grid"]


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


class ScanCreated(BaseModel):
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


class PickResultOut(BaseModel):
    label_id: int | None
    success: bool
    measured_yaw: float | None
    place_yaw: float | None
    error: str | None
    extra: dict[str, Any] = {}


class JobSummary(BaseModel):
    id: int
    status: str
    attempts: int
    error: str | None
    results: list[PickResultOut]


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
    job: JobSummary | None = None


class LeaseIn(Strict):
    lease_seconds: Annotated[float, Field(gt=0, le=86400)] | None = None
    skip: Annotated[list[RowId], Field(max_length=1000)] = []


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
        return wrap_angle(value)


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
    grid: dict[str, Any]
    snap: bool = False


class GridTemplateIn(Strict):
    name: Annotated[str, Field(min_length=1, max_length=200)] = "grid"
    scan_id: RowId | None = None
    grid: dict[str, Any]


class GridTemplateOut(BaseModel):
    id: int
    name: str
    scan_id: int | None
    product_id: int | None
    grid: dict[str, Any]
    created_at: datetime


class GridStateIn(Strict):
    """The grid tool's state on one scan: the grid (as from suggest/render) and the UI's extras."""

    grid: dict[str, Any] | None
    yaw_offset: Finite = 0.0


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


class PickResultIn(BaseModel):
    model_config = ConfigDict(extra="allow")
    label_id: RowId
    success: bool
    measured_yaw: Finite | None = None
    place_yaw: Finite | None = None
    error: str | None = None


class CompleteIn(BaseModel):
    worker: Annotated[str, Field(min_length=1, max_length=120)]
    results: list[PickResultIn]


class FailIn(BaseModel):
    worker: Annotated[str, Field(min_length=1, max_length=120)]
    error: Annotated[str, Field(max_length=10000)]
    retry: bool = False


# -- users -----------------------------------------------------------------------------------------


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


class TokenOut(BaseModel):
    id: int
    name: str
    role: str
    token: str
