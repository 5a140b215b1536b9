"""CPU-heavy calls of the numeric core (a grid suggestion: about 100 ms of one core; a scan's repeat
suggestions, computed after its upload) in worker processes, so that they do not hold the API
process's GIL while its other requests wait.

    route thread --suggest(scan, seeds)--> ComputePool --(spawned process)--> _suggest_task:
        the worker decodes the scan's blobs (its own LRU cache, from the blob directory every
        process mounts) and calls `pickgrid.grid.suggest_grid`, the pure function; the
        GridResult comes back pickled (a few kB).

Only the scan's blob names and camera cross to the worker, not its 7 MB of decoded arrays. The pool
is started on first use (a spawned process imports numpy, OpenCV and the grid core: about a second)
and shut down with the app. `workers=0` computes in the calling thread instead.

    lease of a scan --prefetch(scan)--> a worker decodes its images into its cache (about 30 ms
        of one core), while the labeller looks at the scan, so that the first suggestion on it
        does not wait for the decoding (at most one prefetch per worker at a time: a burst of
        leases must not queue ahead of the suggestions; one skipped is decoded on demand).
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import threading
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import anyio.to_thread
import numpy as np

from pickgrid.api.scan_data import ScanImages, camera_of
from pickgrid.blas import limit_blas_threads
from pickgrid.geometry import wrap_angle
from pickgrid.grid import TIME_BUDGET, GridResult, suggest_grid
from pickgrid.repeat import Exemplar, detect_repeats, learn_appearance
from pickgrid.store.blobs import BlobStore
from pickgrid.store.models import SuggestionStatus

logger = logging.getLogger(__name__)


def default_workers() -> int:
    """Worker processes per API process: one core is left to the API process itself."""
    return max(1, min(2, (os.cpu_count() or 2) - 1))


@dataclass(frozen=True)
class ScanRef:
    """What a worker needs to load a scan: its blobs and camera (the fields ScanImages reads)."""

    rgb_blob: str
    depth_blob: str
    camera: dict[str, Any]


_worker_images: ScanImages | None = None  # in each worker process, set by _init_worker


def _init_worker(blob_dir: str) -> None:
    global _worker_images
    _worker_images = ScanImages(BlobStore(Path(blob_dir)))


def _suggest_task(scan: ScanRef, seeds: np.ndarray, options: dict[str, Any]) -> GridResult:
    """(in a worker) `suggest_grid` on the scan's decoded images; seeds (N, 3) u, v, yaw."""
    assert _worker_images is not None, "the worker was started without _init_worker"
    return _suggest_on(_worker_images, scan, seeds, options)


def _suggest_on(
    images: ScanImages, scan: ScanRef, seeds: np.ndarray, options: dict[str, Any]
) -> GridResult:
    options = {"time_budget": TIME_BUDGET, **options}  # no request may take a core for long
    return suggest_grid(images.rgb(scan), images.depth_m(scan), camera_of(scan), seeds, **options)


@dataclass(frozen=True)
class RepeatInput:
    """A scan's repeat suggestions to compute: the product's size (width, length, height) metres
    and its earlier scans, each with its accepted picks (N, 3) u, v, yaw."""

    scan: ScanRef
    size: tuple[float, float, float]
    earlier: list[tuple[ScanRef, np.ndarray]]


RepeatOutcome = tuple[str, str | None, list[dict[str, Any]]]  # status, reason, suggestions


def _repeat_task(job: RepeatInput) -> RepeatOutcome:
    """(in a worker) `repeat_on` with the worker's decoded images."""
    assert _worker_images is not None, "the worker was started without _init_worker"
    return repeat_on(_worker_images, job)


def repeat_on(images: ScanImages, job: RepeatInput) -> RepeatOutcome:
    """(status, reason, suggestions) of `job.scan`: the product's look learnt from the earlier
    scans' picks, found on it (`pickgrid.repeat`); suggestions off the image are dropped.
    RepeatError when the inputs cannot be used."""
    exemplars = [
        Exemplar(images.rgb(ref), images.depth_m(ref), camera_of(ref), picks)
        for ref, picks in job.earlier
    ]
    rgb, depth = images.rgb(job.scan), images.depth_m(job.scan)
    if not exemplars:
        return SuggestionStatus.none.value, "no accepted labels on earlier scans", []
    result = detect_repeats(learn_appearance(exemplars, job.size), rgb, depth, camera_of(job.scan))
    H, W = rgb.shape[:2]
    items = [
        {
            "u": s.u,
            "v": s.v,
            "yaw": float(wrap_angle(s.yaw)),
            "score": round(s.score, 4),
            "position": [float(x) for x in s.position],
        }
        for s in result.suggestions
        if -0.5 <= s.u <= W - 0.5 and -0.5 <= s.v <= H - 0.5
    ]
    return result.status, result.reason, items


