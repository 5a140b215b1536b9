"""Suggestions before any click: repeat trays computed in the background, and external predictions.

Trays are rendered (`pickgrid.sim.tray`) and uploaded as a robot would; the server is the real one
(SQLite and PostgreSQL). The background computation is held behind a gate where a test must see it
pending, so no test depends on how fast it runs.
"""

from __future__ import annotations

import asyncio
import json
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import replace
from datetime import timedelta
from typing import Any

import httpx
import numpy as np
import pytest
import websockets

from pickgrid.api.repeat_runner import RepeatRunner
from pickgrid.sim.tray import TrayScan, TraySpec, render_tray_scan
from pickgrid.store import suggestions as store
from pickgrid.store.models import ScanSuggestions, utcnow
from tests.api import scanfactory as sf
from tests.api.test_ws import run_async
from tests.conftest import ADMIN_TOKEN, LiveServer

TOLERANCE = 0.02  # metres
HIGH = 0.6  # pickgrid.repeat.HIGH_CONFIDENCE
SOAP = TraySpec(
    shape="box", width=0.058, length=0.135, height=0.03, rows=3, cols=3,
    width_px=640, height_px=360, colour=(60, 140, 200),
)  # fmt: skip
CANS = TraySpec(rows=2, cols=3, width_px=640, height_px=360)


def runner_of(server: LiveServer) -> RepeatRunner:
    runner = server.app.state.pickgrid.repeat  # type: ignore[attr-defined]
    assert isinstance(runner, RepeatRunner)
    return runner


def upload_tray(client: httpx.Client, scan: TrayScan, product_id: int | None) -> int:
    meta = {"camera": scan.camera.to_dict(), "kind": "pick", "product_id": product_id}
    files = {
        "rgb": ("rgb.png", sf.png(scan.rgb), "image/png"),
        "depth": ("depth.png", sf.png(scan.depth_raw), "image/png"),
    }
    response = client.post("/api/scans", files=files, data={"meta": json.dumps(meta)})
    assert response.status_code == 201, response.text
    return int(response.json()["id"])


def new_product(client: httpx.Client, spec: TraySpec) -> int:
    length = spec.length if spec.shape == "box" else spec.width
    body = {"name": f"p-{uuid.uuid4().hex[:6]}", "width": spec.width, "length": length}
    response = client.post("/api/products", json={**body, "height": spec.height})
    assert response.status_code == 201, response.text
    return int(response.json()["id"])


def label_all(client: httpx.Client, scan_id: int, scan: TrayScan) -> None:
    """The labeller's accepted picks on an earlier tray: every product, at its yaw."""
    labels = [
        {"kind": "pick", "u": float(p.pixel[0]), "v": float(p.pixel[1]), "yaw": p.yaw}
        for p in scan.products
    ]
    response = client.post(f"/api/scans/{scan_id}/labels/bulk", json={"labels": labels})
    assert response.status_code == 201, response.text


def suggestions(client: httpx.Client, scan_id: int) -> dict[str, Any]:
    response = client.get(f"/api/scans/{scan_id}/suggestions")
    assert response.status_code == 200, response.text
    return response.json()


def wait_settled(client: httpx.Client, scan_id: int, seconds: float = 60.0) -> dict[str, Any]:
    """The scan's suggestions once they are no longer pending (or after `seconds`)."""
    deadline = time.monotonic() + seconds
    body = suggestions(client, scan_id)
    while body["status"] == "pending" and time.monotonic() < deadline:
        time.sleep(0.1)
        body = suggestions(client, scan_id)
    return body


@pytest.fixture
def gate(server: LiveServer, monkeypatch: pytest.MonkeyPatch) -> Iterator[threading.Event]:
    """Hold the server's repeat computations until the test sets the event."""
    runner = runner_of(server)
    opened = threading.Event()
    original: Callable[[int], Any] = runner.compute

    def gated(scan_id: int) -> Any:
        assert opened.wait(60), "the test never opened the gate"
        return original(scan_id)

    monkeypatch.setattr(runner, "compute", gated)
    yield opened
    opened.set()


def within(body: dict[str, Any], scan: TrayScan) -> np.ndarray:
    """Per suggestion: its distance (metres) to the nearest true top-face centre."""
    truth = np.array([p.centre_world for p in scan.products])
    return np.array(
        [np.linalg.norm(truth - np.array(s["position"]), axis=1).min() for s in body["suggestions"]]
    )


