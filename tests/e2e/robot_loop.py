"""The robot loop run for real: server and worker processes, a tray labelled over HTTP, the cell's truth.

Used by `test_robot_loop.py`, and runnable to measure the loop on each simulated cell::

    .venv/bin/python tests/e2e/robot_loop.py sim-cans sim-boxes sim-cans-plain sim-cans-halfturn

prints, per cell, the picks that succeeded, the orientations within 30 degrees, the median and
worst orientation error and the wall time per pick (server, worker and the test share the machine).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from pickgrid.sim.cell import ACCURATE, SimCell, cell_spec

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = ROOT / ".venv" / "bin"
ADMIN = "e2e-admin-token"
STARTUP_TIMEOUT = 60.0  # seconds for the server to answer /api/health
DEMO_TIMEOUT = 240.0  # seconds for the worker to upload product, object model and tray scan
JOB_TIMEOUT = 400.0  # seconds for the robot to work a whole tray


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(what: str, timeout: float, probe: Callable[[], Any], *procs: subprocess.Popen) -> Any:
    """Poll `probe` until it returns something truthy; fail early if one of `procs` exits."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in procs:
            if proc.poll() is not None:
                raise AssertionError(f"{what}: {proc.args[:3]} exited with {proc.returncode}")
        value = probe()
        if value:
            return value
        time.sleep(0.5)
    raise AssertionError(f"{what}: not within {timeout:.0f} s")


def stop(proc: subprocess.Popen, timeout: float = 30.0) -> int:
    """SIGTERM, then SIGKILL after `timeout` seconds; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


@contextlib.contextmanager
def running_server(workdir: Path) -> Iterator[tuple[str, subprocess.Popen]]:
    """`pickgrid serve` on a free port with its own data dir and admin token."""
    port = free_port()
    env = {**os.environ, "PICKGRID_DATA_DIR": str(workdir / "data"), "PICKGRID_ADMIN_TOKEN": ADMIN}
    env.pop("PICKGRID_DATABASE_URL", None)
    with open(workdir / "server.log", "w") as log:
        args = [str(VENV_BIN / "pickgrid"), "serve", "--host", "127.0.0.1", "--port", str(port)]
        proc = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT)
        url = f"http://127.0.0.1:{port}"
        try:
            wait_for("server start", STARTUP_TIMEOUT, lambda: _healthy(url), proc)
            yield url, proc
        finally:
            stop(proc)


def _healthy(url: str) -> bool:
    try:
        return httpx.get(f"{url}/api/health", timeout=2).status_code == 200
    except httpx.HTTPError:
        return False


def start_worker(
    url: str, workdir: Path, cell: str, demo_scans: int = 1, pace: float = 0.0
) -> tuple[subprocess.Popen, Path]:
    """The worker process (`python -m pickgrid.worker`) as the simulated cell, `demo_scans` scans.

    pace : seconds per metre of simulated arm travel (0 = instant moves).
    """
    report = workdir / f"{cell}.json"
    log = open(workdir / f"worker-{cell}.log", "w")  # noqa: SIM115 - the child keeps it open
    args = [
        sys.executable, "-m", "pickgrid.worker", "--server", url, "--token", ADMIN,
        "--robot", "sim", "--camera", "sim", "--cell", cell, "--name", f"e2e-{cell}",
        "--demo-scans", str(demo_scans), "--sim-seconds-per-metre", str(pace), "--cell-report", str(report), "--poll-interval", "0.5",
    ]  # fmt: skip
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, cwd=workdir)
    log.close()
    return proc, report


def seeds(cell: SimCell) -> list[dict[str, float]]:
    """A labeller's clicks: two products in the first row, one in the last (truth pixels, 1 px off)."""
    by_index = {p.index: p for p in cell.products}
    rows, cols = cell.spec.tray.rows, cell.spec.tray.cols
    clicks = [by_index[(0, 0)], by_index[(0, cols - 1)], by_index[(rows - 1, 0)]]
    return [
        {"u": float(p.pixel[0]) + 1.0, "v": float(p.pixel[1]) - 1.0, "yaw": float(p.yaw)}
        for p in clicks
    ]


@dataclass
class LoopOutcome:
    scan: dict[str, Any]
    product: dict[str, Any]
    suggestions: int
    job: dict[str, Any]
    report: dict[str, Any]
    seconds: float  # from submit to the job being done

    @property
    def placed(self) -> list[dict[str, Any]]:
        return [p for p in self.report["placements"] if p["tray"] == 1]

    @property
    def errors_deg(self) -> np.ndarray:
        return np.degrees([p["orientation_error"] for p in self.placed])


