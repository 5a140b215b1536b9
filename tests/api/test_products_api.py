"""Products, the object-scan model, in-hand orientation and the ring view through the API."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pickgrid.sim.inhand import make_product, render_inhand_view, render_object_scan
from tests.api.scanfactory import png
from tests.conftest import LiveServer

N_VIEWS = 8


@pytest.fixture(scope="module")
def object_scan():  # type: ignore[no-untyped-def]
    return render_object_scan(make_product("cylinder", "label", seed=4), n_views=N_VIEWS, seed=4)


def _model_request(scan, views=None, poses=None) -> tuple[dict, dict]:  # type: ignore[no-untyped-def]
    views = scan.views if views is None else views
    files = {}
    for i, (rgb, depth, _) in enumerate(views):
        files[f"rgb_{i}"] = (f"rgb_{i}.png", png(rgb), "image/png")
        files[f"depth_{i}"] = (f"depth_{i}.png", png(depth), "image/png")
    poses = [pose.tolist() for _, _, pose in views] if poses is None else poses
    meta = {"camera": scan.camera.to_dict(), "views": [{"T_world_gripper": p} for p in poses]}
    return {"meta": json.dumps(meta)}, files


def _new_product(client, scan) -> int:  # type: ignore[no-untyped-def]
    w, length, h = scan.product.size
    response = client.post(
        "/api/products", json={"name": scan.product.name, "width": w, "length": length, "height": h}
    )
    assert response.status_code == 201
    return response.json()["id"]


@pytest.fixture(scope="module")
def modelled_product(server: LiveServer, object_scan) -> int:  # type: ignore[no-untyped-def]
    with server.client() as admin:
        product_id = _new_product(admin, object_scan)
        data, files = _model_request(object_scan)
        response = admin.post(f"/api/products/{product_id}/model", data=data, files=files)
        assert response.status_code == 201, response.text
        body = response.json()
        assert body["views"] == N_VIEWS and body["keypoints"] > 50
        return product_id


def test_model_is_reported_and_ring_view_served(admin, modelled_product: int) -> None:
    product = admin.get(f"/api/products/{modelled_product}").json()
    assert product["has_model"] and product["model_status"] == "ready"
    ring = admin.get(f"/api/products/{modelled_product}/ring.png")
    assert ring.status_code == 200 and ring.headers["content-type"] == "image/png"
    assert admin.get(f"/api/products/{modelled_product}/reference.png").status_code == 200


def test_orient_recovers_the_yaw_in_the_gripper(admin, modelled_product: int, object_scan) -> None:  # type: ignore[no-untyped-def]
    truth = 1.1
    view = render_inhand_view(
        object_scan.product, truth, seed=9, T_gripper_body_scan=object_scan.T_gripper_body
    )
    meta = {"camera": view.camera.to_dict(), "T_world_gripper": view.T_world_gripper.tolist()}
    response = admin.post(
        f"/api/products/{modelled_product}/orient",
        data={"meta": json.dumps(meta)},
        files={
            "rgb": ("rgb.png", png(view.rgb), "image/png"),
            "depth": ("depth.png", png(view.depth_raw), "image/png"),
        },
    )
    assert response.status_code == 200, response.text
    result = response.json()
    assert result["object_yaw"] is not None and result["confidence"] >= 0.5
    error = math.remainder(result["object_yaw"] - truth, 2 * math.pi)
    assert abs(error) < math.radians(5)
    assert -math.pi < result["object_yaw"] <= math.pi


def test_face_is_chosen_by_angle_or_by_a_click_on_the_ring(admin, modelled_product: int) -> None:
    product = admin.put(f"/api/products/{modelled_product}/face", json={"angle": 4.0}).json()
    assert product["requested_rotation"] == pytest.approx(4.0 - 2 * math.pi)
    ring = admin.get(f"/api/products/{modelled_product}/ring.png").content
    import cv2

    image = cv2.imdecode(np.frombuffer(ring, np.uint8), cv2.IMREAD_COLOR)
    h, w = image.shape[:2]
    clicked = admin.put(
        f"/api/products/{modelled_product}/face", json={"ring_x": w / 2, "ring_y": h * 0.1}
    )
    assert clicked.status_code == 200, clicked.text
    assert -math.pi < clicked.json()["requested_rotation"] <= math.pi
    assert (
        admin.put(
            f"/api/products/{modelled_product}/face", json={"ring_x": w / 2, "ring_y": h / 2}
        ).status_code
        == 422
    )
    assert admin.put(f"/api/products/{modelled_product}/face", json={}).status_code == 422
    cleared = admin.put(f"/api/products/{modelled_product}/face", json={"clear": True})
    assert cleared.status_code == 200, cleared.text  # an undone first choice: no face again
    assert cleared.json()["requested_rotation"] is None and cleared.json()["ring_marker"] is None


def test_product_without_model_is_409(admin, object_scan) -> None:  # type: ignore[no-untyped-def]
    product_id = _new_product(admin, object_scan)
    rgb, depth, pose = object_scan.views[0]
    meta = {"camera": object_scan.camera.to_dict(), "T_world_gripper": pose.tolist()}
    response = admin.post(
        f"/api/products/{product_id}/orient",
        data={"meta": json.dumps(meta)},
        files={
            "rgb": ("rgb.png", png(rgb), "image/png"),
            "depth": ("depth.png", png(depth), "image/png"),
        },
    )
    assert response.status_code == 409
    assert admin.get(f"/api/products/{product_id}/ring.png").status_code == 409


def _bad_model_cases(scan):  # type: ignore[no-untyped-def]
    two = scan.views[:2]
    skewed = np.eye(4)
    skewed[0, 1] = 0.5
    return {
        "no views": _model_request(scan, views=[], poses=[]),
        "more poses than images": _model_request(
            scan, views=two, poses=[v[2].tolist() for v in scan.views[:3]]
        ),
        "non-rigid pose": _model_request(
            scan, views=two, poses=[two[0][2].tolist(), skewed.tolist()]
        ),
    }


@pytest.mark.parametrize("case", ["no views", "more poses than images", "non-rigid pose"])
def test_bad_model_upload_is_422_and_leaves_no_model(admin, object_scan, case: str) -> None:  # type: ignore[no-untyped-def]
    product_id = _new_product(admin, object_scan)
    data, files = _bad_model_cases(object_scan)[case]
    response = admin.post(f"/api/products/{product_id}/model", data=data, files=files or None)
    assert response.status_code == 422, response.text
    assert response.json()["detail"]
    assert admin.get(f"/api/products/{product_id}").json()["has_model"] is False


@pytest.mark.parametrize(
    "body",
    [
        {"name": "x", "width": 0, "length": 0.1, "height": 0.1},
        {"name": "", "width": 0.1, "length": 0.1, "height": 0.1},
        {"name": "x", "width": 0.1, "length": 0.1},
    ],
)
def test_bad_product_is_422(admin, body: dict) -> None:
    assert admin.post("/api/products", json=body).status_code == 422


def test_unknown_product_is_404(admin) -> None:
    assert admin.get("/api/products/99999999").status_code == 404


def test_chosen_face_is_marked_on_the_ring_for_every_browser(admin, modelled_product: int) -> None:
    import cv2

    ring = cv2.imdecode(
        np.frombuffer(admin.get(f"/api/products/{modelled_product}/ring.png").content, np.uint8),
        cv2.IMREAD_COLOR,
    )
    h, w = ring.shape[:2]
    click = {"ring_x": w / 2, "ring_y": h * 0.1}
    chosen = admin.put(f"/api/products/{modelled_product}/face", json=click).json()
    x, y = admin.get(f"/api/products/{modelled_product}").json()["ring_marker"]
    assert 0 <= x < w and 0 <= y < h
    # the marker is on the chosen face: clicking it gives the same rotation back
    again = admin.put(
        f"/api/products/{modelled_product}/face", json={"ring_x": x, "ring_y": y}
    ).json()
    assert math.remainder(
        again["requested_rotation"] - chosen["requested_rotation"], 2 * math.pi
    ) == pytest.approx(0.0, abs=math.radians(3))
