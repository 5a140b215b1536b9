"""Small synthetic scans as the robot would upload them (PNG bytes and the contract's meta)."""

from __future__ import annotations

import json
from typing import Any

import cv2
import httpx
import numpy as np

WIDTH, HEIGHT = 64, 48
K = [[60.0, 0.0, 31.5], [0.0, 60.0, 23.5], [0.0, 0.0, 1.0]]
T_DOWN = [[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.8], [0.0, 0.0, 0.0, 1.0]]


def png(image: np.ndarray) -> bytes:
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", image)
    assert ok
    return buf.tobytes()


def colour(width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 255, (height, width, 3), dtype=np.uint8)


def depth(width: int = WIDTH, height: int = HEIGHT, metres: float = 0.7) -> np.ndarray:
    return np.full((height, width), round(metres / 0.001), np.uint16)


def meta(**extra: Any) -> dict[str, Any]:
    return {
        "camera": {"K": K, "depth_scale": 0.001, "T_world_camera": T_DOWN},
        "kind": "pick",
        **extra,
    }


def upload(
    client: httpx.Client,
    rgb: bytes | None = None,
    depth_png: bytes | None = None,
    meta_obj: Any = None,
    meta_raw: str | None = None,
) -> httpx.Response:
    files = {
        "rgb": ("rgb.png", rgb if rgb is not None else png(colour()), "image/png"),
        "depth": ("depth.png", depth_png if depth_png is not None else png(depth()), "image/png"),
    }
    data = {
        "meta": meta_raw
        if meta_raw is not None
        else json.dumps(meta_obj if meta_obj is not None else meta())
    }
    return client.post("/api/scans", files=files, data=data)


def new_scan(client: httpx.Client, **extra: Any) -> int:
    response = upload(client, meta_obj=meta(**extra))
    assert response.status_code == 201, response.text
    return response.json()["id"]
