"""A click's change of one label (create, patch, delete), on both databases alike.

On PostgreSQL the single-label routes first try one statement that writes the label and its event
together (store/labels_one_trip.py) and fall back to the general path when it changes nothing. These
tests hold the two paths to one behaviour: each accepted change leaves exactly one event with the
payload the general path writes, and each refused one (unknown scan or label, a frozen scan, a
position outside the image, another labeller's lease) answers the same error and writes nothing.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from sqlalchemy import create_engine, text

from pickgrid.store import labels_one_trip
from pickgrid.store.db import make_engine
from pickgrid.store.models import utcnow
from pickgrid.store.users import token_owner
from tests.api import scanfactory as sf
from tests.conftest import ADMIN_TOKEN, LiveServer


@pytest.fixture
def events_of(server: LiveServer) -> Iterator[Any]:
    """events_of(scan_id): the scan's label events as (type, payload) in the order written."""
    engine = create_engine(server.settings.resolved_database_url)

    def read(scan_id: int) -> list[tuple[str, dict[str, Any]]]:
        with engine.connect() as connection:
            rows = connection.execute(
                text(
                    "SELECT type, payload FROM events WHERE scan_id = :scan AND type LIKE 'label.%'"
                    " ORDER BY id"
                ),
                {"scan": scan_id},
            )
            return [(row.type, _json(row.payload)) for row in rows]

    yield read
    engine.dispose()


def _json(value: Any) -> dict[str, Any]:
    return value if isinstance(value, dict) else json.loads(value)


def _labels(client: httpx.Client, scan_id: int) -> list[dict[str, Any]]:
    response = client.get(f"/api/scans/{scan_id}/labels")
    assert response.status_code == 200
    return response.json()


def test_each_change_of_one_label_logs_one_event(admin: httpx.Client, events_of: Any) -> None:
    scan_id = sf.new_scan(admin)
    made = admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 6})
    assert made.status_code == 201
    label = made.json()
    assert (label["status"], label["source"], label["yaw"]) == ("accepted", "manual", 0.0)
    moved = admin.patch(f"/api/labels/{label['id']}", json={"u": 7.5, "yaw": 0.5})
    assert moved.status_code == 200
    assert (moved.json()["u"], moved.json()["v"], moved.json()["yaw"]) == (7.5, 6.0, 0.5)
    rejected = admin.patch(f"/api/labels/{label['id']}", json={"status": "rejected"})
    assert (rejected.json()["status"], rejected.json()["u"]) == ("rejected", 7.5)
    assert admin.delete(f"/api/labels/{label['id']}").status_code == 204
    assert _labels(admin, scan_id) == []
    assert events_of(scan_id) == [
        (
            "label.created",
            {"label_id": label["id"], "kind": "pick", "source": "manual", "status": "accepted"},
        ),
        ("label.updated", {"label_id": label["id"], "fields": ["u", "yaw"]}),
        ("label.updated", {"label_id": label["id"], "fields": ["status"]}),
        ("label.deleted", {"label_id": label["id"]}),
    ]


def test_a_create_sent_again_returns_its_label_and_logs_once(
    admin: httpx.Client, events_of: Any
) -> None:
    scan_id = sf.new_scan(admin)
    body = {"kind": "place", "u": 9, "v": 9, "source": "grid", "client_key": "click-1"}
    first = admin.post(f"/api/scans/{scan_id}/labels", json=body)
    again = admin.post(f"/api/scans/{scan_id}/labels", json=body)
    assert (first.status_code, again.status_code) == (201, 201)
    assert first.json() == again.json()
    assert first.json()["status"] == "suggested"  # a grid label defaults to suggested
    assert [kind for kind, _ in events_of(scan_id)] == ["label.created"]


def test_a_move_clears_the_lifted_position_and_a_status_change_keeps_it(
    admin: httpx.Client,
) -> None:
    scan_id = sf.new_scan(admin)
    body = {"kind": "pick", "u": 4, "v": 4, "position": [0.1, 0.2, 0.3], "grid_index": [1, 2]}
    label = admin.post(f"/api/scans/{scan_id}/labels", json=body).json()
    assert label["grid_index"] == [1, 2]
    accepted = admin.patch(f"/api/labels/{label['id']}", json={"status": "accepted"}).json()
    assert accepted["position"] == [0.1, 0.2, 0.3]
    moved = admin.patch(f"/api/labels/{label['id']}", json={"v": 5}).json()
    assert moved["position"] is None


