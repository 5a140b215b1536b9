"""The numbers page's robot statistics (outcomes over time, failures by reason) and the training
export as a streamed download with a count header for its progress."""

from __future__ import annotations

import json
import uuid

import httpx
import pytest

from pickgrid.store.robot_stats import NO_REASON, failure_reason
from tests.api import scanfactory as sf
from tests.conftest import LiveServer

RESULTS = [  # (success, error) per label, as the robot reports them
    (True, None),
    (False, "no seal at the pick point"),
    (False, "no seal at the pick point"),
    (False, "arm error: 31 collision; the product was put back at its pick point"),
    (False, "not attempted: worker stopped"),
]


def _submitted_and_reported(server: LiveServer, cell: str) -> int:
    """A scan of `cell` with one label per RESULTS entry, submitted; the robot reports RESULTS."""
    with server.client() as admin:
        scan_id = sf.new_scan(admin, cell=cell)
        ids = [
            admin.post(
                f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 10 + 10 * i, "v": 20}
            ).json()["id"]
            for i in range(len(RESULTS))
        ]
        job_id = admin.post(f"/api/scans/{scan_id}/submit").json()["job_id"]
    worker = f"stats-{uuid.uuid4().hex[:6]}"
    with server.client(server.token("robot")) as robot:
        while (job := robot.post("/api/jobs/claim", json={"worker": worker})).status_code == 200:
            claimed = job.json()
            results = []
            if claimed["id"] == job_id:
                results = [
                    {"label_id": i, "success": ok, **({"error": e} if e else {})}
                    for i, (ok, e) in zip(ids, RESULTS, strict=True)
                ]
            done = robot.post(
                f"/api/jobs/{claimed['id']}/complete", json={"worker": worker, "results": results}
            )
            assert done.status_code == 200, done.text
    return scan_id


@pytest.mark.parametrize(
    ("error", "reason"),
    [
        ("no seal at the pick point", "no seal at the pick point"),
        ("arm error: 31 collision; the product was put back", "arm error"),
        ("arm error: 22 self-collision", "arm error"),
        ("not attempted: worker stopped", "not attempted: worker stopped"),
        ("not attempted: arm error: 31", "not attempted: arm error"),
        ("invalid: no position", "invalid"),
        (None, NO_REASON),
        ("  ", NO_REASON),
    ],
)
def test_failures_are_grouped_by_the_first_clause_of_their_error(error, reason) -> None:
    assert failure_reason(error) == reason


def test_robot_statistics_count_picks_successes_and_failures_by_reason(
    server: LiveServer, admin: httpx.Client
) -> None:
    def stats() -> tuple[int, int, dict[str, int]]:
        body = admin.get("/api/metrics/robot", params={"bucket": "day"}).json()
        picks = sum(p["picks"] for p in body["periods"])
        ok = sum(p["succeeded"] for p in body["periods"])
        return picks, ok, {f["reason"]: f["count"] for f in body["failures"]}

    picks, ok, failures = stats()
    _submitted_and_reported(server, "stats-cell")
    picks2, ok2, failures2 = stats()
    assert (picks2 - picks, ok2 - ok) == (5, 1)
    grown = {r: n - failures.get(r, 0) for r, n in failures2.items() if n != failures.get(r, 0)}
    assert grown == {
        "no seal at the pick point": 2,
        "arm error": 1,
        "not attempted: worker stopped": 1,
    }
    counts = list(failures2.values())
    assert counts == sorted(counts, reverse=True)  # commonest first


def test_robot_statistics_per_minute_and_refusals(server: LiveServer, admin: httpx.Client) -> None:
    body = admin.get("/api/metrics/robot", params={"bucket": "minute"}).json()
    assert body["bucket"] == "minute"
    assert all(len(p["period"]) == len("2026-01-01T10:42Z") for p in body["periods"])
    assert admin.get("/api/metrics/robot", params={"bucket": "week"}).status_code == 422
    with server.client(server.token("robot")) as robot:
        assert robot.get("/api/metrics/robot").status_code == 403
    with server.client(server.token("labeller")) as lab:
        assert lab.get("/api/metrics/robot").status_code == 200


