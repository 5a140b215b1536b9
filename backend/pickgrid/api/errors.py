"""Every subsystem's errors become HTTP responses here, and only here.

    StoreError.NotFound -> 404     StoreError.Conflict / LeaseLost -> 409 (StaleVersion adds `current`, a Conflict its `info`)
    StoreError.Invalid -> 422      StoreError.Forbidden -> 403
    BlobError.StorageFull -> 507 (the disk is full; nothing was kept)
    RequestValidationError -> 422 with at most MAX_ERRORS entries, none echoing more than a short input
    UploadError -> its own status (413 too large, 415 not an image, 422 wrong content)
    InvalidRequest (a well-formed request that breaks a rule the schema cannot say) -> 422
    GeometryError, GridError, OrientError (ValueErrors of the numeric core) -> 422
Responses are JSON ``{"detail": ...}`` as the contract requires.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from pickgrid.geometry import GeometryError
from pickgrid.grid import GridError
from pickgrid.orient import OrientError
from pickgrid.store.errors import (
    Conflict,
    Forbidden,
    Invalid,
    NotFound,
    StaleVersion,
    StorageFull,
    StoreError,
)

logger = logging.getLogger(__name__)

MAX_ERRORS = 10  # validation errors reported per response
MAX_INPUT_CHARS = 80  # an offending input longer than this is not echoed
MAX_LOC_PARTS = 12  # path elements of an error's location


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
    507: "the server's disk is full; nothing was kept",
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
            return JSONResponse(status_code=409, content={**exc.info, "detail": str(exc)})
        if isinstance(exc, Invalid):
            return _json(422, str(exc))
        if isinstance(exc, Forbidden):
            return _json(403, str(exc))
        if isinstance(exc, StorageFull):
            logger.error("storage full: %s", exc)
            return _json(507, str(exc))
        logger.exception("storage failure")
        return _json(500, "storage failure")

    for error_type in (GeometryError, GridError, OrientError):

        @app.exception_handler(error_type)
        async def core_error(_request: Request, exc: Exception) -> JSONResponse:
            return _json(422, str(exc))

    @app.exception_handler(RequestValidationError)
    async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": brief_errors(exc.errors())})


def brief_errors(errors: Any) -> list[dict[str, Any]]:
    """Validation errors that say what was wrong, briefly: no long inputs, a bounded count.

    A short scalar input is kept (as text when it is not finite JSON), anything else is dropped; the
    last entry says how many more errors there were.
    """
    errors = list(errors)
    out = []
    for error in errors[:MAX_ERRORS]:
        loc = [part if isinstance(part, int | str) else str(part) for part in error.get("loc", ())]
        if len(loc) > MAX_LOC_PARTS:
            loc = [*loc[:MAX_LOC_PARTS], "..."]
        item: dict[str, Any] = {"type": error.get("type"), "loc": loc, "msg": str(error.get("msg"))}
        brief = _brief_input(error.get("input"))
        if brief is not None:
            item["input"] = brief
        out.append(item)
    if len(errors) > MAX_ERRORS:
        out.append(
            {"type": "too_many_errors", "loc": [], "msg": f"{len(errors) - MAX_ERRORS} more errors"}
        )
    return out


def _brief_input(value: Any) -> Any:
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int):
        return value if abs(value) < 10**15 else None
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return value if len(value) <= MAX_INPUT_CHARS else None
    return None
