"""The training export as a download (admin): COCO keypoints or JSONL, streamed one scan per line.

`X-Export-Scans` says how many scans (lines before the end) the file holds, so that the browser can
show the download's progress while the body streams in.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Query
from fastapi.responses import StreamingResponse

from pickgrid.api.deps import Admin, SessionDep, StateDep
from pickgrid.store.export import export_lines, export_scan_ids

router = APIRouter(prefix="/api", tags=["export"])

MEDIA = {"coco": "application/json", "jsonl": "application/x-ndjson"}
SUFFIX = {"coco": "json", "jsonl": "jsonl"}
SCANS_HEADER = "X-Export-Scans"


@router.get(
    "/export",
    response_class=StreamingResponse,
    responses={200: {"content": {m: {} for m in MEDIA.values()}}},
)
def export(
    state: StateDep,
    session: SessionDep,
    _admin: Admin,
    format: Literal["coco", "jsonl"] = "coco",
    cell: Annotated[str, Query(max_length=120)] | None = None,
    product_id: Annotated[int, Query(ge=1, le=2**31 - 1)] | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
) -> StreamingResponse:
    """The accepted labels of submitted scans with the robot's outcomes, as a file to save."""
    since, until = (m.replace(tzinfo=UTC) if m and m.tzinfo is None else m for m in (since, until))
    scan_ids = export_scan_ids(session, cell, product_id, since, until)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    headers = {
        "Content-Disposition": f'attachment; filename="pickgrid-{format}-{stamp}.{SUFFIX[format]}"',
        SCANS_HEADER: str(len(scan_ids)),
        "Cache-Control": "no-store",
    }
    lines = export_lines(state.sessions, scan_ids, format)
    return StreamingResponse(lines, media_type=MEDIA[format], headers=headers)
