"""A working day's worth of numbers on a test server, made through the API as labellers and a robot
would make them, then moved back in time (the server stamps events as they arrive; a test cannot wait
a day), so that the numbers page has real rows to chart: two labellers, the four tool conditions,
the robot's outcomes spread over hours, failures of several kinds."""

from __future__ import annotations

import sqlite3
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

from pickgrid.sim.tray import TraySpec
from tests.browser.browser_support import upload_tray

# (labeller, grid, orient, seconds on screen, picks, their outcomes: ok / an error)
SESSIONS = [
    ("ana", True, True, 95, 12, ["ok"] * 11 + ["no seal at the pick point"]),
    ("ana", True, True, 70, 12, ["ok"] * 12),
    (
        "ana",
        False,
        True,
        310,
        12,
        ["ok"] * 9
        + ["no seal at the pick point"] * 2
        + ["arm error: 31 collision; the product was put back"],
    ),
    ("ben", True, False, 140, 12, ["ok"] * 10 + ["not attempted: worker stopped"] * 2),
    ("ben", False, False, 517, 12, ["ok"] * 8 + ["no seal at the pick point"] * 4),
]
HOURS_APART = 1.5  # hours between the sessions' robot reports, oldest first


@dataclass
class Made:
    scans: list[int]
    picks: int
    succeeded: int


def make_working_day(server, db: Path) -> Made:
    """Label, submit and report the SESSIONS; then backdate them into the last hours (in `db`)."""
    tokens = {name: server.labeller(name) for name in {s[0] for s in SESSIONS}}  # a fresh server
    scans, picks, ok = [], 0, 0
    robot = server.client(_robot_token(server))
    for k, (name, grid, orient, _seconds, n, outcomes) in enumerate(SESSIONS):
        tray = upload_tray(server, TraySpec(rows=3, cols=4, seed=20 + k), cell="numbers-cell")
        lab = server.client(tokens[name])
        leased = lab.post(f"/api/scans/{tray.scan_id}/lease", json={})
        assert leased.status_code == 200, leased.text
        tools = {"grid": grid, "orient": orient}
        lab.post(f"/api/scans/{tray.scan_id}/events", json={"type": "shown", "tools": tools})
        ids = []
        for product in tray.truth.products[:n]:
            u, v = (float(c) for c in product.pixel)
            made = lab.post(
                f"/api/scans/{tray.scan_id}/labels",
                json={"kind": "pick", "u": u, "v": v, "yaw": 0.0},
            )
            assert made.status_code == 201, made.text
            ids.append(made.json()["id"])
        lab.post(f"/api/scans/{tray.scan_id}/events", json={"type": "left", "tools": tools})
        job_id = lab.post(f"/api/scans/{tray.scan_id}/submit").json()["job_id"]
        claimed = robot.post("/api/jobs/claim", json={"worker": "numbers-robot"})
        assert claimed.status_code == 200 and claimed.json()["id"] == job_id, claimed.text
        results = [
            {"label_id": i, "success": o == "ok", **({} if o == "ok" else {"error": o})}
            for i, o in zip(ids, outcomes, strict=True)
        ]
        done = robot.post(
            f"/api/jobs/{job_id}/complete", json={"worker": "numbers-robot", "results": results}
        )
        assert done.status_code == 200, done.text
        lab.close()
        scans.append(tray.scan_id)
        picks += len(results)
        ok += sum(r["success"] for r in results)
    robot.close()
    _backdate(db, scans)
    return Made(scans, picks, ok)


def _robot_token(server) -> str:
    r = server.admin.post(
        "/api/tokens",
        json={"name": f"robot-{uuid.uuid4().hex[:4]}", "role": "robot", "worker": "numbers-robot"},
    )
    assert r.status_code == 201, r.text
    return r.json()["token"]


def _stamp(moment: datetime) -> str:
    return moment.strftime("%Y-%m-%d %H:%M:%S.%f")


def _backdate(db: Path, scans: list[int]) -> None:
    """Session k: shown at its hour, left SESSIONS[k] seconds later, the robot's report 5 min on."""
    start = datetime.now(UTC).replace(tzinfo=None) - timedelta(hours=HOURS_APART * len(scans))
    with sqlite3.connect(db) as con:
        for k, scan_id in enumerate(scans):
            shown = start + timedelta(hours=HOURS_APART * k)
            left = shown + timedelta(seconds=SESSIONS[k][3])
            for type_, at in (("scan.shown", shown), ("scan.left", left)):
                con.execute(
                    "UPDATE events SET at = ? WHERE scan_id = ? AND type = ?",
                    (_stamp(at), scan_id, type_),
                )
            report = _stamp(left + timedelta(minutes=5))
            con.execute(
                "UPDATE pick_results SET created_at = ? WHERE job_id IN (SELECT id FROM jobs WHERE scan_id = ?)",
                (report, scan_id),
            )
