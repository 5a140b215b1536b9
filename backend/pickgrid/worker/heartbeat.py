"""Keep a job's lease alive while the arm works on it.

A `Heartbeat` thread extends the lease every `interval` seconds (a third of the lease by default, so
two beats may be lost before it lapses). A 409 means another worker may now own the job: `lost`
is set and the job loop stops after the current pick without reporting. Network errors are logged
and retried at the next beat; the lease itself is the safety net.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from pickgrid.worker.client import JobClient
from pickgrid.worker.errors import LeaseLost, ServerError

logger = logging.getLogger(__name__)

BEATS_PER_LEASE = 3  # heartbeats sent per lease period


class Heartbeat:
    """Context manager: beats for `job_id` while the block runs."""

    def __init__(
        self,
        client: JobClient,
        job_id: Any,
        worker: str,
        lease_seconds: float,
        interval: float | None = None,
    ) -> None:
        self.client = client
        self.job_id = job_id
        self.worker = worker
        self.lease_seconds = lease_seconds
        self.interval = interval if interval is not None else lease_seconds / BEATS_PER_LEASE
        self.lost = threading.Event()
        self.beats = 0
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"heartbeat-{job_id}", daemon=True)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        self._thread.join(timeout=self.interval + 15.0)

    def _run(self) -> None:
        while not self._done.wait(self.interval):
            try:
                self.client.heartbeat(self.job_id, self.worker, self.lease_seconds)
                self.beats += 1
            except LeaseLost:
                logger.error("lease lost", extra={"job_id": self.job_id, "worker": self.worker})
                self.lost.set()
                return
            except ServerError as exc:
                logger.warning(
                    "heartbeat failed: %s",
                    exc,
                    extra={"job_id": self.job_id, "worker": self.worker},
                )
