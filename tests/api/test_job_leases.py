"""Leases hold: no write after a lease ran out, results tied to the job's picks and the caller's
token, one winner among concurrent submits, bounded leases an admin can free, halted workers."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from pathlib import Path

import httpx
import pytest

from tests.api import scanfactory as sf
from tests.conftest import DATABASES, LiveServer, run_server


@pytest.fixture(params=DATABASES)
def slow_sweep(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[LiveServer]:
    """A server whose lease sweeper never runs during a test: only the statements decide."""
    with run_server(request.param, tmp_path, lease_sweep_seconds=3600.0) as live:
        yield live


def _job(admin: httpx.Client, picks: int = 1) -> tuple[int, list[int]]:
    scan_id = sf.new_scan(admin)
    for k in range(picks):
        admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 10 + k, "v": 10})
    job_id = admin.post(f"/api/scans/{scan_id}/submit").json()["job_id"]
    label_ids = [label["id"] for label in admin.get(f"/api/scans/{scan_id}/labels").json()]
    return job_id, label_ids


def _claim(client: httpx.Client, worker: str, lease: float = 30.0) -> httpx.Response:
    return client.post("/api/jobs/claim", json={"worker": worker, "lease_seconds": lease})


def test_a_completion_after_the_lease_ran_out_is_409(slow_sweep: LiveServer) -> None:
    with slow_sweep.client() as admin, slow_sweep.client(slow_sweep.token("robot")) as robot:
        job_id, (label_id,) = _job(admin)
        assert _claim(robot, "late", lease=0.3).status_code == 200
        time.sleep(0.6)  # the lease ran out; nobody swept or claimed the job yet
        result = [{"label_id": label_id, "success": True}]
        heartbeat = robot.post(f"/api/jobs/{job_id}/heartbeat", json={"worker": "late"})
        assert heartbeat.status_code == 409
        complete = robot.post(
            f"/api/jobs/{job_id}/complete", json={"worker": "late", "results": result}
        )
        assert complete.status_code == 409, complete.text
        fail = robot.post(f"/api/jobs/{job_id}/fail", json={"worker": "late", "error": "x"})
        assert fail.status_code == 409
        assert admin.get(f"/api/jobs/{job_id}").json()["results"] == []


def test_results_must_match_the_jobs_picks(fresh_server: LiveServer) -> None:
    with fresh_server.client() as admin, fresh_server.client(fresh_server.token("robot")) as robot:
        job_id, label_ids = _job(admin, picks=2)
        assert _claim(robot, "w").status_code == 200

        def complete(results: list[dict]) -> httpx.Response:
            return robot.post(
                f"/api/jobs/{job_id}/complete", json={"worker": "w", "results": results}
            )

        unknown = complete([{"label_id": 999_999, "success": True}])
        assert unknown.status_code == 422 and "not a pick" in unknown.text
        twice = complete([{"label_id": label_ids[0], "success": True}] * 2)
        assert twice.status_code == 422 and "twice" in twice.text
        flood = complete([{"label_id": label_ids[0], "success": True}] * 50_000)
        assert flood.status_code in (413, 422)
        extra = {f"k{i}": i for i in range(40)}
        assert complete([{"label_id": label_ids[0], "success": True, **extra}]).status_code == 422
        bulky = {"label_id": label_ids[0], "success": True, "note": "x" * 20_000}
        assert complete([bulky]).status_code == 422
        ok = complete([{"label_id": label_id, "success": True} for label_id in label_ids])
        assert ok.status_code == 200
        assert len(admin.get(f"/api/jobs/{job_id}").json()["results"]) == 2


def test_a_robot_token_acts_only_as_its_own_worker(fresh_server: LiveServer) -> None:
    cell_a = fresh_server.token("robot", worker="cell-A")
    cell_b = fresh_server.token("robot", worker="cell-B")
    unnamed = fresh_server.token("robot")
    with (
        fresh_server.client() as admin,
        fresh_server.client(cell_a) as a,
        fresh_server.client(cell_b) as b,
        fresh_server.client(unnamed) as anyone,
    ):
        job_id, (label_id,) = _job(admin)
        assert _claim(b, "cell-A").status_code == 403  # cell-B's token cannot pose as cell-A
        assert _claim(anyone, "cell-A").status_code == 403  # a name bound to another token
        assert _claim(a, "cell-A").status_code == 200
        result = {"worker": "cell-A", "results": [{"label_id": label_id, "success": True}]}
        for client, code in [(b, 403), (anyone, 403), (admin, 403)]:
            assert client.post(f"/api/jobs/{job_id}/complete", json=result).status_code == code
            heartbeat = client.post(f"/api/jobs/{job_id}/heartbeat", json={"worker": "cell-A"})
            assert heartbeat.status_code == code
        assert a.post(f"/api/jobs/{job_id}/complete", json=result).status_code == 200


def test_an_unnamed_token_keeps_its_leases_to_itself(fresh_server: LiveServer) -> None:
    first, second = fresh_server.token("robot"), fresh_server.token("robot")
    with (
        fresh_server.client() as admin,
        fresh_server.client(first) as one,
        fresh_server.client(second) as other,
    ):
        job_id, (label_id,) = _job(admin)
        assert _claim(one, "shared-name").status_code == 200
        body = {"worker": "shared-name", "results": [{"label_id": label_id, "success": False}]}
        assert other.post(f"/api/jobs/{job_id}/complete", json=body).status_code == 409
        assert one.post(f"/api/jobs/{job_id}/complete", json=body).status_code == 200


def test_concurrent_submits_of_one_scan_make_one_job_and_409s(fresh_server: LiveServer) -> None:
    labeller = fresh_server.token("labeller")
    clients = [fresh_server.client(labeller) for _ in range(12)]
    with fresh_server.client() as admin:
        for _ in range(3):
            scan_id = sf.new_scan(admin)
            admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 5})
            start = threading.Barrier(len(clients))

            def submit(
                client: httpx.Client, scan_id: int = scan_id, start: threading.Barrier = start
            ) -> int:
                client.get("/api/me")  # connected before the race starts
                start.wait()
                return client.post(f"/api/scans/{scan_id}/submit").status_code

            with ThreadPoolExecutor(len(clients)) as pool:
                codes = sorted(pool.map(submit, clients))
            assert codes == [201] + [409] * (len(clients) - 1)
    for client in clients:
        client.close()


def _expires_in(response: httpx.Response) -> float:
    expires = datetime.fromisoformat(response.json()["lease_expires_at"])
    return (expires - datetime.now(UTC)).total_seconds()


def test_leases_are_bounded_and_an_admin_frees_any(fresh_server: LiveServer) -> None:
    settings = fresh_server.settings
    labeller, other = fresh_server.token("labeller"), fresh_server.token("labeller")
    with (
        fresh_server.client() as admin,
        fresh_server.client(fresh_server.token("robot")) as robot,
        fresh_server.client(labeller) as lab,
        fresh_server.client(other) as lab2,
    ):
        job_id, _ = _job(admin)
        claimed = _claim(robot, "greedy", lease=3600)
        assert _expires_in(claimed) <= settings.max_job_lease_seconds + 5
        released = admin.post(f"/api/jobs/{job_id}/release")
        assert released.status_code == 200 and released.json()["status"] == "queued"
        assert (
            robot.post(f"/api/jobs/{job_id}/heartbeat", json={"worker": "greedy"}).status_code
            == 409
        )
        assert admin.post(f"/api/jobs/{job_id}/release").status_code == 409  # not leased now
        assert robot.post(f"/api/jobs/{job_id}/release").status_code == 403

        scan_id = sf.new_scan(admin)
        leased = lab.post(f"/api/scans/{scan_id}/lease", json={"lease_seconds": 86400})
        assert _expires_in(leased) <= settings.max_labeller_lease_seconds + 5
        assert lab2.post(f"/api/scans/{scan_id}/lease").status_code == 409
        assert lab2.post(f"/api/scans/{scan_id}/release").status_code == 409
        assert admin.post(f"/api/scans/{scan_id}/release").status_code == 200
        assert lab2.post(f"/api/scans/{scan_id}/lease").status_code == 200


def test_a_halted_worker_claims_nothing_until_an_admin_clears_it(fresh_server: LiveServer) -> None:
    token = fresh_server.token("robot", name="halting", worker="cell-H")
    with fresh_server.client() as admin, fresh_server.client(token) as robot:
        first, _ = _job(admin)
        _job(admin)
        assert _claim(robot, "cell-H").json()["id"] == first
        halted = robot.post(
            f"/api/jobs/{first}/fail",
            json={"worker": "cell-H", "error": "arm error 11; label 3 held", "halt": True},
        )
        assert halted.status_code == 200 and halted.json()["status"] == "failed"
        refused = _claim(robot, "cell-H")
        assert refused.status_code == 409 and "halted" in refused.json()["detail"]
        assert robot.get("/api/workers/me").json()["halted"] == "arm error 11; label 3 held"
        listed = {w["worker"]: w for w in admin.get("/api/workers").json()}
        assert listed["cell-H"]["halted"]
        assert robot.post("/api/workers/cell-H/clear").status_code == 403
        assert admin.post("/api/workers/cell-H/clear").json()["halted"] is None
        assert _claim(robot, "cell-H").status_code == 200
