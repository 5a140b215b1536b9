"""Labels through the API: create, list, patch, delete, bulk changes, submit, each logged."""

from __future__ import annotations

import math
from datetime import UTC, datetime

import pytest
from pydantic import BaseModel

from pickgrid.api.views import iso_from_db_text
from tests.api import scanfactory as sf
from tests.conftest import LiveServer


@pytest.fixture
def scan_id(admin) -> int:
    return sf.new_scan(admin)


def test_manual_label_is_accepted_and_listed(admin, scan_id: int) -> None:
    response = admin.post(
        f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 10, "v": 12, "yaw": 0.5}
    )
    assert response.status_code == 201
    label = response.json()
    assert label["status"] == "accepted" and label["source"] == "manual" and label["kind"] == "pick"
    assert [item["id"] for item in admin.get(f"/api/scans/{scan_id}/labels").json()] == [
        label["id"]
    ]


def test_yaw_comes_back_wrapped(admin, scan_id: int) -> None:
    label = admin.post(
        f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 1, "v": 1, "yaw": 7.0}
    ).json()
    assert math.isclose(label["yaw"], 7.0 - 2 * math.pi)
    label = admin.patch(f"/api/labels/{label['id']}", json={"yaw": -math.pi}).json()
    assert math.isclose(label["yaw"], math.pi)


def test_the_label_list_holds_the_values_each_label_response_gave(admin, scan_id: int) -> None:
    items = [
        {"kind": "pick", "u": 1.25, "v": 2.0, "yaw": 7.0},
        {"kind": "place", "u": 3, "v": 4, "yaw": -math.pi, "status": "rejected"},
        {"kind": "pick", "u": 0.1, "v": 1e-5, "yaw": 1e-7, "source": "grid", "grid_index": [2, -1],
         "position": [0.125, -0.5, 1.0 / 3.0]},
    ]  # fmt: skip
    made = admin.post(f"/api/scans/{scan_id}/labels/bulk", json={"labels": items}).json()
    made.append(admin.patch(f"/api/labels/{made[0]['id']}", json={"u": 5.5}).json())
    del made[0]
    listed = admin.get(f"/api/scans/{scan_id}/labels").json()
    assert listed == sorted(
        made, key=lambda label: label["id"]
    )  # the times too, character for character


@pytest.mark.parametrize(
    "stored, written",
    [
        ("2026-12-20 00:41:42.59692", "2026-12-20T00:41:42.596920Z"),  # PostgreSQL drops zeros
        ("2026-12-20 00:41:42.596920", "2026-12-20T00:41:42.596920Z"),  # SQLite keeps six digits
        ("2026-12-20 00:41:42", "2026-12-20T00:41:42Z"),
        ("2026-12-20 00:41:42.000000", "2026-12-20T00:41:42Z"),
        ("2026-12-20 00:41:42.000001", "2026-12-20T00:41:42.000001Z"),
    ],
)
def test_listed_times_are_written_as_a_label_response_writes_them(
    stored: str, written: str
) -> None:
    moment = datetime.fromisoformat(stored).replace(tzinfo=UTC)
    assert iso_from_db_text(stored) == written == LabelTime(at=moment).model_dump_json()[7:-2]


class LabelTime(BaseModel):
    at: datetime


def test_patch_moves_rotates_and_changes_status(admin, scan_id: int) -> None:
    label = admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 5}).json()
    patched = admin.patch(
        f"/api/labels/{label['id']}", json={"u": 20, "v": 30, "yaw": 1.0, "status": "rejected"}
    )
    assert patched.status_code == 200
    body = patched.json()
    assert (body["u"], body["v"], body["yaw"], body["status"]) == (20, 30, 1.0, "rejected")


def test_delete_removes_one_label(admin, scan_id: int) -> None:
    keep = admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 5}).json()
    gone = admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 9, "v": 9}).json()
    assert admin.delete(f"/api/labels/{gone['id']}").status_code == 204
    assert [item["id"] for item in admin.get(f"/api/scans/{scan_id}/labels").json()] == [keep["id"]]
    assert admin.delete(f"/api/labels/{gone['id']}").status_code == 404