def test_a_scan_without_earlier_labels_gets_none_with_a_reason(admin: httpx.Client) -> None:
    product = new_product(admin, SOAP)
    scan_id = upload_tray(admin, render_tray_scan(replace(SOAP, seed=1)), product)
    body = suggestions(admin, scan_id)
    assert body["status"] == "none"
    assert "no accepted labels" in body["reason"]
    assert body["suggestions"] == []
    no_product = sf.new_scan(admin)
    assert suggestions(admin, no_product) == {
        "status": "none",
        "reason": "the scan names no product",
        "suggestions": [],
    }


def test_a_repeat_tray_is_suggested_in_the_background_and_announced_live(
    server: LiveServer, admin: httpx.Client, gate: threading.Event
) -> None:
    product = new_product(admin, SOAP)
    first = render_tray_scan(replace(SOAP, seed=2))
    label_all(admin, upload_tray(admin, first, product), first)
    second = render_tray_scan(
        replace(SOAP, seed=3, yaw=0.6, offset=(0.03, 0.02), missing=((1, 1),))
    )
    labeller = server.client(server.token("labeller"))
    url = server.url.replace("http", "ws") + f"/api/ws?token={ADMIN_TOKEN}"

    async def scenario() -> tuple[int, dict[str, Any], dict[str, Any]]:
        async with websockets.connect(url) as ws:
            assert json.loads(await asyncio.wait_for(ws.recv(), 10))["type"] == "hello"
            scan_id = await asyncio.to_thread(upload_tray, admin, second, product)
            early = await asyncio.to_thread(suggestions, labeller, scan_id)  # gate still closed
            gate.set()
            while True:
                event = json.loads(await asyncio.wait_for(ws.recv(), 60))
                if event["type"] == "suggestions.ready" and event["scan_id"] == scan_id:
                    return scan_id, early, event

    images = server.app.state.pickgrid.images  # type: ignore[attr-defined]
    before = images.decodes()
    scan_id, early, event = run_async(scenario())
    assert early == {"status": "pending", "reason": None, "suggestions": []}
    assert event["status"] == "ready"
    assert images.decodes() == before  # computed in a grid worker, off the API process's GIL
    body = suggestions(labeller, scan_id)
    assert body["status"] == "ready"
    assert {s["source"] for s in body["suggestions"]} == {"repeat"}
    confident = [s for s in body["suggestions"] if s["score"] >= HIGH]
    assert len(confident) == len(second.products)
    assert np.all(within({"suggestions": confident}, second) < TOLERANCE)
    assert all(-np.pi < s["yaw"] <= np.pi and 0 <= s["score"] <= 1 for s in body["suggestions"])
    labeller.close()


def test_a_can_tray_uploaded_under_the_soap_product_gets_none(admin: httpx.Client) -> None:
    product = new_product(admin, SOAP)
    first = render_tray_scan(replace(SOAP, seed=4))
    label_all(admin, upload_tray(admin, first, product), first)
    cans = upload_tray(admin, render_tray_scan(replace(CANS, seed=5)), product)
    body = wait_settled(admin, cans)
    assert body == {
        "status": "none",
        "reason": "the scan does not show this product",
        "suggestions": [],
    }


def test_a_batch_uploaded_before_any_label_is_suggested_once_the_first_tray_is_submitted(
    server: LiveServer, admin: httpx.Client
) -> None:
    product = new_product(admin, SOAP)
    first = render_tray_scan(replace(SOAP, seed=14))
    later = render_tray_scan(replace(SOAP, seed=15, yaw=-0.4, offset=(0.02, 0.01)))
    first_id = upload_tray(admin, first, product)
    later_id = upload_tray(admin, later, product)
    assert suggestions(admin, later_id)["status"] == "none"
    label_all(admin, first_id, first)
    assert admin.post(f"/api/scans/{first_id}/submit").status_code == 201
    body = wait_settled(admin, later_id, seconds=5.0)
    deadline = time.monotonic() + 60
    while body["status"] == "none" and time.monotonic() < deadline:  # woken in the background
        time.sleep(0.1)
        body = wait_settled(admin, later_id)
    assert body["status"] == "ready"
    confident = [s for s in body["suggestions"] if s["score"] >= HIGH]
    assert len(confident) == len(later.products)
    assert np.all(within({"suggestions": confident}, later) < TOLERANCE)


