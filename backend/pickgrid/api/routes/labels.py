"""Labels: create, list, patch, delete, in bulk too; and submitting a scan's accepted picks as a job."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response
from sqlalchemy.orm import Session

from pickgrid.api import schemas
from pickgrid.api.deps import AnyRole, IdPath, Labeller, SessionDep, StateDep
from pickgrid.api.scan_data import ScanImages, camera_of, lift_pixel
from pickgrid.api.views import label_out, labels_json, product_out
from pickgrid.geometry import wrap_angle
from pickgrid.store import events, jobs, labels, scans
from pickgrid.store.models import Label, LabelStatus, Scan, User

router = APIRouter(prefix="/api", tags=["labels"])


def _changed(state: StateDep, scan_id: int, user: User, action: str, ids: list[int]) -> None:
    state.hub.publish("labels.changed", scan_id=scan_id, action=action, label_ids=ids, by=user.name)


@router.post("/scans/{scan_id}/labels", status_code=201, response_model=schemas.LabelOut)
def create_label(
    state: StateDep, session: SessionDep, user: Labeller, scan_id: IdPath, body: schemas.LabelIn
) -> schemas.LabelOut:
    scan = scans.scan_for_editing(session, scan_id, user)
    (label,) = labels.create_labels(session, scan, [body.model_dump()], user.id)
    session.commit()
    _changed(state, scan_id, user, "created", [label.id])
    return label_out(label)


@router.post("/scans/{scan_id}/labels/bulk", status_code=201, response_model=list[schemas.LabelOut])
def create_labels(
    state: StateDep, session: SessionDep, user: Labeller, scan_id: IdPath, body: schemas.LabelsIn
) -> list[schemas.LabelOut]:
    scan = scans.scan_for_editing(session, scan_id, user)
    created = labels.create_labels(
        session, scan, [item.model_dump() for item in body.labels], user.id
    )
    session.commit()
    _changed(state, scan_id, user, "created", [label.id for label in created])
    return [label_out(label) for label in created]


@router.get("/scans/{scan_id}/labels", response_model=list[schemas.LabelOut])
def list_labels(session: SessionDep, _user: AnyRole, scan_id: IdPath) -> Response:
    scans.get_scan(session, scan_id)
    return Response(labels_json(session, scan_id), media_type="application/json")


def _patch(
    state: StateDep, session: Session, user: User, changes: list[dict[str, Any]]
) -> list[Label]:
    for change in changes:
        scans.scan_for_editing(session, labels.get_label(session, change["id"]).scan_id, user)
    patched = labels.patch_labels(session, changes, user.id)
    session.commit()
    for scan_id in {label.scan_id for label in patched}:
        _changed(
            state,
            scan_id,
            user,
            "updated",
            [label.id for label in patched if label.scan_id == scan_id],
        )
    return patched


@router.patch("/labels/{label_id}", response_model=schemas.LabelOut)
def patch_label(
    state: StateDep, session: SessionDep, user: Labeller, label_id: IdPath, body: schemas.LabelPatch
) -> schemas.LabelOut:
    (label,) = _patch(state, session, user, [{"id": label_id, **body.model_dump()}])
    return label_out(label)


@router.patch("/labels", response_model=list[schemas.LabelOut])
def patch_labels(
    state: StateDep, session: SessionDep, user: Labeller, body: schemas.LabelPatches
) -> list[schemas.LabelOut]:
    """Move, rotate, accept or reject a group of labels in one request (all or nothing)."""
    return [
        label_out(label)
        for label in _patch(state, session, user, [item.model_dump() for item in body.labels])
    ]


@router.post("/labels/status", response_model=list[schemas.LabelOut])
def set_status(
    state: StateDep, session: SessionDep, user: Labeller, body: schemas.BulkStatusIn
) -> list[schemas.LabelOut]:
    """Accept or reject labels by id."""
    changes = [{"id": label_id, "status": body.status} for label_id in body.ids]
    return [label_out(label) for label in _patch(state, session, user, changes)]


def _delete(state: StateDep, session: Session, user: User, ids: list[int]) -> int:
    for label_id in ids:
        scans.scan_for_editing(session, labels.get_label(session, label_id).scan_id, user)
    deleted = labels.delete_labels(session, ids, user.id)
    scan_ids = {label.scan_id for label in deleted}
    session.commit()
    for scan_id in scan_ids:
        _changed(
            state,
            scan_id,
            user,
            "deleted",
            [label.id for label in deleted if label.scan_id == scan_id],
        )
    return len(deleted)


@router.delete("/labels/{label_id}", status_code=204)
def delete_label(
    state: StateDep, session: SessionDep, user: Labeller, label_id: IdPath
) -> Response:
    _delete(state, session, user, [label_id])
    return Response(status_code=204)


@router.post("/labels/delete", response_model=schemas.Deleted)
def delete_labels(
    state: StateDep, session: SessionDep, user: Labeller, body: schemas.LabelIds
) -> schemas.Deleted:
    return schemas.Deleted(deleted=_delete(state, session, user, list(dict.fromkeys(body.ids))))


def _job_payload(session: Session, images: ScanImages, scan: Scan) -> dict[str, Any]:
    """The picks (with world positions lifted from depth) and place targets of a scan's accepted labels."""
    camera = camera_of(scan)
    depth_m = images.depth_m(scan)
    accepted = [
        label
        for label in labels.list_labels(session, scan.id)
        if label.status == LabelStatus.accepted.value
    ]

    def target(label: Label) -> dict[str, Any]:
        position = label.position or lift_pixel(camera, depth_m, label.u, label.v)
        return {
            "label_id": label.id,
            "u": label.u,
            "v": label.v,
            "yaw": wrap_angle(label.yaw),
            "position": position,
            "grid_index": label.grid_index,
        }

    picks = [target(label) for label in accepted if label.kind == "pick"]
    places = [target(label) for label in accepted if label.kind == "place"]
    return {
        "picks": [pick for pick in picks if pick["position"] is not None],
        "unlocatable": [pick["label_id"] for pick in picks if pick["position"] is None],
        "places": [place for place in places if place["position"] is not None],
        "product": product_out(scan.product).model_dump() if scan.product else None,
        "cell": scan.cell.name if scan.cell else None,
        "cell_config": scan.cell.config if scan.cell else {},
        "camera": scan.camera,
    }


@router.post("/scans/{scan_id}/submit", status_code=201, response_model=schemas.SubmitOut)
def submit_scan(
    state: StateDep, session: SessionDep, user: Labeller, scan_id: IdPath
) -> schemas.SubmitOut:
    """Send the scan's accepted labels to the robot queue as one job (409: none, or already sent)."""
    scan = scans.scan_for_editing(session, scan_id, user)
    job = jobs.submit(
        session, scan, _job_payload(session, state.images, scan), state.settings.job_max_attempts
    )
    events.record(
        session, "scan.submitted", user.id, scan.id, job_id=job.id, picks=len(job.payload["picks"])
    )
    session.commit()
    state.hub.publish("job.updated", job_id=job.id, scan_id=scan.id, status=job.status)
    return schemas.SubmitOut(job_id=job.id)
