"""Repeat suggestions computed in the background, after the upload that asked for them committed.

`RepeatRunner.submit(scan_id)` queues the computation on a small thread pool and returns at once.
The computation reads the product's earlier labelled scans; a grid worker process (`api.compute`)
decodes their images, learns the product's look and finds it on the new scan (`pickgrid.repeat`),
off this process's GIL; the thread stores ready or none and publishes `suggestions.ready`. It
never leaves a row pending: any error stores none with the reason, and a sweeper thread takes up
rows left pending by a crash or a restart (older than STALE_SECONDS), giving up after MAX_ATTEMPTS.
"""

from __future__ import annotations

import logging
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from datetime import timedelta

import numpy as np
from sqlalchemy.orm import Session, sessionmaker

from pickgrid.api.broadcast import Hub
from pickgrid.api.compute import ComputePool, RepeatInput, RepeatOutcome, ScanRef, repeat_on
from pickgrid.api.scan_data import ScanImages
from pickgrid.repeat import RepeatError
from pickgrid.services import notify
from pickgrid.store import suggestions as store
from pickgrid.store.models import Product, Scan, SuggestionStatus

logger = logging.getLogger(__name__)

WORKERS = 1  # computations at once per server process (each is a few hundred ms of one core)
STALE_SECONDS = 120.0  # seconds a row may stay pending before the sweeper takes it up again
SWEEP_SECONDS = 30.0  # seconds between sweeps for stale pending rows


class RepeatRunner:
    """Computes scans' repeat suggestions off the request threads (one per server process)."""

    def __init__(
        self,
        sessions: sessionmaker[Session],
        images: ScanImages,
        hub: Hub,
        stale_seconds: float = STALE_SECONDS,
        sweep_seconds: float = SWEEP_SECONDS,
        compute: ComputePool | None = None,
    ) -> None:
        self._sessions = sessions
        self._images = images  # without a compute pool: the images are decoded here
        self._hub = hub
        self._compute = compute
        self._stale = timedelta(seconds=stale_seconds)
        self._sweep_seconds = sweep_seconds
        self._pool: ThreadPoolExecutor | None = None
        self._stop = threading.Event()
        self._sweeper: threading.Thread | None = None

    def start(self) -> None:
        """Start the pool and the sweeper (whose first sweep takes up rows a restart left pending)."""
        self._pool = ThreadPoolExecutor(WORKERS, thread_name_prefix="repeat")
        self._stop.clear()
        self._sweeper = threading.Thread(target=self._sweep_loop, name="repeat-sweep", daemon=True)
        self._sweeper.start()

    def stop(self) -> None:
        self._stop.set()
        if self._sweeper is not None:
            self._sweeper.join(timeout=10)
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def submit(self, scan_id: int) -> None:
        """Queue the computation of `scan_id`'s repeat suggestions; returns at once."""
        if (
            self._pool is None
        ):  # not started (no lifespan): the sweeper of a running server takes it
            logger.warning("repeat runner not started; scan %s waits for a sweep", scan_id)
            return
        self._pool.submit(self.run, scan_id).add_done_callback(_log_failure)

    def wake(self, scan_id: int) -> None:
        """`scan_id` now has accepted labels: compute the later scans of its product that were
        waiting for some (in the background)."""
        if self._pool is not None:
            self._pool.submit(self._wake, scan_id).add_done_callback(_log_failure)

    def _wake(self, scan_id: int) -> None:
        with self._sessions() as session:
            scan = session.get(Scan, scan_id)
            waiting = store.wake_waiting(session, scan) if scan is not None else []
            session.commit()
        for later in waiting:
            self.run(later)

    def run(self, scan_id: int) -> None:
        """Compute and store one scan's repeat suggestions; every failure ends as none."""
        with self._sessions() as session:
            go = store.start_attempt(session, scan_id)
            session.commit()
        if not go:
            notify.suggestions_ready(self._hub, scan_id, "none")
            return
        try:
            status, reason, items = self.compute(scan_id)
        except RepeatError as exc:
            status, reason, items = SuggestionStatus.none.value, str(exc), []
        except Exception as exc:  # a bug or a broken blob must not leave the row pending
            logger.exception("repeat suggestions for scan %s failed", scan_id)
            status, reason, items = (
                SuggestionStatus.none.value,
                f"the suggestions could not be computed ({type(exc).__name__})",
                [],
            )
        with self._sessions() as session:
            store.finish_repeat(session, scan_id, status, reason, items)
            session.commit()
        logger.info(
            "scan %s repeat suggestions: %s (%d)", scan_id, status, len(items),
            extra={"scan_id": scan_id, "status": status},
        )  # fmt: skip
        notify.suggestions_ready(self._hub, scan_id, status)

    def compute(self, scan_id: int) -> RepeatOutcome:
        """(status, reason, suggestions) of one scan, from its product's earlier accepted picks:
        the rows are read here, the images decoded and the product found in a grid worker
        process (`ComputePool.repeat`; in this thread without one)."""
        with self._sessions() as session:
            scan = session.get_one(Scan, scan_id)
            if scan.product_id is None:
                return SuggestionStatus.none.value, store.NO_PRODUCT, []
            product = session.get_one(Product, scan.product_id)
            job = RepeatInput(
                _ref(scan),
                (product.width, product.length, product.height),
                [
                    (
                        _ref(earlier),
                        np.array([[label.u, label.v, label.yaw] for label in labels], dtype=float),
                    )
                    for earlier, labels in store.earlier_picks(session, scan)
                ],
            )
        if self._compute is not None:
            return self._compute.repeat(job)
        return repeat_on(self._images, job)

    def sweep_once(self) -> list[int]:
        """Queue the scans whose repeat row a crash or a restart left pending; their ids."""
        with self._sessions() as session:
            scan_ids = store.stale_pending(session, self._stale)
            session.commit()
        for scan_id in scan_ids:
            logger.info("scan %s: repeat suggestions left pending, computing again", scan_id)
            self.submit(scan_id)
        return scan_ids

    def _sweep_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.sweep_once()
            except Exception:
                logger.exception("repeat sweep failed")
            self._stop.wait(self._sweep_seconds)


def _ref(scan: Scan) -> ScanRef:
    return ScanRef(scan.rgb_blob, scan.depth_blob, scan.camera)


def _log_failure(future: Future[None]) -> None:
    """A pool task that raised (the database gone, say): logged, not lost in its future. Its row
    stays pending, and the sweeper takes it up again."""
    exc = future.exception() if not future.cancelled() else None
    if exc is not None:
        logger.error("repeat task failed: %s", exc, exc_info=exc)
