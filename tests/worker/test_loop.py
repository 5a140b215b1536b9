"""The job loop against the in-memory server: outcomes, orientation, heartbeats, leases, stops, arm errors."""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import httpx
import numpy as np
import pytest

from fakes.job_server import FakeJobServer
from pickgrid.sim.cell import CellSpec, SimCell
from pickgrid.worker.arm.sim import SimArm
from pickgrid.worker.camera.sim import SimTrayCamera
from pickgrid.worker.client import JobClient
from pickgrid.worker.main import run_worker

from .conftest import SMALL_TRAY, make_worker, true_picks

ROTATION = 0.8  # radians, the requested rotation in the orientation tests


def product(server, requested=ROTATION, has_model=True):
    p = {
        "id": 7,
        "name": "soup can",
        "width": 0.066,
        "length": 0.066,
        "height": 0.11,
        "requested_rotation": requested,
        "has_model": has_model,
        "model_status": "ready" if has_model else "none",
    }
    server.products[7] = p
    return p


def test_worker_picks_every_product_and_reports_each_label(cell):
    server = FakeJobServer()
    picks = true_picks(cell)
    job = server.add_job(picks)
    assert make_worker(cell, server).run() == 1
    results = server.results[job]
    assert [r["label_id"] for r in results] == [p["label_id"] for p in picks]
    assert all(r["success"] and r["error"] is None for r in results)
    assert len(cell.products) == 0 and all(p.on_conveyor for p in cell.placements)


def test_picks_further_off_centre_than_the_tolerance_fail_and_leave_the_product(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell, offset=(0.03, 0.0)))
    make_worker(cell, server).run()
    assert all(
        not r["success"] and r["error"] == "no seal at the pick point" for r in server.results[job]
    )
    assert len(cell.products) == 4 and cell.held is None


def test_orientation_from_the_server_lands_products_at_the_requested_rotation():
    cell = SimCell(replace(CellSpec(), tray=SMALL_TRAY, model_views=2, requested_rotation=ROTATION))
    server = FakeJobServer(oracle=cell.held_object_yaw)  # orient answers the true psi
    job = server.add_job(true_picks(cell), product=product(server))
    make_worker(cell, server).run()
    judged = cell.report()["placements"]
    assert len(judged) == 4 and all(p["orientation_error"] < 1e-6 for p in judged)
    for result, call in zip(server.results[job], server.orient_calls, strict=True):
        assert result["measured_yaw"] is not None and result["orient_confidence"] >= 0.5
        assert call["files"] == ["depth", "rgb"] and np.asarray(
            call["meta"]["T_world_gripper"]
        ).shape == (4, 4)


def test_an_unconfident_orientation_places_at_the_default_yaw_without_a_measurement():
    cell = SimCell(replace(CellSpec(), tray=SMALL_TRAY, model_views=2))
    server = FakeJobServer(oracle=lambda: None)
    job = server.add_job(true_picks(cell)[:1], product=product(server))
    make_worker(cell, server).run()
    (result,) = server.results[job]
    assert result["success"] and result["measured_yaw"] is None
    assert (
        result["place_yaw"] == cell.place_pose()[1]
        and "no confident orientation" in result["orient_error"]
    )


def test_products_without_a_model_are_not_shown_to_the_inhand_camera(cell):
    server = FakeJobServer(oracle=cell.held_object_yaw)
    server.add_job(true_picks(cell)[:2], product=product(server, has_model=False))
    make_worker(cell, server).run()
    assert server.orient_calls == []


def test_place_labels_from_the_scan_are_used_in_turn(cell):
    server = FakeJobServer()
    belt, _ = cell.place_pose()
    places = [
        {
            "label_id": 90 + k,
            "u": 10.0,
            "v": 20.0 * k,
            "position": (belt + [0.0, 0.1 * k - 0.05, 0.0]).tolist(),
            "yaw": 0.3 * k,
        }
        for k in range(2)
    ]
    job = server.add_job(true_picks(cell), places=places)
    make_worker(cell, server).run()
    place_yaws = [r["place_yaw"] for r in server.results[job]]
    assert place_yaws == [0.0, 0.3, 0.0, 0.3]
    ys = [p.position[1] for p in cell.placements]
    assert math.isclose(ys[0], ys[2], abs_tol=0.025) and not math.isclose(
        ys[0], ys[1], abs_tol=0.05
    )


def test_the_worker_heartbeats_while_it_works(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell))
    arm = SimArm(cell, seconds_per_metre=0.15)  # about half a second per pick
    make_worker(cell, server, arm=arm, heartbeat_interval=0.05).run()
    assert server.heartbeats.get(job, 0) >= 2 and server.status[job] == "done"


def test_a_lost_lease_stops_the_job_after_the_current_pick_without_reporting(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell))
    arm = SimArm(cell, seconds_per_metre=0.15)
    worker = make_worker(cell, server, arm=arm, heartbeat_interval=0.05)
    threading.Timer(0.3, server.expire_lease, args=(job,)).start()
    worker.run()
    assert job not in server.results and cell.held is None
    assert 1 <= len(cell.placements) < 4  # it finished the pick in hand, then stopped


