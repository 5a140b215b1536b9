"""Request and response bodies of the suggestions endpoints (the contract's second round).

Predictions come in our own form or as a Label Studio prediction for keypoints (docs/suggestions.md
gives the mapping): `PredictionsIn` accepts either.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from pickgrid.api.schemas import Finite, Strict

MAX_PREDICTIONS = 2000  # suggestions per posted prediction
Score = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
Percent = Annotated[float, Field(ge=0.0, le=100.0, allow_inf_nan=False)]
ModelVersion = Annotated[
    str, Field(min_length=1, max_length=100, pattern=r"^[^\x00-\x1f/]+$", examples=["v3"])
]
ImageSide = Annotated[int, Field(ge=1, le=100000)]


class SuggestionOut(BaseModel):
    u: float
    v: float
    yaw: float
    score: float
    source: str  # "repeat" or "model:<version>"
    position: list[float] | None = None


class SuggestionsOut(BaseModel):
    status: Literal["pending", "ready", "none"]
    reason: str | None = None
    suggestions: list[SuggestionOut]


class PredictedPick(Strict):
    u: Finite
    v: Finite
    yaw: Finite = 0.0
    score: Score


class OurPredictions(Strict):
    """pickgrid's own form: pixels (OpenCV convention), world yaw in radians, score 0..1."""

    model_version: ModelVersion
    suggestions: Annotated[list[PredictedPick], Field(max_length=MAX_PREDICTIONS)]


class KeypointValue(BaseModel):
    model_config = ConfigDict(extra="allow")
    x: Percent
    y: Percent
    keypointlabels: Annotated[list[str], Field(max_length=10)] | None = None


class KeypointMeta(BaseModel):
    model_config = ConfigDict(extra="allow")
    yaw: Finite = 0.0


class KeypointResult(BaseModel):
    """One Label Studio result item; only `keypointlabels` results are suggestions."""

    model_config = ConfigDict(extra="allow")
    type: Literal["keypointlabels"]
    original_width: ImageSide
    original_height: ImageSide
    value: KeypointValue
    meta: KeypointMeta | None = None
    score: Score | None = None


class LabelStudioPrediction(BaseModel):
    """A Label Studio prediction: x, y in percent of the image, yaw (radians) in `meta`."""

    model_config = ConfigDict(extra="allow")
    model_version: ModelVersion
    score: Score | None = None
    result: Annotated[list[KeypointResult], Field(max_length=MAX_PREDICTIONS)]


PredictionsIn = OurPredictions | LabelStudioPrediction


class PredictionsCreated(BaseModel):
    count: int
