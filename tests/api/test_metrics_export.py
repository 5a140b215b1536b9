"""Annotations per minute from the event log and outcomes; Prometheus metrics; the training export."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.api import scanfactory as sf
from tests.conftest import LiveServer


def _labelled_and_picked(server: LiveServer, labeller_token: str) -> int:
    """A labeller shows a scan with the grid on, labels 3 picks, submits; the robot reports outcomes."""
    with server.client() as admin:
        scan_id = sf.new_scan(admin, cell="apm-cell")
    with server.client(labeller_token) as lab:
        lab.post(
            f"/api/scans/{scan_id}/events",
            json={"type": "shown", "tools": {"grid": True, "orient": True}},
        )
        ids = [
            lab.post(
                f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 10 + 10 * i, "v": 20}
            ).json()["id"]
            for i in range(3)
        ]
        time.sleep(0.3)
        lab.post(f"/api/scans/{scan_id}/events", json={"type": "left"})
        job_id = lab.post(f"/api/scans/{scan_id}/submit").json()["job_id"]
    with server.client(server.token("robot")) as robot:
        while (
            job := robot.post("/api/jobs/claim", json={"worker": "apm-robot"})
        ).status_code == 200:
            claimed = job.json()
            results = []
            if claimed["id"] == job_id:
                results = [
                    {"label_id": ids[0], "success": True, "orientation_error": math.radians(5)},
                    {"label_id": ids[1], "success": True, "orientation_error": math.radians(90)},
                    {"label_id": ids[2], "success": False, "error": "no seal"},
                ]
            robot.post(
                f"/api/jobs/{claimed['id']}/complete",
                json={"worker": "apm-robot", "results": results},
            )
    return scan_id


def test_apm_counts_successful_accurate_and_inaccurate_per_minute_on_screen(
    server: LiveServer,
) -> None:
    token = server.token("labeller", name=f"apm-{server.database}")
    _labelled_and_picked(server, token)
    with server.client(token) as lab:
        response = lab.get("/api/metrics/apm")
        assert response.status_code == 200, response.text
        rows = [r for r in response.json()["rows"] if r["labeller"] == f"apm-{server.database}"]
    assert len(rows) == 1
    row = rows[0]
    assert (row["grid"], row["orient"]) == (True, True)
    assert (row["annotations"], row["successful"], row["accurate"], row["inaccurate"]) == (
        3,
        2,
        1,
        1,
    )
    assert 0.3 / 60 <= row["minutes"] < 0.5
    assert row["successful_apm"] == pytest.approx(2 / (row["seconds"] / 60), rel=1e-2)


def test_apm_per_day_has_a_period(server: LiveServer, admin) -> None:
    rows = admin.get("/api/metrics/apm", params={"bucket": "day"}).json()["rows"]
    assert all(len(r["period"]) == 10 for r in rows)
    assert admin.get("/api/metrics/apm", params={"bucket": "week"}).status_code == 422


def test_prometheus_metrics_show_queue_depth(admin) -> None:
    text = admin.get("/metrics").text
    assert "pickgrid_queue_depth" in text and "pickgrid_job_latency_seconds" in text


def test_apm_page_is_served(server: LiveServer) -> None:
    with server.client(token=None) as anonymous:
        assert "annotations per minute" in anonymous.get("/apm").text.lower()


def test_export_writes_coco_and_jsonl_with_images(server: LiveServer, tmp_path: Path) -> None:
    token = server.token("labeller")
    scan_id = _labelled_and_picked(server, token)
    from pickgrid.store.export import export_dataset

    summary = export_dataset(
        server.settings, tmp_path / "coco", fmt="coco", cell="apm-cell", progress=False
    )
    coco = json.loads((tmp_path / "coco" / "annotations.json").read_text())
    assert summary["images"] == len(coco["images"]) >= 1
    image = next(i for i in coco["images"] if i["id"] == scan_id)
    assert (tmp_path / "coco" / image["file_name"]).is_file()
    assert (tmp_path / "coco" / image["depth_file_name"]).is_file()
    anns = [a for a in coco["annotations"] if a["image_id"] == scan_id]
    assert len(anns) == 3 and all(a["keypoints"][2] == 2 and a["category_id"] == 1 for a in anns)
    assert sorted(a["outcome"]["success"] for a in anns) == [False, True, True]
    export_dataset(server.settings, tmp_path / "jsonl", fmt="jsonl", cell="nowhere", progress=False)
    assert (tmp_path / "jsonl" / "labels.jsonl").read_text() == ""


def test_export_command_line_shows_progress(server: LiveServer, tmp_path: Path) -> None:
    env = {
        "PICKGRID_DATABASE_URL": server.settings.resolved_database_url,
        "PICKGRID_DATA_DIR": str(server.settings.data_dir),
        "PATH": "/usr/bin:/bin",
    }
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pickgrid.cli",
            "export",
            "--out",
            str(tmp_path / "x"),
            "--format",
            "jsonl",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "exporting scans" in result.stderr and "exported" in result.stdout
