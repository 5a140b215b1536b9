"""The simulated cell's side of the demo: it plays the robot that fills the queue.

With `--robot sim --camera sim` the worker process also acts as the cell's operator: at start it makes
sure the cell's product exists on the server (with its object scan uploaded as the model when the
server can build one, and the cell's requested rotation when the token may set it), uploads a scan
of the tray, and after every job refills the tray and uploads a fresh scan - so a new user sees the
whole loop: scan -> labels -> job -> picks -> outcomes -> next scan.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Any

from pickgrid import contract
from pickgrid.sim.cell import SimCell
from pickgrid.worker.client import JobClient
from pickgrid.worker.errors import ServerError
from pickgrid.worker.jobs import Job

logger = logging.getLogger(__name__)


class Demo:
    """Keeps the queue fed from `cell`; `scans` caps the tray scans uploaded (None = no cap).

    report_path : when given, the cell's truth (placements, orientation errors) is written there
        as JSON after every job, for end-to-end tests and the curious.
    """

    def __init__(
        self,
        client: JobClient,
        cell: SimCell,
        scans: int | None = None,
        report_path: str | Path | None = None,
    ) -> None:
        self.client = client
        self.cell = cell
        self.scans_left = scans
        self.report_path = Path(report_path) if report_path else None
        self.product: contract.ProductOut | None = None
        self.uploaded: list[Any] = []

    def start(self) -> None:
        self.product = self.ensure_product()
        self.write_report()
        self.upload_scan()

    def after_job(self, job: Job, results: list[dict[str, Any]]) -> None:
        self.write_report()
        if self.scans_left is not None and self.scans_left <= 0:
            return
        self.cell.refill()
        self.upload_scan()

    # -- steps -----------------------------------------------------------------------------------

    def ensure_product(self) -> contract.ProductOut | None:
        spec = self.cell.spec
        try:
            found = [p for p in self.client.list_products() if p.name == spec.product_name]
            product = (
                found[0]
                if found
                else self.client.create_product(spec.product_name, *spec.product_size)
            )
        except ServerError as exc:
            logger.error("demo: cannot find or create the product: %s", exc)
            return None
        if not product.has_model:
            product = self._upload_model(product)
        if product.requested_rotation is None and spec.requested_rotation is not None:
            try:
                product = self.client.set_requested_rotation(product.id, spec.requested_rotation)
            except ServerError as exc:
                logger.warning("demo: cannot set the requested rotation (%s); a labeller can", exc)
        logger.info(
            "demo product ready",
            extra={"product_id": product.id, "has_model": product.has_model},
        )
        return product

    def _upload_model(self, product: contract.ProductOut) -> contract.ProductOut:
        camera, views = self.cell.model_views()
        try:
            summary = self.client.upload_model(product.id, camera, views)
            logger.info(
                "demo: object model uploaded",
                extra={"product_id": product.id, "summary": summary.model_dump()},
            )
            return self.client.get_product(product.id)
        except ServerError as exc:
            logger.warning(
                "demo: the server could not build an object model (%s); picks will not be oriented",
                exc,
            )
            return product

    def upload_scan(self) -> Any:
        if self.scans_left is not None:
            if self.scans_left <= 0:
                return None
            self.scans_left -= 1
        view = self.cell.scan()
        product_id = self.product.id if self.product else None
        try:
            created = self.client.upload_scan(
                view.rgb,
                view.depth_raw,
                view.camera,
                kind="pick",
                product_id=product_id,
                cell=self.cell.spec.name,
            )
        except ServerError as exc:
            logger.error("demo: scan upload failed: %s", exc)
            return None
        self.uploaded.append(created.id)
        logger.info(
            "demo: tray scan uploaded",
            extra={"scan_id": created.id, "tray": self.cell.tray_number},
        )
        return created.id

    def write_report(self) -> None:
        if self.report_path is None:
            return
        data = json.dumps(
            {
                **self.cell.report(),
                "product": self.product.model_dump(mode="json") if self.product else None,
                "scans": self.uploaded,
            },
            indent=1,
            default=str,
        )
        fd, tmp = tempfile.mkstemp(dir=self.report_path.parent, prefix=".cell-report-")
        with os.fdopen(fd, "w") as f:
            f.write(data)
        os.replace(tmp, self.report_path)
