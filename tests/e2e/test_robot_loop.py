"""End to end: the real server, the real worker process with the simulated cell, a tray labelled via HTTP.

The worker (as the demo does) creates the product, uploads its object scan as the model and a scan
of its tray. The test labels that scan like a labeller - two seed clicks in a row and one in the last
row, `grid/suggest`, one label per suggestion - submits it and waits for the job. The cell's own truth
(written by the worker process) must show every product picked, placed on the conveyor and oriented
within 30 degrees of the requested rotation. The worker then uploads a refilled tray; that one is
labelled and submitted too, and SIGTERM arrives while the robot works it: the worker finishes the pick
in hand, reports (the rest not attempted) or hands the job back, and exits cleanly.
"""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from pickgrid.sim.cell import ACCURATE

from .robot_loop import (
    ADMIN,
    label_and_run,
    label_and_submit,
    running_server,
    start_worker,
    stop,
    wait_job,
    wait_scan,
)

pytestmark = pytest.mark.slow


def test_a_labelled_tray_is_picked_placed_and_oriented_by_the_worker_process(tmp_path):
    headers = {"Authorization": f"Bearer {ADMIN}"}
    with (
        running_server(tmp_path) as (url, server),
        httpx.Client(base_url=url, headers=headers, timeout=60) as http,
    ):
        # paced at 0.25 s per metre of travel (about 0.4 s per pick), so a tray takes seconds
        worker, report = start_worker(url, tmp_path, "sim-cans", demo_scans=2, pace=0.25)
        try:
            out = label_and_run(http, worker, report, "sim-cans", server)
            second = wait_scan(http, "sim-cans", 2, worker, server)
            job_id, _ = label_and_submit(http, second, "sim-cans", tray=2)
            wait_job(http, job_id, ("running",), worker, server)  # SIGTERM a pick or so in
        finally:
            code = stop(worker, timeout=60)
        stopped_job = http.get(f"/api/jobs/{job_id}").json()
    log = (tmp_path / "worker-sim-cans.log").read_text()[-3000:]
    assert out.scan["kind"] == "pick" and out.product["has_model"], (
        "the server built the object model"
    )
    assert out.product["requested_rotation"] is not None
    assert out.suggestions == 12  # the whole 3 x 4 tray from three clicks
    assert out.job["status"] == "done", out.job
    results = out.job["results"]
    assert len(results) == 12 and all(r["success"] for r in results), results
    assert all(r["measured_yaw"] is not None for r in results), "every pick was oriented in hand"
    assert len(out.placed) == 12 and out.report["failed_seals"] == 0
    assert all(p["on_conveyor"] for p in out.placed)
    assert np.all(out.errors_deg <= np.degrees(ACCURATE)), (
        f"errors (degrees): {np.round(out.errors_deg, 1)}"
    )
    assert code == 0, log
    if stopped_job["status"] == "done":  # stopped mid-tray: what was done is reported, the rest not
        attempted = [r["attempted"] for r in stopped_job["results"]]
        assert len(attempted) == 12 and 0 < sum(attempted) < 12, attempted
        assert all(r["success"] for r in stopped_job["results"] if r["attempted"])
    else:  # stopped before its first pick: handed back to the queue for another worker
        assert stopped_job["status"] == "queued" and stopped_job["attempts"] == 1, stopped_job