def test_a_crash_in_the_computation_stores_none_never_pending(
    server: LiveServer, admin: httpx.Client, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(scan_id: int) -> Any:
        raise RuntimeError("boom")

    monkeypatch.setattr(runner_of(server), "compute", broken)
    product = new_product(admin, SOAP)
    first = render_tray_scan(replace(SOAP, seed=6))
    label_all(admin, upload_tray(admin, first, product), first)
    scan_id = upload_tray(admin, render_tray_scan(replace(SOAP, seed=7)), product)
    body = wait_settled(admin, scan_id)
    assert body["status"] == "none"
    assert "could not be computed (RuntimeError)" in body["reason"]


def test_rows_left_pending_by_a_restart_are_computed_again_or_given_up(
    server: LiveServer, admin: httpx.Client
) -> None:
    state = server.app.state.pickgrid  # type: ignore[attr-defined]
    lost, spent = sf.new_scan(admin), sf.new_scan(admin)
    with state.sessions() as session:
        old = utcnow() - timedelta(hours=1)
        for scan_id, attempts in ((lost, 0), (spent, store.MAX_ATTEMPTS)):
            session.add(
                ScanSuggestions(
                    scan_id=scan_id, source=store.REPEAT, status="pending", suggestions=[],
                    attempts=attempts, updated_at=old,
                )
            )  # fmt: skip
        session.commit()
    assert {lost, spent} <= set(runner_of(server).sweep_once())
    assert wait_settled(admin, lost)["reason"] == "the scan names no product"
    given_up = wait_settled(admin, spent)
    assert given_up["status"] == "none"
    assert f"({store.MAX_ATTEMPTS} attempts)" in given_up["reason"]


def label_studio(scan_id_width: int, height: int, points: list[tuple[float, float, float]]) -> dict:
    return {
        "model_version": "ls-2",
        "score": 0.8,
        "result": [
            {
                "id": f"k{k}",
                "from_name": "kp",
                "to_name": "image",
                "type": "keypointlabels",
                "original_width": scan_id_width,
                "original_height": height,
                "image_rotation": 0,
                "value": {"x": x, "y": y, "width": 0.4, "keypointlabels": ["pick"]},
                "meta": {"yaw": yaw},
            }
            for k, (x, y, yaw) in enumerate(points)
        ],
    }


def test_predictions_in_both_forms_round_trip_beside_the_repeat_ones(
    server: LiveServer, admin: httpx.Client
) -> None:
    scan_id = sf.new_scan(admin)  # 64 x 48
    model = server.client(server.token("model"))
    ours = {
        "model_version": "v1",
        "suggestions": [{"u": 10.0, "v": 20.0, "yaw": 0.5, "score": 0.9}],
    }
    response = model.post(f"/api/scans/{scan_id}/predictions", json=ours)
    assert response.status_code == 201, response.text
    assert response.json() == {"count": 1}
    robot = server.client(server.token("robot"))
    ls = label_studio(64, 48, [(50.0, 25.0, 1.0), (100.0, 0.0, 4.0)])
    response = robot.post(f"/api/scans/{scan_id}/predictions", json=ls)
    assert response.status_code == 201, response.text
    assert response.json() == {"count": 2}
    body = suggestions(admin, scan_id)
    assert body["status"] == "ready"
    by_source: dict[str, list[dict[str, Any]]] = {}
    for s in body["suggestions"]:
        by_source.setdefault(s["source"], []).append(s)
    assert set(by_source) == {"model:v1", "model:ls-2"}
    (v1,) = by_source["model:v1"]
    assert (v1["u"], v1["v"], v1["yaw"], v1["score"]) == (10.0, 20.0, 0.5, 0.9)
    assert v1["position"] is not None and len(v1["position"]) == 3  # lifted with the scan's depth
    centre, corner = by_source["model:ls-2"]
    assert (centre["u"], centre["v"], centre["score"]) == (31.5, 11.5, 0.8)
    assert centre["yaw"] == pytest.approx(1.0)
    assert (corner["u"], corner["v"]) == (63.5, -0.5)
    assert corner["yaw"] == pytest.approx(4.0 - 2 * np.pi)
    # the same version posted again replaces its predictions
    again = {"model_version": "v1", "suggestions": []}
    assert model.post(f"/api/scans/{scan_id}/predictions", json=again).json() == {"count": 0}
    assert {s["source"] for s in suggestions(admin, scan_id)["suggestions"]} == {"model:ls-2"}
    model.close()
    robot.close()


BAD_PREDICTIONS: dict[str, tuple[Any, int]] = {
    "off the image": (
        {"model_version": "v", "suggestions": [{"u": 64.0, "v": 2.0, "yaw": 0, "score": 0.5}]},
        422,
    ),
    "negative pixel": (
        {"model_version": "v", "suggestions": [{"u": -3.0, "v": 2.0, "score": 0.5}]},
        422,
    ),
    "score above one": ({"model_version": "v", "suggestions": [{"u": 1, "v": 2, "score": 2}]}, 422),
    "no model version": ({"suggestions": [{"u": 1, "v": 2, "score": 0.5}]}, 422),
    "unknown field": (
        {"model_version": "v", "suggestions": [{"u": 1, "v": 2, "score": 0.5, "z": 1}]},
        422,
    ),
    "too many": (
        {"model_version": "v", "suggestions": [{"u": 1, "v": 2, "score": 0.5}] * 2001},
        422,
    ),
    "percent over 100": (label_studio(64, 48, [(100.5, 10.0, 0.0)]), 422),
    "another aspect": (label_studio(64, 64, [(10.0, 10.0, 0.0)]), 422),
    "rectangle result": (
        {
            "model_version": "v",
            "score": 0.5,
            "result": [
                {
                    "type": "rectanglelabels",
                    "original_width": 64,
                    "original_height": 48,
                    "value": {"x": 1, "y": 1, "width": 5, "height": 5},
                }
            ],
        },  # fmt: skip
        422,
    ),
    "place keypoint": (
        {
            **label_studio(64, 48, [(10.0, 10.0, 0.0)]),
            "result": [
                {
                    **label_studio(64, 48, [(10.0, 10.0, 0.0)])["result"][0],
                    "value": {"x": 10, "y": 10, "keypointlabels": ["place"]},
                }
            ],
        },  # fmt: skip
        422,
    ),
    "no score anywhere": ({**label_studio(64, 48, [(10.0, 10.0, 0.0)]), "score": None}, 422),
}


@pytest.mark.parametrize("case", sorted(BAD_PREDICTIONS))
def test_bad_predictions_get_a_clear_4xx_and_write_nothing(
    server: LiveServer, admin: httpx.Client, case: str
) -> None:
    scan_id = sf.new_scan(admin)
    body, status = BAD_PREDICTIONS[case]
    response = admin.post(f"/api/scans/{scan_id}/predictions", json=body)
    assert response.status_code == status, response.text
    assert response.json()["detail"]
    assert suggestions(admin, scan_id)["suggestions"] == []


def test_malformed_json_nan_unknown_scan_and_wrong_roles(
    server: LiveServer, admin: httpx.Client
) -> None:
    scan_id = sf.new_scan(admin)
    url = f"/api/scans/{scan_id}/predictions"
    raw = admin.post(
        url, content=b'{"model_version": "v", "sugg', headers={"content-type": "application/json"}
    )
    assert raw.status_code == 422
    nan = b'{"model_version": "v", "suggestions": [{"u": NaN, "v": 1, "score": 0.5}]}'
    assert (
        admin.post(url, content=nan, headers={"content-type": "application/json"}).status_code
        == 422
    )
    good = {"model_version": "v", "suggestions": [{"u": 1.0, "v": 2.0, "score": 0.5}]}
    assert admin.post("/api/scans/999999/predictions", json=good).status_code == 404
    labeller = server.client(server.token("labeller"))
    assert labeller.post(url, json=good).status_code == 403
    model = server.client(server.token("model"))
    assert model.get(f"/api/scans/{scan_id}/suggestions").status_code == 403
    assert model.get("/api/scans").status_code == 403
    assert (
        model.post(
            f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 1, "v": 1}
        ).status_code
        == 403
    )
    assert server.client(None).post(url, json=good).status_code == 401
    assert suggestions(admin, scan_id)["suggestions"] == []
    labeller.close()
    model.close()


def test_the_model_role_may_not_listen_to_events(server: LiveServer) -> None:
    token = server.token("model")

    async def connect() -> None:
        async with websockets.connect(
            server.url.replace("http", "ws") + f"/api/ws?token={token}"
        ) as ws:
            await asyncio.wait_for(ws.recv(), 5)

    with pytest.raises(websockets.ConnectionClosed) as info:
        run_async(connect())
    assert info.value.rcvd is not None and info.value.rcvd.code == 4403