def test_refused_changes_answer_alike_and_write_nothing(
    admin: httpx.Client, events_of: Any
) -> None:
    scan_id = sf.new_scan(admin)  # 640 x 480 (scanfactory)
    label = admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 5}).json()
    before = events_of(scan_id)
    outside = admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 1e4})
    assert outside.status_code == 422 and "outside" in outside.json()["detail"]
    moved_out = admin.patch(f"/api/labels/{label['id']}", json={"u": -3})
    assert moved_out.status_code == 422 and "outside" in moved_out.json()["detail"]
    assert admin.post("/api/scans/999999/labels", json={"kind": "pick", "u": 1, "v": 1}).status_code == 404  # fmt: skip
    assert admin.patch("/api/labels/999999", json={"u": 1}).status_code == 404
    assert admin.delete("/api/labels/999999").status_code == 404
    assert _labels(admin, scan_id) == [label]
    assert events_of(scan_id) == before

    assert admin.post(f"/api/scans/{scan_id}/submit").status_code == 201
    frozen = [
        admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 1, "v": 1}),
        admin.patch(f"/api/labels/{label['id']}", json={"u": 6}),
        admin.delete(f"/api/labels/{label['id']}"),
    ]
    assert [r.status_code for r in frozen] == [409, 409, 409]
    assert all("frozen" in r.json()["detail"] for r in frozen)
    assert _labels(admin, scan_id) == [label]
    assert [kind for kind, _ in events_of(scan_id)] == [kind for kind, _ in before]


def test_another_labellers_lease_refuses_a_move_and_a_delete(
    server: LiveServer, events_of: Any
) -> None:
    holder, other = server.token("labeller"), server.token("labeller")
    with server.client() as admin:
        sf.new_scan(admin, cell="clicks-lease-cell")  # so that the queue has a scan to lease
    with server.client(holder) as a, server.client(other) as b:
        leased = a.post("/api/queue/next", json={"lease_seconds": 60})
        assert leased.status_code == 200
        scan_id = leased.json()["id"]
        label = a.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 2, "v": 2})
        assert label.status_code == 201
        label_id = label.json()["id"]
        before = events_of(scan_id)
        refused = [
            b.patch(f"/api/labels/{label_id}", json={"u": 3}),
            b.delete(f"/api/labels/{label_id}"),
        ]
        assert [r.status_code for r in refused] == [409, 409]
        assert all("someone else" in r.json()["detail"] for r in refused)
        assert label.json() in _labels(a, scan_id)
        assert events_of(scan_id) == before
        with server.client() as admin:  # an admin is not bound by a labeller's lease
            assert admin.patch(f"/api/labels/{label_id}", json={"u": 3}).status_code == 200
        assert a.patch(f"/api/labels/{label_id}", json={"u": 4}).json()["u"] == 4


def test_on_postgresql_a_valid_click_is_one_statement_and_a_refused_one_none(
    server: LiveServer, admin: httpx.Client, events_of: Any
) -> None:
    """The fast path itself: it makes the change (so the routes above did not all fall back to
    the general path) in one autocommitted statement, and declines what it cannot check."""
    if server.database != "postgresql":
        pytest.skip("the one-statement path is PostgreSQL's")
    scan_id = sf.new_scan(admin)
    engine = make_engine(server.settings.resolved_database_url)
    admin_user = token_owner(engine, ADMIN_TOKEN)
    assert admin_user is not None
    try:
        with engine.connect() as connection:
            now = utcnow()
            made = labels_one_trip.create(
                connection, scan_id, {"kind": "pick", "u": 3.0, "v": 4.0}, admin_user, now
            )
            assert made is not None and (made.u, made.v, made.created_at) == (3.0, 4.0, now)
            assert not connection.in_transaction()  # committed by itself, nothing left open
            assert connection.connection.dbapi_connection.autocommit is False  # type: ignore[union-attr]
            outside = {"kind": "pick", "u": 3.0, "v": -9.0}
            assert labels_one_trip.create(connection, scan_id, outside, admin_user, now) is None
            moved = labels_one_trip.patch(connection, made.id, {"u": 8.0}, admin_user, now)
            assert moved is not None and (moved.u, moved.v) == (8.0, 4.0)
            assert labels_one_trip.patch(connection, made.id, {"v": 1e6}, admin_user, now) is None
            gone = labels_one_trip.delete(connection, made.id, admin_user, now)
            assert gone is not None and gone.id == made.id
            assert labels_one_trip.delete(connection, made.id, admin_user, now) is None
    finally:
        engine.dispose()
    assert [kind for kind, _ in events_of(scan_id)] == [
        "label.created",
        "label.updated",
        "label.deleted",
    ]


