"""Multipart forms beyond FastAPI's declared fields: the object scan's `rgb_i`/`depth_i` views and the
orientation upload. Everything refused here is an UploadError (422 unless the size is the problem)."""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from fastapi import HTTPException, Request
from pydantic import BaseModel
from starlette.datastructures import FormData, UploadFile

from pickgrid.api.errors import UploadError
from pickgrid.api.uploads import decode_colour, decode_depth, parse_meta, read_upload
from pickgrid.config import Settings

M = TypeVar("M", bound=BaseModel)

MAX_FORM_FILES = 2 * 64 + 4  # files in one multipart form (64 object-scan views, a few spare)


async def read_form(request: Request) -> FormData:
    try:
        return await request.form(max_files=MAX_FORM_FILES, max_fields=16)
    except HTTPException:  # the request limits' 413 (api/limits.py), as it is
        raise
    except Exception as exc:  # starlette raises its own MultiPartException for malformed bodies
        raise UploadError(422, f"cannot read the multipart form: {exc}") from exc


def form_meta(form: FormData, model: type[M]) -> M:
    """The form's `meta` JSON field parsed into `model`."""
    meta = form.get("meta")
    return parse_meta(meta if isinstance(meta, str) else None, model)


def form_file(form: FormData, name: str) -> UploadFile:
    value = form.get(name)
    if not isinstance(value, UploadFile):
        raise UploadError(422, f"{name}: the file is missing")
    return value


def check_same_size(colour: np.ndarray, depth: np.ndarray, what: str = "") -> None:
    """422 unless the (H, W, 3) colour and (H, W) depth images have the same size."""
    if colour.shape[:2] != depth.shape:
        raise UploadError(
            422,
            f"{what}rgb is {colour.shape[1]}x{colour.shape[0]} but depth is "
            f"{depth.shape[1]}x{depth.shape[0]}; they must be equal",
        )


def read_rgbd(
    form: FormData, rgb: str, depth: str, settings: Settings
) -> tuple[bytes, np.ndarray, np.ndarray]:
    """(colour file bytes, (H, W, 3) uint8 RGB, (H, W) uint16 raw depth) from two form files."""
    limit, pixels = settings.max_upload_bytes, settings.max_image_pixels
    data = read_upload(form_file(form, rgb), rgb, limit)
    colour = decode_colour(data, rgb, pixels)
    raw = decode_depth(read_upload(form_file(form, depth), depth, limit), depth, pixels)
    return data, colour, raw


def read_views(
    form: FormData, count: int, settings: Settings
) -> tuple[list[bytes], list[np.ndarray], list[np.ndarray]]:
    """The object scan's `count` views (files rgb_i, depth_i and nothing else): bytes, colours, depths."""
    files = {key for key, value in form.multi_items() if isinstance(value, UploadFile)}
    expected = {f"{kind}_{i}" for i in range(count) for kind in ("rgb", "depth")}
    if files != expected:
        extra, missing = sorted(files - expected), sorted(expected - files)
        raise UploadError(
            422,
            f"meta lists {count} views but the files do not match: missing {missing}, "
            f"unexpected {extra}",
        )
    rgb_bytes, colours, depths = [], [], []
    for i in range(count):
        data, colour, depth = read_rgbd(form, f"rgb_{i}", f"depth_{i}", settings)
        check_same_size(colour, depth, f"view {i}: ")
        rgb_bytes.append(data)
        colours.append(colour)
        depths.append(depth)
    return rgb_bytes, colours, depths