def test_export_streams_coco_with_one_line_per_scan_and_a_count_header(
    server: LiveServer, admin: httpx.Client
) -> None:
    cell = f"export-{uuid.uuid4().hex[:6]}"
    scans = [_submitted_and_reported(server, cell) for _ in range(2)]
    response = admin.get("/api/export", params={"format": "coco", "cell": cell})
    assert response.status_code == 200, response.text
    assert response.headers["x-export-scans"] == "2"
    assert "attachment" in response.headers["content-disposition"]
    assert response.headers["content-disposition"].endswith('.json"')
    lines = response.text.splitlines()
    assert len(lines) == 2 + 2  # the head, one line per scan, the tail
    coco = json.loads(response.text)
    assert [image["id"] for image in coco["images"]] == scans
    assert len(coco["annotations"]) == 2 * len(RESULTS)
    assert len({a["id"] for a in coco["annotations"]}) == len(coco["annotations"])
    assert {c["name"] for c in coco["categories"]} == {"pick", "place"}
    ann = coco["annotations"][0]
    assert ann["keypoints"][2] == 2 and ann["image_id"] == scans[0]
    assert coco["images"][0]["file_name"] == f"/api/scans/{scans[0]}/rgb"


def test_export_jsonl_is_one_scan_per_line(server: LiveServer, admin: httpx.Client) -> None:
    cell = f"export-{uuid.uuid4().hex[:6]}"
    scans = [_submitted_and_reported(server, cell) for _ in range(3)]
    response = admin.get("/api/export", params={"format": "jsonl", "cell": cell})
    assert response.headers["x-export-scans"] == "3"
    assert response.headers["content-type"].startswith("application/x-ndjson")
    records = [json.loads(line) for line in response.text.splitlines()]
    assert [r["id"] for r in records] == scans
    assert all(len(r["annotations"]) == len(RESULTS) for r in records)
    outcomes = [a["outcome"]["success"] for a in records[0]["annotations"]]
    assert outcomes == [ok for ok, _ in RESULTS]


def test_an_empty_export_is_still_a_valid_file(admin: httpx.Client) -> None:
    response = admin.get("/api/export", params={"format": "coco", "cell": "no-such-cell"})
    assert response.headers["x-export-scans"] == "0"
    assert json.loads(response.text)["images"] == []
    jsonl = admin.get("/api/export", params={"format": "jsonl", "cell": "no-such-cell"})
    assert jsonl.text == ""


def test_only_an_admin_may_export(server: LiveServer, admin: httpx.Client) -> None:
    with server.client(server.token("labeller")) as lab:
        assert lab.get("/api/export").status_code == 403
    assert admin.get("/api/export", params={"format": "xml"}).status_code == 422


def test_robot_statistics_since_and_until_limit_the_reports(
    server: LiveServer, admin: httpx.Client
) -> None:
    from datetime import UTC, datetime, timedelta

    _submitted_and_reported(server, "stats-since")
    now = datetime.now(UTC)

    def picks(**params: str) -> int:
        body = admin.get("/api/metrics/robot", params=params).json()
        return sum(p["picks"] for p in body["periods"])

    assert picks(since=(now - timedelta(hours=1)).isoformat()) >= len(RESULTS)
    assert picks(since=(now + timedelta(hours=1)).isoformat()) == 0
    assert picks(until=(now - timedelta(days=3650)).isoformat()) == 0
    assert picks(since=(now - timedelta(hours=1)).strftime("%Y-%m-%dT%H:%M:%SZ")) >= len(RESULTS)


@pytest.mark.parametrize("chunk", [1, 2, 50])
def test_export_lines_make_one_valid_file_whatever_the_read_chunk(
    server: LiveServer, chunk
) -> None:
    from pickgrid.store.db import make_engine, make_session_factory
    from pickgrid.store.export import export_lines, export_scan_ids

    cell = f"chunks-{uuid.uuid4().hex[:6]}"
    scans = [_submitted_and_reported(server, cell) for _ in range(3)]
    engine = make_engine(server.settings.resolved_database_url)
    try:
        sessions = make_session_factory(engine)
        with sessions() as session:
            ids = export_scan_ids(session, cell=cell)
        assert ids == scans
        coco = "".join(export_lines(sessions, ids, "coco", chunk=chunk))
        jsonl = "".join(export_lines(sessions, ids, "jsonl", chunk=chunk))
    finally:
        engine.dispose()
    parsed = json.loads(coco)
    assert [image["id"] for image in parsed["images"]] == scans
    assert [a["id"] for a in parsed["annotations"]] == list(range(1, 3 * len(RESULTS) + 1))
    assert len(coco.splitlines()) == len(scans) + 2
    assert [json.loads(line)["id"] for line in jsonl.splitlines()] == scans
    with pytest.raises(ValueError, match="coco or jsonl"):
        next(export_lines(sessions, ids, "xml"))
