"""Run vendor SDK calls under a deadline.

Vendor SDKs (xArm, RealSense, depthai) block in C or in socket reads that do not always honour their
own timeouts. `Deadline` runs each call on one daemon thread per driver and gives up waiting after
`timeout` seconds; the call may still finish in the background, which is why callers stop the
device after a timeout instead of carrying on.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
from collections.abc import Callable
from typing import TypeVar

from pickgrid.worker.errors import CallTimeout

logger = logging.getLogger(__name__)

T = TypeVar("T")


class Deadline:
    """One worker thread per device; `call(fn, *args, timeout=s, what="...")` returns fn's result."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._pool = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"sdk-{name}")

    def call(
        self, fn: Callable[..., T], *args: object, timeout: float, what: str, **kwargs: object
    ) -> T:
        future = self._pool.submit(fn, *args, **kwargs)
        try:
            return future.result(timeout=timeout)
        except cf.TimeoutError as exc:
            logger.error(
                "%s: %s timed out after %.1f s",
                self.name,
                what,
                timeout,
                extra={"device": self.name, "call": what},
            )
            # The stuck call keeps the old thread; later calls get a fresh one.
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"sdk-{self.name}")
            raise CallTimeout(f"{self.name}: {what} did not return within {timeout:.1f} s") from exc

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