def test_bulk_create_accept_reject_move_and_delete(admin, scan_id: int) -> None:
    items = [
        {"kind": "pick", "u": 4 * i, "v": 10, "source": "grid", "grid_index": [0, i]}
        for i in range(5)
    ]
    created = admin.post(f"/api/scans/{scan_id}/labels/bulk", json={"labels": items}).json()
    assert [label["status"] for label in created] == ["suggested"] * 5
    ids = [label["id"] for label in created]
    accepted = admin.post("/api/labels/status", json={"ids": ids[:3], "status": "accepted"}).json()
    assert {label["status"] for label in accepted} == {"accepted"}
    moved = admin.patch(
        "/api/labels", json={"labels": [{"id": i, "v": 20} for i in ids[:2]]}
    ).json()
    assert [label["v"] for label in moved] == [20, 20]
    assert admin.post("/api/labels/delete", json={"ids": ids[3:]}).json() == {"deleted": 2}
    assert len(admin.get(f"/api/scans/{scan_id}/labels").json()) == 3


def test_group_change_is_all_or_nothing(admin, scan_id: int) -> None:
    label = admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 5}).json()
    response = admin.patch(
        "/api/labels", json={"labels": [{"id": label["id"], "u": 6}, {"id": 99999999, "u": 1}]}
    )
    assert response.status_code == 404
    assert admin.get(f"/api/scans/{scan_id}/labels").json()[0]["u"] == 5


@pytest.mark.parametrize(
    "body",
    [
        {"kind": "grasp", "u": 1, "v": 1},
        {"kind": "pick", "u": "left", "v": 1},
        {"kind": "pick", "v": 1},
        {"kind": "pick", "u": 1e9, "v": 1},
        {"kind": "pick", "u": -5, "v": 1},
        {"kind": "pick", "u": 1, "v": 1, "status": "maybe"},
        {"kind": "pick", "u": 1, "v": 1, "colour": "red"},
    ],
)
def test_bad_label_is_422_and_creates_nothing(admin, scan_id: int, body: dict) -> None:
    response = admin.post(f"/api/scans/{scan_id}/labels", json=body)
    assert response.status_code == 422
    assert response.json()["detail"]
    assert admin.get(f"/api/scans/{scan_id}/labels").json() == []


def test_label_on_unknown_scan_is_404(admin) -> None:
    assert (
        admin.post("/api/scans/99999999/labels", json={"kind": "pick", "u": 1, "v": 1}).status_code
        == 404
    )


def test_listing_an_unknown_scan_is_404_and_a_scan_without_labels_empty(
    admin, scan_id: int
) -> None:
    assert admin.get("/api/scans/99999999/labels").status_code == 404
    assert admin.get(f"/api/scans/{scan_id}/labels").json() == []


def test_submit_makes_one_job_with_positions_and_freezes_labels(admin, scan_id: int) -> None:
    label = admin.post(
        f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 31.5, "v": 23.5}
    ).json()
    admin.post(
        f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 3, "v": 3, "status": "rejected"}
    )
    response = admin.post(f"/api/scans/{scan_id}/submit")
    assert response.status_code == 201
    job = admin.get(f"/api/jobs/{response.json()['job_id']}").json()
    assert [pick["label_id"] for pick in job["picks"]] == [label["id"]]
    # the camera is 0.8 m above the world origin looking down, depth 0.7 m: the point is at z = 0.1
    assert job["picks"][0]["position"] == pytest.approx([0.0, 0.0, 0.1], abs=1e-6)
    assert admin.post(f"/api/scans/{scan_id}/submit").status_code == 409
    assert admin.patch(f"/api/labels/{label['id']}", json={"u": 4}).status_code == 409


def test_submit_without_accepted_labels_is_409(admin, scan_id: int) -> None:
    assert admin.post(f"/api/scans/{scan_id}/submit").status_code == 409
    admin.post(
        f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 3, "v": 3, "status": "suggested"}
    )
    assert admin.post(f"/api/scans/{scan_id}/submit").status_code == 409


def test_labeller_cannot_edit_a_scan_leased_to_another(server: LiveServer) -> None:
    with server.client() as admin:
        scan_id = sf.new_scan(admin, cell="lease-cell")
    first, second = server.token("labeller"), server.token("labeller")
    with server.client(first) as a, server.client(second) as b:
        while True:  # take scans until this one is leased to the first labeller
            got = a.post("/api/queue/next", json={"lease_seconds": 60})
            assert got.status_code == 200
            if got.json()["id"] == scan_id:
                break
            a.post(f"/api/scans/{got.json()['id']}/events", json={"type": "shown"})
            with server.client() as admin:
                admin.post(
                    f"/api/scans/{got.json()['id']}/labels", json={"kind": "pick", "u": 1, "v": 1}
                )
                admin.post(f"/api/scans/{got.json()['id']}/submit")
        assert (
            b.post(
                f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 1, "v": 1}
            ).status_code
            == 409
        )
        assert (
            a.post(
                f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 1, "v": 1}
            ).status_code
            == 201
        )