@pytest.mark.parametrize("revocation", ["deactivated", "replaced", "made a robot"])
def test_a_token_revoked_after_its_clicks_is_refused_at_once_and_changes_nothing(
    server: LiveServer, events_of: Any, revocation: str
) -> None:
    """On PostgreSQL the gate takes a recent token's user from its cache: the click's statement
    checks the token again, so a revocation made in the database (by any process or tool) stops
    the very next click, and the general path answers 401 (403 for a changed role)."""
    token = server.token("labeller")
    with server.client() as admin:
        scan_id = sf.new_scan(admin, cell=f"clicks-revoked-{revocation.replace(' ', '-')}")
    with server.client(token) as labeller:
        made = labeller.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 2, "v": 2})
        assert made.status_code == 201  # the token is known (and cached) now
        label_id = made.json()["id"]
        assert labeller.patch(f"/api/labels/{label_id}", json={"u": 3}).status_code == 200
        before = events_of(scan_id)
        change = {
            "deactivated": "SET active = false",
            "replaced": "SET token_hash = :other",
            "made a robot": "SET role = 'robot'",
        }[revocation]
        engine = create_engine(server.settings.resolved_database_url)
        with engine.begin() as connection:
            connection.execute(
                text(f"UPDATE users {change} WHERE token_hash = :h"),  # noqa: S608
                {
                    "h": hashlib.sha256(token.encode()).hexdigest(),
                    "other": hashlib.sha256(b"another token").hexdigest(),
                },
            )
        engine.dispose()
        refused = [
            labeller.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 4, "v": 4}),
            labeller.patch(f"/api/labels/{label_id}", json={"u": 5}),
            labeller.delete(f"/api/labels/{label_id}"),
        ]
        expected = 403 if revocation == "made a robot" else 401
        assert [r.status_code for r in refused] == [expected] * 3
    with server.client() as admin:
        labels = _labels(admin, scan_id)
    assert [(label["id"], label["u"]) for label in labels] == [(label_id, 3)]
    assert events_of(scan_id) == before


def test_the_token_cache_keeps_its_own_copy_refreshes_evicts_and_stays_bounded() -> None:
    from sqlalchemy.orm import make_transient_to_detached

    from pickgrid.api.limits import TokenCache
    from pickgrid.store.models import User

    def user(id_: int, role: str = "labeller") -> User:
        row = User(**{column.key: None for column in User.__table__.c})
        row.id, row.role = id_, role
        make_transient_to_detached(row)
        return row

    cache = TokenCache(size=2)
    first = user(1)
    cache.put("a", first)
    held = cache.get("a")
    assert (
        held is not None and held is not first and held.id == 1
    )  # a copy: the caller's may join a session
    cache.put("a", user(1))
    assert cache.get("a") is held  # unchanged: kept, not copied again
    cache.put("a", user(1, role="robot"))
    assert cache.get("a").role == "robot"  # type: ignore[union-attr]
    cache.put("a", None)  # a lookup that found no user evicts
    assert cache.get("a") is None
    for i, token in enumerate("bcd"):
        cache.put(token, user(10 + i))
    assert len(cache) == 2 and cache.get("b") is None and cache.get("d") is not None
