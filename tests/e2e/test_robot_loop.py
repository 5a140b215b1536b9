"""End to end: the real server, the real worker process with the simulated cell, a tray labelled via HTTP.

The worker (as the demo does) creates the product, uploads its object scan as the model and a scan
of its tray. This test then labels that scan like a labeller - two seed clicks in a row and one in
the next row, `grid/suggest`, one label per suggestion - submits it, and waits for the job. The
cell's own truth (written by the worker process) must show every product picked, placed on the
conveyor and oriented within 30 degrees of the requested rotation. Finally SIGTERM stops the worker.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from pickgrid.sim.cell import ACCURATE, SimCell, cell_spec

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = ROOT / ".venv" / "bin"
ADMIN = "e2e-admin-token"
STARTUP_TIMEOUT = 60.0  # seconds for the server to answer /api/health
DEMO_TIMEOUT = 180.0  # seconds for the worker to upload product, model and scan
JOB_TIMEOUT = 300.0  # seconds for the robot to work the whole tray


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(what: str, timeout: float, probe, *procs):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in procs:
            if proc.poll() is not None:
                raise AssertionError(
                    f"{what}: process {proc.args[:3]} exited with {proc.returncode}"
                )
        value = probe()
        if value:
            return value
        time.sleep(0.5)
    raise AssertionError(f"{what}: not within {timeout:.0f} s")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def server(tmp_path):
    port = _free_port()
    env = {**os.environ, "PICKGRID_DATA_DIR": str(tmp_path / "data"), "PICKGRID_ADMIN_TOKEN": ADMIN}
    env.pop("PICKGRID_DATABASE_URL", None)
    log = open(tmp_path / "server.log", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [str(VENV_BIN / "pickgrid"), "serve", "--host", "127.0.0.1", "--port", str(port)],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"

    def healthy() -> bool:
        try:
            return httpx.get(f"{url}/api/health", timeout=2).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        _wait("server start", STARTUP_TIMEOUT, healthy, proc)
        yield url, proc
    finally:
        _stop(proc)
        log.close()


def _start_worker(url: str, tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    report = tmp_path / "cell.json"
    log = open(tmp_path / "worker.log", "w")  # noqa: SIM115 - the process owns it until it exits
    args = [
        sys.executable,
        "-m",
        "pickgrid.worker",
        "--server",
        url,
        "--token",
        ADMIN,
        "--robot",
        "sim",
        "--camera",
        "sim",
        "--name",
        "e2e-robot",
        "--demo-scans",
        "1",
        "--cell-report",
        str(report),
        "--poll-interval",
        "0.5",
    ]
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path), report


def _seeds(cell: SimCell) -> list[dict]:
    """A labeller's clicks: two products in the first row, one in the second (truth pixels, 1 px off)."""
    by_index = {p.index: p for p in cell.products}
    clicks = [by_index[(0, 0)], by_index[(0, 3)], by_index[(2, 0)]]
    return [
        {"u": float(p.pixel[0]) + 1.0, "v": float(p.pixel[1]) - 1.0, "yaw": float(p.yaw)}
        for p in clicks
    ]


def test_a_labelled_tray_is_picked_placed_and_oriented_by_the_worker_process(server, tmp_path):
    url, server_proc = server
    worker, report_path = _start_worker(url, tmp_path)
    http = httpx.Client(base_url=url, headers={"Authorization": f"Bearer {ADMIN}"}, timeout=60)
    try:
        scans = _wait(
            "demo scan", DEMO_TIMEOUT, lambda: http.get("/api/scans").json(), worker, server_proc
        )
        scan = scans[0]
        assert scan["kind"] == "pick" and scan["cell"] == "sim-cans"
        product = http.get(f"/api/products/{scan['product_id']}").json()
        assert product["has_model"], (
            "the server could not build the object model from the cell's object scan"
        )
        assert product["requested_rotation"] is not None

        truth = SimCell(cell_spec("sim-cans"))  # the same seed: the worker's first tray
        suggested = http.post(
            f"/api/scans/{scan['id']}/grid/suggest", json={"seeds": _seeds(truth)}
        )
        assert suggested.status_code == 200, suggested.text
        suggestions = suggested.json()["suggestions"]
        assert len(suggestions) == len(truth.products)
        for s in suggestions:
            made = http.post(
                f"/api/scans/{scan['id']}/labels",
                json={"kind": "pick", "u": s["u"], "v": s["v"], "yaw": s["yaw"]},
            )
            assert made.status_code == 201 and made.json()["status"] == "accepted"
        job_id = http.post(f"/api/scans/{scan['id']}/submit").json()["job_id"]

        job = _wait(
            "job done",
            JOB_TIMEOUT,
            lambda: (
                (j := http.get(f"/api/jobs/{job_id}").json())["status"] in ("done", "failed") and j
            ),
            worker,
        )
        assert job["status"] == "done", job
        results = job["results"]
        assert len(results) == len(truth.products) and all(r["success"] for r in results), results
        assert all(r["measured_yaw"] is not None for r in results), (
            "every pick was oriented from the in-hand view"
        )

        report = _wait(
            "cell report",
            30,
            lambda: (r := json.loads(report_path.read_text()))["placements"] and r,
            worker,
        )
        placed = [p for p in report["placements"] if p["tray"] == 1]
        assert len(placed) == len(truth.products) and report["failed_seals"] == 0
        assert all(p["on_conveyor"] for p in placed)
        errors = np.degrees([p["orientation_error"] for p in placed])
        assert np.all(errors <= np.degrees(ACCURATE)), (
            f"orientation errors (degrees): {np.round(errors, 1)}"
        )
    finally:
        http.close()
        if worker.poll() is None:
            worker.send_signal(signal.SIGTERM)
        try:
            code = worker.wait(timeout=60)
        except subprocess.TimeoutExpired:
            worker.kill()
            raise
    assert code == 0, (tmp_path / "worker.log").read_text()[-3000:]