def test_a_stop_finishes_the_current_pick_and_reports_the_rest_as_not_attempted(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell))
    worker = make_worker(cell, server)
    original = worker.runner.run

    def run_then_stop(*args):
        result = original(*args)
        worker.stop_event.set()  # as SIGTERM would, during the first pick
        return result

    worker.runner.run = run_then_stop
    refills = []
    worker.on_job_done = lambda job, results: refills.append(job)
    worker.run()
    results = server.results[job]
    assert refills == []  # a stopping worker does not start the demo's next tray
    assert [r["attempted"] for r in results] == [True, False, False, False]
    assert results[0]["success"] and results[1]["error"] == "not attempted: worker stopped"
    assert cell.held is None and len(cell.placements) == 1


def test_a_stop_before_the_first_pick_hands_the_job_back(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell))
    worker = make_worker(cell, server)
    worker.stop_event.set()
    assert worker.run_once() is True
    assert server.failures[job]["retry"] is True and server.status[job] == "queued"


def test_an_arm_error_is_recorded_per_label_and_a_recoverable_one_is_cleared(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell))
    arm = SimArm(cell)
    arm.fail_next_move(31)  # a collision on the first approach
    worker = make_worker(cell, server, arm=arm)
    worker.run()
    results = server.results[job]
    assert results[0]["arm_error"] == 31 and results[0]["error"].startswith("arm error")
    assert all(not r["attempted"] for r in results[1:])
    assert arm.status().ok and not worker.arm_blocked


def test_an_unrecoverable_arm_error_blocks_claims_until_an_operator_clears_it(cell):
    server = FakeJobServer()
    first = server.add_job(true_picks(cell)[:1])
    second = server.add_job(true_picks(cell)[1:2])
    arm = SimArm(cell)
    arm.fail_next_move(11)  # a servo error: software must not clear it
    worker = make_worker(cell, server, arm=arm)
    worker.run()
    assert worker.arm_blocked and not arm.status().ok
    assert worker.run_once() is False and server.status[second] == "queued"
    arm.clear_error()  # the operator at the pendant
    assert worker.run_once() is True
    assert server.results[second][0]["success"] and server.results[first][0]["arm_error"] == 11


def test_claim_failures_are_survived_and_retried(cell):
    server = FakeJobServer()
    server.fail_claims = 2
    job = server.add_job(true_picks(cell)[:1])
    worker = make_worker(cell, server, once=False, poll_interval=0.01)
    done = threading.Timer(5.0, worker.stop_event.set)
    done.start()
    original = worker.process

    def process_and_stop(job_dict):
        out = original(job_dict)
        worker.stop_event.set()
        return out

    worker.process = process_and_stop
    worker.run()
    done.cancel()
    assert server.results[job][0]["success"]


def test_run_worker_as_the_demo_feeds_the_queue_with_product_model_and_scans(tmp_path):
    cell = SimCell(replace(CellSpec(), tray=SMALL_TRAY, model_views=2))
    server = FakeJobServer()
    report = tmp_path / "cell.json"
    jobs = run_worker(
        "http://server",
        server.token,
        "sim",
        "sim",
        cell=cell,
        transport=server.transport,
        once=True,
        demo_scans=2,
        cell_report=str(report),
    )
    assert jobs == 0  # the queue was empty
    (made,) = server.products.values()
    assert made["name"] == "soup can" and made["has_model"] and made["requested_rotation"] == 0.0
    assert len(server.models[made["id"]]["meta"]["views"]) == 2
    (scan,) = server.scans
    assert (
        scan["meta"]["kind"] == "pick"
        and scan["meta"]["product_id"] == made["id"]
        and scan["meta"]["cell"] == "sim-cans"
    )
    assert scan["files"] == ["depth", "rgb"]
    assert report.exists()


def test_run_worker_refuses_unknown_robots_and_cameras():
    with pytest.raises(ValueError, match="robot"):
        run_worker("http://server", "t", "ur5", "sim")
    with pytest.raises(ValueError, match="camera"):
        run_worker("http://server", "t", "sim", "kinect")


def test_a_malformed_pick_is_reported_invalid_without_moving_and_the_rest_go_on(cell):
    server = FakeJobServer()
    picks = true_picks(cell)[:2]
    picks[0] = {**picks[0], "position": [0.4, None, 0.1]}
    job = server.add_job(picks)
    arm = SimArm(cell)
    make_worker(cell, server, arm=arm).run()
    first, second = server.results[job]
    assert not first["attempted"] and "pick position" in first["error"]
    assert second["success"]
    assert not any(np.allclose(m[:2, 3], [0.4, 0.0]) for m in arm.moves)


