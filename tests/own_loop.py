"""Running a coroutine from a synchronous test on an event loop of its own."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Awaitable, Callable
from typing import TypeVar

T = TypeVar("T")


def run_on_own_loop(scenario: Callable[[], Awaitable[T]]) -> T:
    """`asyncio.run(scenario())` in a thread of its own: the test process may already run an event
    loop in its main thread (Playwright's sync API does, for the browser tests in one worker)."""
    box: dict[str, T] = {}

    async def main() -> None:
        box["result"] = await scenario()

    thread = threading.Thread(target=asyncio.run, args=(main(),))
    thread.start()
    thread.join()
    assert "result" in box, "the scenario raised (its traceback is printed above)"
    return box["result"]
