"""The robot job queue through the API, on SQLite and PostgreSQL."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

from tests.api import scanfactory as sf
from tests.conftest import LiveServer, run_server


def _submit_jobs(client: httpx.Client, count: int) -> list[int]:
    job_ids = []
    for _ in range(count):
        scan_id = sf.new_scan(client)
        client.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 10, "v": 10})
        job_ids.append(client.post(f"/api/scans/{scan_id}/submit").json()["job_id"])
    return job_ids


def _claim(client: httpx.Client, worker: str, lease: float = 30.0) -> dict | None:
    response = client.post("/api/jobs/claim", json={"worker": worker, "lease_seconds": lease})
    assert response.status_code in (200, 204), response.text
    return response.json() if response.status_code == 200 else None


def test_claim_returns_204_when_empty_and_the_contract_job_shape(fresh_server: LiveServer) -> None:
    with fresh_server.client(fresh_server.token("robot")) as robot, fresh_server.client() as admin:
        assert robot.post("/api/jobs/claim", json={"worker": "w1"}).status_code == 204
        (job_id,) = _submit_jobs(admin, 1)
        job = _claim(robot, "w1")
    assert job is not None and job["id"] == job_id
    assert set(job) >= {"id", "scan_id", "picks", "lease_expires_at"}
    assert set(job["picks"][0]) >= {"label_id", "u", "v", "yaw", "position"}


def test_claim_never_hands_one_job_to_two_workers_and_loses_none(fresh_server: LiveServer) -> None:
    with fresh_server.client() as admin:
        job_ids = _submit_jobs(admin, 12)
    token = fresh_server.token("robot")

    def drain(worker: str) -> list[int]:
        got = []
        with fresh_server.client(token) as robot:
            while (job := _claim(robot, worker)) is not None:
                got.append(job["id"])
        return got

    with ThreadPoolExecutor(6) as pool:
        claimed = [job_id for ids in pool.map(drain, [f"w{i}" for i in range(6)]) for job_id in ids]
    assert sorted(claimed) == sorted(job_ids)


def test_jobs_are_claimed_oldest_first(fresh_server: LiveServer) -> None:
    with fresh_server.client() as admin:
        job_ids = _submit_jobs(admin, 3)
    with fresh_server.client(fresh_server.token("robot")) as robot:
        assert [_claim(robot, "w")["id"] for _ in job_ids] == job_ids


def test_heartbeat_extends_only_the_holders_lease(fresh_server: LiveServer) -> None:
    with fresh_server.client() as admin:
        _submit_jobs(admin, 1)
    with fresh_server.client(fresh_server.token("robot")) as robot:
        job = _claim(robot, "holder", lease=5)
        ok = robot.post(
            f"/api/jobs/{job['id']}/heartbeat", json={"worker": "holder", "lease_seconds": 60}
        )
        assert ok.status_code == 200 and ok.json()["lease_expires_at"] > job["lease_expires_at"]
        assert (
            robot.post(f"/api/jobs/{job['id']}/heartbeat", json={"worker": "thief"}).status_code
            == 409
        )


def test_expired_lease_requeues_and_the_stale_worker_is_refused(fresh_server: LiveServer) -> None:
    with fresh_server.client() as admin:
        _submit_jobs(admin, 1)
    with fresh_server.client(fresh_server.token("robot")) as robot:
        job = _claim(robot, "crashed", lease=0.3)
        time.sleep(0.8)
        again = _claim(robot, "rescuer")
        assert again is not None and again["id"] == job["id"] and again["attempts"] == 2
        stale = robot.post(
            f"/api/jobs/{job['id']}/complete", json={"worker": "crashed", "results": []}
        )
        assert stale.status_code == 409
        assert (
            robot.post(f"/api/jobs/{job['id']}/heartbeat", json={"worker": "crashed"}).status_code
            == 409
        )
        label_id = again["picks"][0]["label_id"]
        done = robot.post(
            f"/api/jobs/{job['id']}/complete",
            json={
                "worker": "rescuer",
                "results": [{"label_id": label_id, "success": True, "measured_yaw": 0.25}],
            },
        )
        assert done.status_code == 200 and done.json()["status"] == "done"
        results = robot.get(f"/api/jobs/{job['id']}").json()["results"]
    assert results[0]["label_id"] == label_id and results[0]["success"] is True
    assert results[0]["measured_yaw"] == 0.25


def test_lease_expiring_on_every_attempt_fails_the_job(fresh_server: LiveServer) -> None:
    with fresh_server.client() as admin:
        (job_id,) = _submit_jobs(admin, 1)
    with fresh_server.client(fresh_server.token("robot")) as robot:
        for attempt in range(fresh_server.settings.job_max_attempts):
            job = _claim(robot, f"w{attempt}", lease=0.2)
            assert job is not None and job["attempts"] == attempt + 1
            time.sleep(0.5)
        deadline = time.monotonic() + 10  # the server's sweeper fails it without another claim
        while robot.get(f"/api/jobs/{job_id}").json()["status"] != "failed":
            assert time.monotonic() < deadline
            time.sleep(0.1)
        assert _claim(robot, "late") is None


def test_fail_with_retry_requeues_and_without_fails(fresh_server: LiveServer) -> None:
    with fresh_server.client() as admin:
        (job_id,) = _submit_jobs(admin, 1)
    with fresh_server.client(fresh_server.token("robot")) as robot:
        _claim(robot, "w")
        assert (
            robot.post(
                f"/api/jobs/{job_id}/fail",
                json={"worker": "w", "error": "vacuum lost", "retry": True},
            ).json()["status"]
            == "queued"
        )
        _claim(robot, "w")
        failed = robot.post(
            f"/api/jobs/{job_id}/fail",
            json={"worker": "w", "error": "arm error 23", "retry": False},
        ).json()
        assert failed["status"] == "failed" and failed["error"] == "arm error 23"
        assert (
            robot.post(f"/api/jobs/{job_id}/fail", json={"worker": "w", "error": "x"}).status_code
            == 409
        )


def test_restart_loses_no_queued_job(tmp_path: Path) -> None:
    for kind in ("sqlite", "postgresql"):
        base = tmp_path / kind
        if kind == "sqlite":
            with run_server(kind, base) as first, first.client() as admin:
                job_ids = _submit_jobs(admin, 3)
            with run_server(kind, base) as second, second.client() as admin:
                claimed = [_claim(admin, "after-restart")["id"] for _ in job_ids]
            assert claimed == job_ids
        else:
            from tests.conftest import postgres_database

            with postgres_database() as url:
                with run_server(kind, base, database_url=url) as first, first.client() as admin:
                    job_ids = _submit_jobs(admin, 3)
                with run_server(kind, base, database_url=url) as second, second.client() as admin:
                    claimed = [_claim(admin, "after-restart")["id"] for _ in job_ids]
            assert claimed == job_ids


def test_the_worker_client_reads_the_servers_answers_into_the_shared_job_models(
    fresh_server: LiveServer,
) -> None:
    from pickgrid import contract
    from pickgrid.worker.client import JobClient
    from pickgrid.worker.jobs import Job

    with fresh_server.client() as admin:
        (job_id,) = _submit_jobs(admin, 1)
    with JobClient(fresh_server.url, fresh_server.token("robot")) as client:
        job = client.claim("typed-1", 30.0)
        assert isinstance(job, Job) and job.id == job_id and job.worker == "typed-1"
        (pick,) = job.picks
        assert isinstance(pick, contract.JobTarget) and len(pick.position) == 3
        client.heartbeat(job.id, "typed-1", 30.0)
        done = client.complete(
            job.id,
            "typed-1",
            [{"label_id": pick.label_id, "success": True, "place_yaw": 0.5, "attempted": True}],
        )
        assert isinstance(done, contract.Job) and done.status == "done"
        (result,) = client.get_job(job.id).results
    assert result.label_id == pick.label_id and result.place_yaw == 0.5
    assert result.model_extra is not None and result.model_extra["attempted"] is True
