"""Every subsystem's errors become HTTP responses here, and only here.

    StoreError.NotFound -> 404     StoreError.Conflict / LeaseLost -> 409 (StaleVersion adds `current`)     StoreError.Invalid -> 422
    UploadError -> its own status (413 too large, 415 not an image, 422 wrong content)
    InvalidRequest (a well-formed request that breaks a rule the schema cannot say) -> 422
    GeometryError, GridError, OrientError (ValueErrors of the numeric core) -> 422
Responses are JSON ``{"detail": ...}`` as the contract requires.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from pickgrid.geometry import GeometryError
from pickgrid.grid import GridError
from pickgrid.orient import OrientError
from pickgrid.store.errors import Conflict, Invalid, NotFound, StaleVersion, StoreError

logger = logging.getLogger(__name__)


class UploadError(Exception):
    """An uploaded file or form field that cannot be accepted; carries its HTTP status."""

    def __init__(self, status_code: int, detail: str) -> None:
        super().__init__(detail)
        self.status_code = status_code
        self.detail = detail


class ErrorOut(BaseModel):
    """Every error answer: a message, or (a request that fails its schema) the list of problems."""

    detail: str | list[dict[str, Any]]


_STATUS_MEANING = {
    400: "the body cannot be parsed (not JSON, not a form)",
    401: "missing or unknown token",
    403: "the token's role may not do this",
    404: "no such row",
    409: "the row's state forbids it (already submitted, lease lost, ...)",
    413: "an upload is too large",
    415: "an upload is not such an image",
    422: "the request is malformed or breaks a rule",
}
# Documented on every operation (FastAPI(responses=...)), so /openapi.json describes error bodies too.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    status: {"model": ErrorOut, "description": meaning}
    for status, meaning in _STATUS_MEANING.items()
}


class InvalidRequest(Exception):
    """A request that passed its schema but breaks a rule across its fields (-> 422)."""


def _json(status: int, detail: str) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": detail})


def install_error_handlers(app: FastAPI) -> None:
    """Register the one mapping from our error hierarchies to HTTP status codes."""

    @app.exception_handler(UploadError)
    async def upload_error(_request: Request, exc: UploadError) -> JSONResponse:
        return _json(exc.status_code, exc.detail)

    @app.exception_handler(InvalidRequest)
    async def invalid_request(_request: Request, exc: InvalidRequest) -> JSONResponse:
        return _json(422, str(exc))

    @app.exception_handler(StoreError)
    async def store_error(_request: Request, exc: StoreError) -> JSONResponse:
        if isinstance(exc, NotFound):
            return _json(404, str(exc))
        if isinstance(exc, StaleVersion):
            return JSONResponse(
                status_code=409, content={"detail": str(exc), "current": exc.current}
            )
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
