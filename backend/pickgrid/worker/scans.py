"""A real cell's scans: capture the tray with the scene camera and upload it for labelling.

At start and after every job the worker photographs what is in front of it, so the labellers always
have the cell's current tray (the simulated cell's `demo` does the same with rendered trays).
"""

from __future__ import annotations

import logging
from typing import Any

from pickgrid.worker.camera import Camera
from pickgrid.worker.client import JobClient
from pickgrid.worker.errors import CameraError, ServerError
from pickgrid.worker.jobs import Job

logger = logging.getLogger(__name__)


class ScanUploader:
    """Uploads `camera` captures as `kind` scans of `cell` (and `product_id` when known)."""

    def __init__(
        self,
        client: JobClient,
        camera: Camera,
        cell: str | None = None,
        product_id: Any = None,
        kind: str = "pick",
    ) -> None:
        self.client = client
        self.camera = camera
        self.cell = cell
        self.product_id = product_id
        self.kind = kind
        self.uploaded: list[Any] = []

    def upload(self) -> Any:
        """Capture and upload one scan; returns its id, or None when the camera or server failed."""
        try:
            frame = self.camera.capture()
            created = self.client.upload_scan(
                frame.rgb,
                frame.depth_raw,
                frame.camera,
                kind=self.kind,
                product_id=self.product_id,
                cell=self.cell,
            )
        except (CameraError, ServerError) as exc:
            logger.error("scan upload failed: %s", exc, extra={"cell": self.cell})
            return None
        self.uploaded.append(created.id)
        logger.info("scan uploaded", extra={"scan_id": created.id, "cell": self.cell})
        return created.id

    def after_job(self, job: Job, results: list[dict[str, Any]]) -> None:
        self.upload()
