"""Export of the labelled data for training: COCO-keypoints-style JSON or JSONL, with the images.

Only accepted labels of scans that were submitted are exported. `export_dataset` writes a directory
(the command line); `export_lines` yields the annotation file alone, one line per scan, for the
browser's download (`GET /api/export`), images referenced by their scan's address. Each pick is a one-keypoint
annotation `[u, v, 2]` with its orientation (label yaw in the image, the product's requested rotation,
the yaw the robot measured in hand) and the robot's outcome.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session
from tqdm import tqdm

from pickgrid.config import Settings
from pickgrid.store.blobs import BlobStore
from pickgrid.store.db import make_engine, make_session_factory
from pickgrid.store.models import Cell, Job, Label, PickResult, Product, Scan, ScanStatus

CATEGORIES = [
    {"id": 1, "name": "pick", "supercategory": "label", "keypoints": ["pick"], "skeleton": []},
    {"id": 2, "name": "place", "supercategory": "label", "keypoints": ["place"], "skeleton": []},
]
CATEGORY_ID = {"pick": 1, "place": 2}


def _scans(
    session: Session,
    cell: str | None,
    product_id: int | None,
    since: datetime | None,
    until: datetime | None,
) -> list[Scan]:
    query = (
        select(Scan).where(Scan.status != ScanStatus.new.value).order_by(Scan.created_at, Scan.id)
    )
    if cell:
        query = query.join(Cell, Scan.cell_id == Cell.id).where(Cell.name == cell)
    if product_id is not None:
        query = query.where(Scan.product_id == product_id)
    if since is not None:
        query = query.where(Scan.created_at >= since)
    if until is not None:
        query = query.where(Scan.created_at <= until)
    return list(session.scalars(query))


def _outcomes(session: Session, scan_id: int) -> dict[int, PickResult]:
    job = session.scalar(select(Job).where(Job.scan_id == scan_id))
    if job is None:
        return {}
    results = session.scalars(select(PickResult).where(PickResult.job_id == job.id))
    return {r.label_id: r for r in results if r.label_id is not None}


def _annotation(
    label: Label, scan: Scan, product: Product | None, outcome: PickResult | None, ann_id: int
) -> dict[str, Any]:
    fx = scan.camera["K"][0][0]
    half = 10.0
    if product is not None and label.position is not None:
        depth = max(abs(scan.camera["T_world_camera"][2][3] - label.position[2]), 1e-3)
        half = 0.5 * max(product.width, product.length) * fx / depth
    return {
        "id": ann_id,
        "image_id": scan.id,
        "category_id": CATEGORY_ID.get(label.kind, 1),
        "keypoints": [label.u, label.v, 2],
        "num_keypoints": 1,
        "bbox": [label.u - half, label.v - half, 2 * half, 2 * half],
        "area": 4 * half * half,
        "iscrowd": 0,
        "label_id": label.id,
        "source": label.source,
        "position": label.position,
        "grid_index": label.grid_index,
        "orientation": {
            "yaw": label.yaw,
            "requested_rotation": product.requested_rotation if product else None,
            "measured_yaw": outcome.measured_yaw if outcome else None,
            "place_yaw": outcome.place_yaw if outcome else None,
        },
        "outcome": None
        if outcome is None
        else {"success": outcome.success, "error": outcome.error, **(outcome.extra or {})},
    }


def _records(
    session: Session,
    blobs: BlobStore | None,
    scans: list[Scan],
    images_dir: Path | None,
    progress: bool,
) -> Iterator[tuple[dict[str, Any], list[dict[str, Any]]]]:
    """(image, annotations) per scan; the images are written under `images_dir` when given, else
    named by their API address."""
    ann_id = 0
    for scan in tqdm(scans, desc="exporting scans", unit="scan", disable=not progress):
        if images_dir is None or blobs is None:
            rgb_name, depth_name = f"/api/scans/{scan.id}/rgb", f"/api/scans/{scan.id}/depth"
        else:
            rgb_name = f"images/{scan.id:06d}_rgb.png"
            depth_name = f"images/{scan.id:06d}_depth.png"
            (images_dir / Path(rgb_name).name).write_bytes(blobs.read(scan.rgb_blob))
            (images_dir / Path(depth_name).name).write_bytes(blobs.read(scan.depth_blob))
        product = session.get(Product, scan.product_id) if scan.product_id else None
        outcomes = _outcomes(session, scan.id)
        labels = session.scalars(
            select(Label)
            .where(Label.scan_id == scan.id, Label.status == "accepted")
            .order_by(Label.id)
        )
        annotations = []
        for label in labels:
            ann_id += 1
            annotations.append(_annotation(label, scan, product, outcomes.get(label.id), ann_id))
        image = {
            "id": scan.id,
            "file_name": rgb_name,
            "depth_file_name": depth_name,
            "width": scan.width,
            "height": scan.height,
            "camera": scan.camera,
            "cell": scan.cell.name if scan.cell else None,
            "product_id": scan.product_id,
            "product": product.name if product else None,
            "date_captured": scan.created_at.isoformat(),
        }
        yield image, annotations


def export_scan_ids(
    session: Session,
    cell: str | None = None,
    product_id: int | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
) -> list[int]:
    """The ids of the scans an export with these filters holds, in export order."""
    return [scan.id for scan in _scans(session, cell, product_id, since, until)]


def _info() -> dict[str, Any]:
    return {
        "description": "pickgrid labels",
        "version": "1",
        "date_created": datetime.now().isoformat(),
    }


def export_lines(
    sessions: Callable[[], Session], scan_ids: list[int], fmt: str, chunk: int = 50
) -> Iterator[str]:
    """The annotation file of the scans `scan_ids`, as text with exactly one line per scan before
    its end (a reader can count lines for progress): JSONL one record per line, COCO one image per
    line, then the annotations and categories. Reads in its own sessions, `chunk` scans at a time."""
    if fmt not in ("coco", "jsonl"):
        raise ValueError(f"format must be coco or jsonl, got {fmt!r}")
    annotations: list[dict[str, Any]] = []
    if fmt == "coco":
        yield '{"info": ' + json.dumps(_info()) + ', "images": [\n'
    ann_offset = image_count = 0
    for start in range(0, len(scan_ids), chunk):
        with sessions() as session:
            ids = scan_ids[start : start + chunk]
            scans = list(session.scalars(select(Scan).where(Scan.id.in_(ids)).order_by(Scan.id)))
            scans.sort(key=lambda scan: ids.index(scan.id))
            for image, anns in _records(session, None, scans, None, progress=False):
                for ann in anns:
                    ann_offset += 1
                    ann["id"] = ann_offset
                if fmt == "jsonl":
                    yield json.dumps({**image, "annotations": anns}) + "\n"
                    continue
                yield ("," if image_count else "") + json.dumps(image) + "\n"
                annotations.extend(anns)
                image_count += 1
    if fmt == "coco":
        tail = {"annotations": annotations, "categories": CATEGORIES}
        yield "], " + json.dumps(tail)[1:] + "\n"


def _utc_time(text: str | None) -> datetime | None:
    """An ISO time; one without a zone is taken as UTC."""
    if not text:
        return None
    moment = datetime.fromisoformat(text)
    return moment.replace(tzinfo=UTC) if moment.tzinfo is None else moment


def export_dataset(
    settings: Settings,
    out: str | Path,
    fmt: str = "coco",
    cell: str | None = None,
    product_id: int | None = None,
    since: str | None = None,
    until: str | None = None,
    progress: bool = True,
) -> dict[str, int]:
    """Write the dataset under `out` (images/ and annotations.json or labels.jsonl); return counts."""
    if fmt not in ("coco", "jsonl"):
        raise ValueError(f"format must be coco or jsonl, got {fmt!r}")
    out = Path(out)
    images_dir = out / "images"
    images_dir.mkdir(parents=True, exist_ok=True)
    engine = make_engine(settings.resolved_database_url)
    blobs = BlobStore(settings.blob_dir)
    since_dt, until_dt = (_utc_time(text) for text in (since, until))
    images, annotations = [], []
    with make_session_factory(engine)() as session:
        scans = _scans(session, cell, product_id, since_dt, until_dt)
        if fmt == "jsonl":
            with (out / "labels.jsonl").open("w") as fh:
                for image, anns in _records(session, blobs, scans, images_dir, progress):
                    fh.write(json.dumps({**image, "annotations": anns}) + "\n")
                    images.append(image)
                    annotations.extend(anns)
        else:
            for image, anns in _records(session, blobs, scans, images_dir, progress):
                images.append(image)
                annotations.extend(anns)
            coco = {
                "info": {
                    "description": "pickgrid labels",
                    "version": "1",
                    "date_created": datetime.now().isoformat(),
                },
                "images": images,
                "annotations": annotations,
                "categories": CATEGORIES,
            }
            (out / "annotations.json").write_text(json.dumps(coco, indent=1))
    engine.dispose()
    return {"images": len(images), "annotations": len(annotations)}
