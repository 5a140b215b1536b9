"""Decompression bombs are refused from the image header, before a pixel is decoded."""

from __future__ import annotations

import json

from tests.api import scanfactory as sf
from tests.api.bombs import jpeg_claiming, png_bomb
from tests.conftest import LiveServer


def test_a_png_bomb_is_413_from_its_header(server: LiveServer, admin) -> None:
    bomb = png_bomb(30000, 30000, rows=50)  # a few KB that would decode to 2.7 GB
    response = sf.upload(admin, rgb=bomb)
    assert response.status_code == 413, response.text
    assert "30000x30000" in response.json()["detail"] and "header" in response.json()["detail"]


def test_a_jpeg_bomb_is_413_from_its_header(admin) -> None:
    response = sf.upload(admin, rgb=jpeg_claiming(30000, 30000))
    assert response.status_code == 413 and "header" in response.json()["detail"], response.text


def test_a_depth_bomb_is_413_too(admin) -> None:
    response = sf.upload(admin, depth_png=png_bomb(25000, 25000, rows=10))
    assert response.status_code == 413, response.text


def test_a_model_upload_for_an_unknown_product_is_404_before_the_images(admin) -> None:
    meta = {"camera": sf.meta()["camera"], "views": [{"T_world_gripper": sf.T_DOWN}]}
    bomb = png_bomb(30000, 30000, rows=50)
    response = admin.post(
        "/api/products/999999/model",
        files={"rgb_0": ("r.png", bomb, "image/png"), "depth_0": ("d.png", bomb, "image/png")},
        data={"meta": json.dumps(meta)},
    )
    assert response.status_code == 404, response.text
