"""The simulated cell's side of the demo: it plays the robot that fills the queue.

With `--robot sim --camera sim` the worker process also acts as the cell's operator: at start it makes
sure the cell's product exists on the server (with its object scan uploaded as the model when the
server can build one, and the cell's requested rotation - set with the operator's token, a lead's
decision that a robot token may not make), uploads a scan of the tray, and after every job refills the
tray and uploads a fresh scan - so a new user sees the whole loop: scan -> labels -> job -> picks ->
outcomes -> next scan.

Feeding (`feed_interval`, as `pickgrid demo` runs it): the queue is kept from running dry. Every
`feed_interval` seconds, while fewer than `queue_low` of the cell's scans wait untaken, one more tray
is brought beside the cell (`SimCell.add_tray`: a varied layout of the same product) and its scan
uploaded. Each scan remembers its tray, and a job's tray is brought into the cell before its picks
(`before_job`), so the robot always picks from the tray the labeller saw.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pickgrid import contract
from pickgrid.sim.cell import SimCell
from pickgrid.worker.client import JobClient
from pickgrid.worker.errors import ServerError
from pickgrid.worker.jobs import Job

logger = logging.getLogger(__name__)

FEED_INTERVAL = 20.0  # seconds between looks at the queue while feeding
QUEUE_LOW = 3  # feed while fewer than this many of the cell's scans wait untaken


class Demo:
    """Keeps the queue fed from `cell`; `scans` caps the tray scans uploaded (None = no cap).

    operator : a client with a labeller or admin token, for the product's requested rotation (the
        robot's own `client` is used when None; a robot token may not set it).
    report_path : when given, the cell's truth (placements, orientation errors) is written there
        as JSON after every job, for end-to-end tests and the curious.
    queue_low : with feeding on (`start_feeding`), new trays come while fewer than this many of the
        cell's scans wait untaken; after a job no refill then (the feeder decides).
    stop_event : once set (Ctrl-C during the set-up), the steps not yet begun are left out.
    """

    def __init__(
        self,
        client: JobClient,
        cell: SimCell,
        scans: int | None = None,
        report_path: str | Path | None = None,
        operator: JobClient | None = None,
        queue_low: int = QUEUE_LOW,
        stop_event: threading.Event | None = None,
    ) -> None:
        self.client = client
        self.stopping = stop_event or threading.Event()
        self.operator = operator
        self.cell = cell
        self.scans_left = scans
        self.report_path = Path(report_path) if report_path else None
        self.queue_low = queue_low
        self.product: contract.ProductOut | None = None
        self.uploaded: list[Any] = []
        self.trays: dict[str, int] = {}  # scan id -> the tray it shows
        self.feeding = False
        self._feed_lock = threading.Lock()
        self._feeder: threading.Thread | None = None

    def start(self) -> None:
        self.product = self.ensure_product()
        self.write_report()
        if not self.stopping.is_set():
            self.upload_scan()

    def before_job(self, job: Job) -> None:
        """Bring the tray that the job's scan shows into the cell (scans of other cells: none)."""
        tray = self.trays.get(str(job.scan_id))
        if tray is not None and tray != self.cell.tray_number:
            self.cell.load_tray(tray)
            logger.info("demo: tray %d brought into the cell", tray, extra={"job_id": job.id})

    def after_job(self, job: Job, results: list[dict[str, Any]]) -> None:
        self.write_report()
        if self.feeding:
            self.feed()
            return
        if self.scans_left is not None and self.scans_left <= 0:
            return
        self.cell.refill()
        self.upload_scan()

    # -- feeding ---------------------------------------------------------------------------------

    def takeable(self) -> int:
        """How many of the cell's scans a labeller could take now."""
        now = datetime.now(UTC)
        return sum(s.takeable(now) for s in self.client.waiting_scans(self.cell.spec.name))

    def feed(self) -> Any:
        """One more tray's scan when the queue is short; its id, or None (queue long enough, cap
        reached, server unreachable)."""
        with self._feed_lock:
            if self.scans_left is not None and self.scans_left <= 0:
                return None
            try:
                waiting = self.takeable()
            except ServerError as exc:
                logger.warning("demo: cannot see the queue: %s", exc)
                return None
            if waiting >= self.queue_low:
                return None
            return self.upload_scan(self.cell.add_tray())

    def start_feeding(self, interval: float, stop_event: threading.Event) -> None:
        """`feed()` every `interval` seconds (in a thread) until `stop_event` is set."""
        if interval <= 0:
            raise ValueError(f"feed interval: expected seconds > 0, got {interval!r}")
        self.feeding = True

        def loop() -> None:
            while not stop_event.wait(interval):
                try:
                    self.feed()
                except Exception:  # a bug must not stop the feeding for the rest of the day
                    logger.exception("demo: feeding the queue failed")

        self._feeder = threading.Thread(target=loop, name="demo-feeder", daemon=True)
        self._feeder.start()

    def stop_feeding(self, timeout: float = 5.0) -> None:
        """Wait for the feeder thread to end (after its `stop_event` was set)."""
        if self._feeder is not None:
            self._feeder.join(timeout)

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
        if self.stopping.is_set():
            return product
        if product.requested_rotation is None and spec.requested_rotation is not None:
            product = self._request_rotation(product, spec.requested_rotation)
        logger.info(
            "demo product ready",
            extra={"product_id": product.id, "has_model": product.has_model},
        )
        return product

    def _request_rotation(self, product: contract.ProductOut, angle: float) -> contract.ProductOut:
        """The cell's requested rotation, set with the operator's token (a lead's decision)."""
        try:
            return (self.operator or self.client).set_requested_rotation(product.id, angle)
        except ServerError as exc:
            hint = "" if self.operator else "; give the demo an operator token (labeller or admin)"
            logger.warning(
                "demo: cannot set the requested rotation (%s)%s; a labeller can", exc, hint
            )
            return product

    def _upload_model(self, product: contract.ProductOut) -> contract.ProductOut:
        camera, views = self.cell.model_views()
        try:
            summary = self.client.upload_model(product.id, camera, views)
            if self.stopping.is_set():
                return product
            logger.info(
                "demo: object model uploaded",
                extra={"product_id": product.id, "summary": summary.model_dump()},
            )
            return self.client.get_product(product.id)
        except ServerError as exc:
            if self.stopping.is_set():  # Ctrl-C stops the server too: not the model's fault
                logger.info("demo: stopped while the object model was being built")
                return product
            logger.warning(
                "demo: the server could not build an object model (%s); picks will not be oriented",
                exc,
            )
            return product

    def upload_scan(self, tray: int | None = None) -> Any:
        """Upload a scan of tray `tray` (None: the one in the cell); its id, or None."""
        if self.scans_left is not None:
            if self.scans_left <= 0:
                return None
            self.scans_left -= 1
        tray = self.cell.tray_number if tray is None else tray
        view = self.cell.scan(tray)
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
        self.trays[str(created.id)] = tray
        logger.info("demo: tray scan uploaded", extra={"scan_id": created.id, "tray": tray})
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
