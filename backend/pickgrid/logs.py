"""Logging pieces shared by the server and the worker: the request id and the filter that prints it.

Kept apart from the web app so that `pickgrid worker` configures its logging without importing it.
"""

from __future__ import annotations

import logging
from contextvars import ContextVar

request_id: ContextVar[str] = ContextVar("request_id", default="-")


class RequestIdFilter(logging.Filter):
    """Adds `request_id` to every log record (configure it in the entry point's handler)."""

    def filter(self, record: logging.LogRecord) -> bool:
        record.request_id = request_id.get()
        return True
