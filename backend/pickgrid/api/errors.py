"""Every subsystem's errors become HTTP responses here, and only here.

    StoreError.NotFound -> 404     StoreError.Conflict / LeaseLost -> 409     StoreError.Invalid -> 422
    UploadError -> its own status (413 too large, 415 not an image, 422 wrong content)
    GeometryError, GridError, OrientError (ValueErrors of the numeric core) -> 422
Responses are JSON ``{"detail": ...}`` as the contract requires.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from pickgrid.geometry import GeometryError
from pickgrid.grid import GridError
from pickgrid.orient import OrientError
from pickgrid.store.errors import Conflict, Invalid, NotFound, StoreError

logger = logging.getLogger(__name__)


class UploadError(Exception):
    """An uploaded file or form field that cannot be accepted; carries its HTTP status."""

    def __init__(self, status_code: int, detail: str) -> None:
        super().__init__(detail)
        self.status_code = status_code
        self.detail = detail


def _json(status: int, detail: str) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": detail})


def _json_safe(value: Any) -> Any:
    """`value` with NaN and infinities (which JSON cannot carry) written as strings."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(item) for item in value]
    return value


def install_error_handlers(app: FastAPI) -> None:
    """Register the one mapping from our error hierarchies to HTTP status codes."""

    @app.exception_handler(RequestValidationError)
    async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        # FastAPI's own handler, except that a NaN in the input is echoed as "nan", not a 500
        return JSONResponse(
            status_code=422, content={"detail": _json_safe(jsonable_encoder(exc.errors()))}
        )

    @app.exception_handler(UploadError)
    async def upload_error(_request: Request, exc: UploadError) -> JSONResponse:
        return _json(exc.status_code, exc.detail)

    @app.exception_handler(StoreError)
    async def store_error(_request: Request, exc: StoreError) -> JSONResponse:
        if isinstance(exc, NotFound):
            return _json(404, str(exc))
        if isinstance(exc, Conflict):
            return _json(409, str(exc))
        if isinstance(exc, Invalid):
            return _json(422, str(exc))
        logger.exception("storage failure")
        return _json(500, "storage failure")

    for error_type in (GeometryError, GridError, OrientError):

        @app.exception_handler(error_type)
        async def core_error(_request: Request, exc: Exception) -> JSONResponse:
            return _json(422, str(exc))