def test_an_unexpected_error_stops_the_job_and_reports_it_instead_of_killing_the_worker(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell)[:2])
    worker = make_worker(cell, server)

    def broken(*args):
        raise ZeroDivisionError("a bug")

    worker.runner.run = broken
    assert worker.run() == 1
    first, second = server.results[job]
    assert "worker error" in first["error"] and not second["attempted"]
    assert "worker error" in second["error"]


def test_an_arm_that_starts_stopped_claims_nothing_until_it_is_cleared(cell):
    server = FakeJobServer()
    job = server.add_job(true_picks(cell)[:1])
    arm = SimArm(cell)
    arm.stop()  # stopped without an error code, as after an emergency stop
    worker = make_worker(cell, server, arm=arm)
    worker.run()
    assert worker.arm_blocked and server.status[job] == "queued"
    assert ("POST", "/api/jobs/claim") not in server.requests


def test_a_half_turn_symmetric_answer_is_used_because_both_halves_show_the_same_print():
    cell = SimCell(
        replace(
            CellSpec(),
            tray=SMALL_TRAY,
            model_views=2,
            print_kind="half_turn",
            requested_rotation=ROTATION,
        )
    )

    def wrong_half():  # the server cannot tell the halves apart and says so
        return {
            "object_yaw": cell.held_object_yaw() + math.pi,
            "confidence": 0.4,
            "symmetric": True,
        }

    server = FakeJobServer(oracle=wrong_half)
    job = server.add_job(true_picks(cell)[:2], product=product(server))
    make_worker(cell, server).run()
    assert all(r["orient_symmetric"] and r["measured_yaw"] is not None for r in server.results[job])
    assert all(p["orientation_error"] < 1e-6 for p in cell.report()["placements"])


def test_a_camera_failure_skips_the_scan_upload_without_stopping_the_worker(cell):
    from pickgrid.worker.errors import CameraError
    from pickgrid.worker.scans import ScanUploader

    class Unplugged:
        def capture(self, timeout: float = 5.0):
            raise CameraError("USB device gone")

        def close(self) -> None:
            pass

    server = FakeJobServer()
    client = JobClient("http://server", server.token, transport=server.transport)
    assert ScanUploader(client, Unplugged(), "line-3").upload() is None
    uploader = ScanUploader(client, SimTrayCamera(cell), "line-3", product_id=7)
    assert uploader.upload() == 1000 and server.scans[0]["meta"]["product_id"] == 7


def test_a_report_refused_by_an_unavailable_server_is_retried(cell):
    server = FakeJobServer()
    server.fail_completes = 1
    job = server.add_job(true_picks(cell)[:1])
    assert make_worker(cell, server).run() == 1
    assert server.results[job][0]["success"]
    assert server.requests.count(("POST", f"/api/jobs/{job}/complete")) == 2


def test_the_client_maps_server_answers_to_the_error_hierarchy():
    from pickgrid.worker.errors import LeaseLost, ServerError

    def answer(request):
        if request.url.path.endswith("/heartbeat"):
            return httpx.Response(409, json={"detail": "lease held by robot-2"})
        if request.url.path.endswith("/claim"):
            raise httpx.ConnectError("connection refused")
        return httpx.Response(422, json={"detail": "results: field required"})

    client = JobClient("http://server", "t", transport=httpx.MockTransport(answer))
    with pytest.raises(LeaseLost, match="robot-2"):
        client.heartbeat(1, "sim-1", 30.0)
    with pytest.raises(ServerError) as unreachable:
        client.claim("sim-1", 30.0)
    assert unreachable.value.status is None and "ConnectError" in str(unreachable.value)
    with pytest.raises(ServerError) as refused:
        client.complete(1, "sim-1", [])
    assert refused.value.status == 422 and "field required" in str(refused.value)


def test_a_claimed_job_is_read_into_the_contract_models_and_a_bad_pick_kept_apart(cell):
    from pickgrid import contract
    from pickgrid.worker.jobs import InvalidTarget, Job

    server = FakeJobServer()
    picks = true_picks(cell)[:2]
    picks[1] = {**picks[1], "position": [0.4, 0.1]}
    job_id = server.add_job(picks)
    client = JobClient("http://server", server.token, transport=server.transport)
    job = client.claim("sim-1", 30.0)
    assert isinstance(job, Job) and job.id == job_id and job.status == "running"
    good, bad = job.picks
    assert isinstance(good, contract.JobTarget) and good.label_id == picks[0]["label_id"]
    assert isinstance(bad, InvalidTarget) and bad.label_id == picks[1]["label_id"]
    assert "pick position" in bad.error


def test_an_answer_off_the_contract_is_a_server_error():
    from pickgrid.worker.errors import ServerError

    def answer(request):
        return httpx.Response(200, json={"id": 1, "picks": "none"})

    client = JobClient("http://server", "t", transport=httpx.MockTransport(answer))
    with pytest.raises(ServerError, match="not a Job"):
        client.claim("sim-1", 30.0)
