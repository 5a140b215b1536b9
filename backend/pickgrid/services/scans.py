"""Scan uploads (decode and check both images, then write the blobs and the row together or
neither), and a labeller's own review: reopen a submitted scan, their submissions, the queue count."""

from __future__ import annotations

from concurrent import futures

import numpy as np
from fastapi import UploadFile
from sqlalchemy.orm import Session

from pickgrid.api import review_schemas, schemas
from pickgrid.api.deps import AppState
from pickgrid.api.errors import UploadError
from pickgrid.api.forms import check_same_size
from pickgrid.api.uploads import decode_colour, decode_depth, encode_png, parse_meta, read_upload
from pickgrid.api.views import scan_out
from pickgrid.config import Settings
from pickgrid.geometry import CameraModel
from pickgrid.services import notify
from pickgrid.store import review, scans, suggestions
from pickgrid.store.blobs import BlobWriter
from pickgrid.store.models import JobStatus, User


def _product_id(raw: int | str | None) -> int | None:
    if raw is None or isinstance(raw, int):
        return raw
    if raw.isascii() and raw.isdigit():  # ASCII digits only: '١٢' is no id
        return int(raw)
    raise UploadError(422, f"meta.product_id: expected a product id, got {raw!r}")


DECODERS = futures.ThreadPoolExecutor(4, thread_name_prefix="upload-depth")  # depth decoding


def _read_depth(depth: UploadFile, settings: Settings) -> tuple[bytes, np.ndarray]:
    depth_bytes = read_upload(depth, "depth", settings.max_upload_bytes)
    return depth_bytes, decode_depth(depth_bytes, "depth", settings.max_image_pixels)


def upload(
    state: AppState,
    session: Session,
    user: User,
    rgb: UploadFile,
    depth: UploadFile | None,
    meta: str,
) -> schemas.ScanCreated:
    """Store a scan (colour PNG/JPEG, 16-bit depth PNG, camera in `meta`); nothing is left on error.

    A scan without a depth file (an RGB-only camera) is stored with the all-zero depth image it means
    (CONTRACT.md), so every reader of a scan sees one shape.
    """
    settings = state.settings
    parsed = parse_meta(meta, schemas.ScanMeta)
    camera = CameraModel.from_dict(parsed.camera.model_dump())
    rgb_bytes = read_upload(rgb, "rgb", settings.max_upload_bytes)
    # the depth is read and decoded on another thread meanwhile (OpenCV lets go of the GIL);
    # the colour's error, if any, is still the one reported
    depth_job = None if depth is None else DECODERS.submit(_read_depth, depth, settings)
    try:
        colour = decode_colour(rgb_bytes, "rgb", settings.max_image_pixels)
    except BaseException:
        if depth_job is not None:
            futures.wait([depth_job])  # it reads the upload, which is closed after the request
        raise
    if depth_job is None:
        depth_raw = np.zeros(colour.shape[:2], np.uint16)
        depth_bytes = encode_png(depth_raw)
    else:
        depth_bytes, depth_raw = depth_job.result()
    check_same_size(colour, depth_raw)
    writer = BlobWriter(state.blobs, session)
    try:
        rgb_type = "image/png" if rgb_bytes[:4] == b"\x89PNG" else "image/jpeg"
        rgb_blob, depth_blob = writer.put_all([(rgb_bytes, rgb_type), (depth_bytes, "image/png")])
        scan = scans.create_scan(
            session,
            width=colour.shape[1],
            height=colour.shape[0],
            camera=camera.to_dict(),
            rgb_blob=rgb_blob,
            depth_blob=depth_blob,
            kind=parsed.kind,
            product_id=_product_id(parsed.product_id),
            cell=parsed.cell,
            created_by=user.id,
        )
        compute_suggestions = suggestions.prepare_repeat(session, scan)
        writer.commit()
    except BaseException:
        session.rollback()
        writer.rollback_files()
        raise
    notify.scan_created(state.hub, scan.id, parsed.cell, scan.product_id)
    if compute_suggestions and state.repeat is not None:
        state.repeat.submit(scan.id)  # in the background: the upload does not wait for it
    return schemas.ScanCreated(id=scan.id, width=scan.width, height=scan.height)


def reopen(state: AppState, session: Session, user: User, scan_id: int) -> schemas.ScanOut:
    """Give a submitted scan back to its labeller (its job leaves the queue); `scan.reopened`."""
    reopened = review.reopen(session, scan_id, user, state.settings.labeller_lease_seconds)
    out = scan_out(session, reopened.scan)
    session.commit()
    notify.scan_reopened(state.hub, scan_id, reopened.withdrawn_job_id, user.name)
    return out


def submissions(session: Session, user: User, limit: int) -> list[review_schemas.SubmissionOut]:
    return [_submission_out(s) for s in review.recent_submissions(session, user.id, limit)]


def _submission_out(s: review.Submission) -> review_schemas.SubmissionOut:
    job = s.job
    return review_schemas.SubmissionOut(
        scan_id=s.scan_id,
        submitted_at=s.submitted_at,
        picks=s.picks,
        job_id=job.id if job else None,
        job_status=job.status if job else None,
        outcome=_outcome(s),
        succeeded=s.succeeded,
        failed=s.failed,
        error=(job.error if job and job.error else "; ".join(s.reasons)) or None,
        taken_at=job.claimed_at if job else None,
        worker=job.worker if job else None,
        reopenable=review.reopenable(job),
    )


def _outcome(s: review.Submission) -> review_schemas.Outcome:
    """The submission in one word: a done job whose picks all failed is `failed`, not done."""
    job = s.job
    if job is None:
        return "reopened"
    if job.status == JobStatus.queued.value:
        return "waiting"
    if job.status == JobStatus.running.value:
        return "running"
    if job.status == JobStatus.failed.value or (s.failed and not s.succeeded):
        return "failed"
    return "partly failed" if s.failed else "succeeded"


def queue_count(session: Session, user: User) -> review_schemas.QueueOut:
    waiting, mine = review.count_available(session, user.id)
    return review_schemas.QueueOut(waiting=waiting, mine=mine)