def _prefetch_task(scan: ScanRef) -> None:
    """(in a worker) Decode the scan's images into the worker's cache."""
    assert _worker_images is not None, "the worker was started without _init_worker"
    _worker_images.rgb(scan)
    _worker_images.depth_m(scan)


class ComputePool:
    """A lazily started process pool for the grid core's suggestions (thread-safe)."""

    def __init__(self, blob_dir: Path, images: ScanImages, workers: int | None = None) -> None:
        self._blob_dir = blob_dir
        self._images = images  # for workers=0: the API process's own cache
        self.workers = default_workers() if workers is None else workers
        self._executor: Executor | None = None
        self._lock = threading.Lock()
        self._prefetching = 0  # prefetches submitted and not yet done

    def _pool(self) -> Executor:
        with self._lock:
            if self._executor is None:
                limit_blas_threads(os.environ)  # read when a spawned worker starts
                self._executor = ProcessPoolExecutor(
                    self.workers,
                    mp_context=multiprocessing.get_context("spawn"),  # no fork of a threaded server
                    initializer=_init_worker,
                    initargs=(str(self._blob_dir),),
                )
                logger.info("started %d grid worker process(es)", self.workers)
            return self._executor

    def suggest(self, scan: ScanRef, seeds: np.ndarray, **options: Any) -> GridResult:
        """`suggest_grid(rgb, depth_m, camera, seeds, **options)` of `scan`, in a worker process
        (blocks the calling thread, not the GIL). A pool whose worker died is started again once."""
        if self.workers == 0:
            return _suggest_on(self._images, scan, seeds, options)
        for attempt in (1, 2):
            pool = self._pool()
            try:
                return pool.submit(_suggest_task, scan, seeds, options).result()
            except BrokenProcessPool:
                self._replace(pool, attempt)
        raise AssertionError("unreachable")

    def repeat(self, job: RepeatInput) -> RepeatOutcome:
        """`repeat_on(job)` in a worker process (blocks the calling thread, not the GIL)."""
        if self.workers == 0:
            return repeat_on(self._images, job)
        for attempt in (1, 2):
            pool = self._pool()
            try:
                return pool.submit(_repeat_task, job).result()
            except BrokenProcessPool:
                self._replace(pool, attempt)
        raise AssertionError("unreachable")

    async def suggest_async(self, scan: ScanRef, seeds: np.ndarray, **options: Any) -> GridResult:
        """`suggest`, awaited on the event loop: no request thread waits for the worker (a burst
        of suggestions would otherwise hold the threads every other request needs)."""
        if self.workers == 0:
            return await anyio.to_thread.run_sync(_suggest_on, self._images, scan, seeds, options)
        for attempt in (1, 2):
            pool = self._pool()
            try:
                return await asyncio.wrap_future(pool.submit(_suggest_task, scan, seeds, options))
            except BrokenProcessPool:
                self._replace(pool, attempt)
        raise AssertionError("unreachable")

    def prefetch(self, scan: ScanRef) -> bool:
        """Have a worker decode `scan`'s images now (returns at once); False when skipped: no
        worker processes, or every worker already has a prefetch to do."""
        if self.workers == 0:
            return False
        with self._lock:
            if self._prefetching >= self.workers:
                return False
            self._prefetching += 1
        try:
            future = self._pool().submit(_prefetch_task, scan)
        except (BrokenProcessPool, RuntimeError):  # a dead pool (the next suggestion replaces it)
            self._prefetch_done(None)  # or one shut down with the app
            return False
        future.add_done_callback(self._prefetch_done)
        return True

    def _prefetch_done(self, future: Future[None] | None) -> None:
        with self._lock:
            self._prefetching -= 1
        if future is not None and not future.cancelled() and future.exception() is not None:
            # e.g. a missing blob: the suggestion that needs it reports it
            logger.warning("prefetching a scan's images failed: %r", future.exception())

    def _replace(self, broken: Executor, attempt: int) -> None:
        """Forget a pool whose worker died (the next call starts another); raise on the 2nd time."""
        with self._lock:
            if self._executor is broken:
                self._executor = None
        broken.shutdown(wait=False)
        if attempt == 2:
            raise BrokenProcessPool("the grid worker process died twice")
        logger.warning("a grid worker process died; starting the pool again")

    def shutdown(self) -> None:
        with self._lock:
            executor, self._executor = self._executor, None
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
