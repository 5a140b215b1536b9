"""Suggestions before any click: `GET /api/scans/{id}/suggestions`, `POST .../predictions`."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends

from pickgrid.api import suggestion_schemas as schemas
from pickgrid.api.deps import IdPath, Labeller, SessionDep, StateDep, require
from pickgrid.api.scan_data import camera_of, lift_pixel
from pickgrid.geometry import wrap_angle
from pickgrid.services import notify
from pickgrid.store import scans
from pickgrid.store import suggestions as store
from pickgrid.store.errors import Invalid
from pickgrid.store.models import Role, Scan, User

router = APIRouter(prefix="/api", tags=["suggestions"])

ASPECT_TOLERANCE = 0.01  # relative difference of width/height a prediction's image may have
ModelOrRobot = Annotated[User, Depends(require(Role.robot, Role.model))]


@router.get("/scans/{scan_id}/suggestions", response_model=schemas.SuggestionsOut)
def get_suggestions(
    session: SessionDep, _user: Labeller, scan_id: IdPath
) -> schemas.SuggestionsOut:
    """Suggestions offered before any click: repeat (earlier trays of the product) and models."""
    offered = store.offered(session, scan_id)
    return schemas.SuggestionsOut(
        status=offered.status,  # type: ignore[arg-type]
        reason=offered.reason,
        suggestions=[schemas.SuggestionOut(**item) for item in offered.suggestions],
    )


@router.post(
    "/scans/{scan_id}/predictions", status_code=201, response_model=schemas.PredictionsCreated
)
def post_predictions(
    state: StateDep,
    session: SessionDep,
    _user: ModelOrRobot,
    scan_id: IdPath,
    body: schemas.PredictionsIn,
) -> schemas.PredictionsCreated:
    """An external model's suggestions, in our form or as a Label Studio keypoint prediction."""
    scan = scans.get_scan(session, scan_id)
    picks = _picks(body, scan)
    depth = state.images.depth_m(scan)
    camera = camera_of(scan)
    items = [
        {**pick, "position": lift_pixel(camera, depth, pick["u"], pick["v"])} for pick in picks
    ]
    count = store.replace_predictions(session, scan, body.model_version, items)
    session.commit()
    notify.suggestions_ready(state.hub, scan.id, "ready", source=f"model:{body.model_version}")
    return schemas.PredictionsCreated(count=count)


def _picks(body: schemas.PredictionsIn, scan: Scan) -> list[dict[str, Any]]:
    """[{u, v, yaw, score}] in pixels of the scan; Invalid (422) for a point off the image."""
    if isinstance(body, schemas.OurPredictions):
        picks = [
            {"u": p.u, "v": p.v, "yaw": float(wrap_angle(p.yaw)), "score": p.score}
            for p in body.suggestions
        ]
    else:
        picks = [
            _from_label_studio(k, item, body.score, scan) for k, item in enumerate(body.result)
        ]
    for k, p in enumerate(picks):
        if not (-0.5 <= p["u"] <= scan.width - 0.5 and -0.5 <= p["v"] <= scan.height - 0.5):
            raise Invalid(
                f"suggestion {k} at (u={p['u']:.1f}, v={p['v']:.1f}) lies outside the "
                f"{scan.width}x{scan.height} image"
            )
    return picks


def _from_label_studio(
    k: int, item: schemas.KeypointResult, score: float | None, scan: Scan
) -> dict[str, Any]:
    """A keypoint result as a pick: x, y percent of the image -> pixel centres; yaw from meta."""
    labels = item.value.keypointlabels
    if labels and "pick" not in labels:
        raise Invalid(
            f"result {k}: keypointlabels {labels} has no 'pick'; only picks are suggestions"
        )
    given, ours = item.original_width / item.original_height, scan.width / scan.height
    if abs(given - ours) > ASPECT_TOLERANCE * ours:
        raise Invalid(
            f"result {k}: predicted on a {item.original_width}x{item.original_height} image, "
            f"the scan is {scan.width}x{scan.height}"
        )
    item_score = item.score if item.score is not None else score
    if item_score is None:
        raise Invalid(f"result {k}: no score (give the prediction's score or the result's)")
    return {
        "u": item.value.x / 100.0 * scan.width - 0.5,
        "v": item.value.y / 100.0 * scan.height - 0.5,
        "yaw": float(wrap_angle(item.meta.yaw if item.meta else 0.0)),
        "score": item_score,
    }