def wait_scan(
    http: httpx.Client, cell_name: str, tray: int, *procs: subprocess.Popen
) -> dict[str, Any]:
    """The worker's `tray`-th scan (1 = the first) of `cell_name`, once it has been uploaded."""

    def nth() -> Any:
        scans = sorted(
            (s for s in http.get("/api/scans").json() if s["cell"] == cell_name),
            key=lambda s: s["id"],
        )
        return scans[tray - 1] if len(scans) >= tray else None

    return wait_for(f"demo scan {tray}", DEMO_TIMEOUT, nth, *procs)


def label_and_submit(
    http: httpx.Client, scan: dict[str, Any], cell_name: str, tray: int = 1
) -> tuple[Any, int]:
    """Label the scan from grid suggestions of three seed clicks, accept all, submit: (job id, labels)."""
    truth = SimCell(cell_spec(cell_name))  # the same seeds as the worker's cell
    for _ in range(tray - 1):
        truth.refill()
    suggested = http.post(f"/api/scans/{scan['id']}/grid/suggest", json={"seeds": seeds(truth)})
    suggested.raise_for_status()
    suggestions = suggested.json()["suggestions"]
    for s in suggestions:
        made = http.post(
            f"/api/scans/{scan['id']}/labels",
            json={"kind": "pick", "u": s["u"], "v": s["v"], "yaw": s["yaw"]},
        )
        made.raise_for_status()
    return http.post(f"/api/scans/{scan['id']}/submit").json()["job_id"], len(suggestions)


def wait_job(
    http: httpx.Client, job_id: Any, statuses: tuple[str, ...], *procs: subprocess.Popen
) -> dict[str, Any]:
    def reached() -> Any:
        job = http.get(f"/api/jobs/{job_id}").json()
        return job if job["status"] in statuses else None

    return wait_for(f"job {job_id} {'/'.join(statuses)}", JOB_TIMEOUT, reached, *procs)


def label_and_run(
    http: httpx.Client,
    worker: subprocess.Popen,
    report_path: Path,
    cell_name: str,
    *procs: subprocess.Popen,
) -> LoopOutcome:
    """Wait for the worker's first scan, label it, submit, wait for the job and the cell's report."""
    scan = wait_scan(http, cell_name, 1, worker, *procs)
    product = http.get(f"/api/products/{scan['product_id']}").json()
    started = time.monotonic()
    job_id, suggestions = label_and_submit(http, scan, cell_name)
    job = wait_job(http, job_id, ("done", "failed"), worker, *procs)
    seconds = time.monotonic() - started
    picked = sum(bool(r["success"]) for r in job["results"])

    def reported() -> Any:
        data = json.loads(report_path.read_text())
        return data if len([p for p in data["placements"] if p["tray"] == 1]) >= picked else None

    report = wait_for("cell report", 30, reported, worker)
    return LoopOutcome(scan, product, suggestions, job, report, seconds)


def measure(cells: list[str], workdir: Path) -> list[str]:
    rows = [
        "| cell | picks ok | oriented | within 30 deg | median error | worst error | s per pick |",
        "|---|---|---|---|---|---|---|",
    ]
    with (
        running_server(workdir) as (url, server),
        httpx.Client(
            base_url=url, headers={"Authorization": f"Bearer {ADMIN}"}, timeout=120
        ) as http,
    ):
        for name in cells:
            worker, report = start_worker(url, workdir, name)
            try:
                out = label_and_run(http, worker, report, name, server)
            finally:
                stop(worker)
            results = out.job["results"]
            ok = sum(bool(r["success"]) for r in results)
            oriented = sum(r.get("measured_yaw") is not None for r in results)
            errors = out.errors_deg
            within = int(np.sum(errors <= np.degrees(ACCURATE)))
            rows.append(
                f"| {name} | {ok}/{len(results)} | {oriented}/{len(results)} | {within}/{len(errors)} | "
                f"{np.median(errors):.1f} | {np.max(errors):.1f} | {out.seconds / max(len(results), 1):.1f} |"
            )
            print(rows[-1], flush=True)
    return rows


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        table = measure(sys.argv[1:] or ["sim-cans"], Path(tmp))
    print("\n".join(table))
