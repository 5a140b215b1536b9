"""Reopening the last submitted scan from the page (issue 12, "must not happen" 1): the button
"Reopen last" (or its key, remappable) brings the scan back with its labels while no
robot took it; corrected and submitted again it makes one job, never two. Once the robot took
it, the page says so in words. Recent submissions are the labeller's own, survive a reload, and a
job whose picks failed shows as failed with the robot's reason on every label."""

from __future__ import annotations

import os
import re
import uuid
from pathlib import Path

import pytest

from tests.browser.browser_support import Labeller, open_annotator, server_labels, upload_tray

pytestmark = pytest.mark.browser

SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "reopen.png"
REOPEN = "button[data-action='scan.reopen']"


def _shown(page, scan_id: int) -> None:
    page.wait_for_function(
        f"window.pickgridTest.scanId() === {scan_id} && window.pickgridTest.settled()",
        timeout=20_000,
    )


def _label_two(lab: Labeller, tray) -> None:
    """Two manual labels (too few for the grid: no suggestions, so Enter submits at once)."""
    for product in tray.truth.products[:2]:
        lab.click_pixel(*map(float, product.pixel))
    lab.settle()


def _jobs_of(server, scan_id: int) -> list[dict]:
    scan = server.admin.get(f"/api/scans/{scan_id}").json()
    return [scan["job"]] if scan["job"] else []


def _robot(server):
    r = server.admin.post(
        "/api/tokens", json={"name": f"robot-{uuid.uuid4().hex[:6]}", "role": "robot"}
    )
    assert r.status_code == 201, r.text
    return server.client(r.json()["token"])


def test_reopen_the_last_submitted_scan_correct_it_and_submit_once(live_server, browser, tmp_path):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    page = open_annotator(browser, live_server, live_server.labeller("rae"))
    lab = Labeller(page)
    _label_two(lab, first)
    lab.press("Enter")
    _shown(page, second.scan_id)
    assert len(_jobs_of(live_server, first.scan_id)) == 1
    assert page.locator(".toast", has_text="submitted elsewhere").count() == 0  # it was this page

    page.wait_for_selector(f"#recent button[data-open-scan='{first.scan_id}']")
    target = (
        SCREENSHOT
        if os.environ.get("PICKGRID_UPDATE_SCREENSHOT") == "1"
        else tmp_path / "reopen.png"
    )
    page.screenshot(path=str(target))
    lab.click(REOPEN)
    _shown(page, first.scan_id)
    assert len(page.evaluate("window.pickgridTest.labels()")) == 2
    assert _jobs_of(live_server, first.scan_id) == []  # out of the robot's queue
    assert (
        page.text_content(f"#recent button[data-open-scan='{first.scan_id}']").split(" · ")[2]
        == "reopened"
    )

    lab.press("G")  # grid mode off: the correction is one more label, no suggestions
    lab.click_pixel(*map(float, first.truth.products[2].pixel))
    lab.settle()
    lab.press("Enter")
    _shown(page, second.scan_id)  # back to the scan that was being labelled (still leased)
    (job,) = _jobs_of(live_server, first.scan_id)
    assert job["status"] == "queued"
    robot = _robot(live_server)
    claimed = robot.post("/api/jobs/claim", json={"worker": "cell-A"}).json()
    assert claimed["scan_id"] == first.scan_id and len(claimed["picks"]) == 3
    assert robot.post("/api/jobs/claim", json={"worker": "cell-A"}).status_code == 204  # one job
    robot.close()

    lab.press("B")  # the key: refused now, in words, and the page stays where it is
    toast = page.wait_for_selector(".toast.error >> text=the robot already took this scan at")
    assert re.search(r"at \d{1,2}:\d{2}", toast.text_content())
    assert page.evaluate("window.pickgridTest.scanId()") == second.scan_id
    assert [e for e in page.js_errors if "Failed to load resource" not in e] == []


def test_recent_submissions_are_mine_survive_a_reload_and_show_failures(live_server, browser):
    mine = upload_tray(live_server)
    theirs = upload_tray(live_server, cell="cell-B")
    token = live_server.labeller("sol")
    other = live_server.client(live_server.labeller("tim"))
    for tray in (mine, theirs):
        client = live_server.client(token) if tray is mine else other
        for p in tray.truth.products[:2]:
            body = {"kind": "pick", "u": float(p.pixel[0]), "v": float(p.pixel[1])}
            assert client.post(f"/api/scans/{tray.scan_id}/labels", json=body).status_code == 201
        assert client.post(f"/api/scans/{tray.scan_id}/submit").status_code == 201
    robot = _robot(live_server)
    job = None
    while (r := robot.post("/api/jobs/claim", json={"worker": "cell-F"})).status_code == 200:
        if r.json()["scan_id"] == mine.scan_id:
            job = r.json()
    assert job is not None
    results = [
        {"label_id": p["label_id"], "success": False, "error": "suction lost"} for p in job["picks"]
    ]
    r = robot.post(f"/api/jobs/{job['id']}/complete", json={"worker": "cell-F", "results": results})
    assert r.status_code == 200, r.text
    robot.close()

    page = open_annotator(browser, live_server, token, mine.scan_id)
    entries = page.eval_on_selector_all("#recent button", "bs => bs.map((b) => b.textContent)")
    assert len(entries) == 1  # only sol's submission, not tim's
    assert entries[0].startswith(f"scan {mine.scan_id} · ")
    assert entries[0].endswith("· failed 0/2 ok: suction lost")
    assert "failed, 0/2 picks ok: suction lost" in page.text_content("#outcome")
    outcomes = page.evaluate("window.pickgridTest.outcomes()")
    assert [o["success"] for o in outcomes] == [False, False]
    page.reload()
    page.wait_for_selector(f"#recent button[data-open-scan='{mine.scan_id}']")
    assert server_labels(live_server, theirs.scan_id)  # untouched
