"""The headline flow: a 3x4 tray labelled with the grid tool and submitted in very few actions."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pickgrid.sim.tray import TraySpec
from tests.browser.browser_support import (
    Labeller,
    match_to_truth,
    modelled_product,
    open_annotator,
    pixel_of,
    print_actions,
    seed_and_wait,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

MAX_TRAY_ACTIONS = 6  # the bound; labelling by hand takes 12 clicks
TOLERANCE_M = 0.02  # metres
SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "annotator.png"


TRAYS = {
    "cans": TraySpec(rows=3, cols=4, seed=1),
    "turned boxes": TraySpec(
        rows=3, cols=4, shape="box", width=0.08, length=0.055, yaw=0.2, jitter=0.002, seed=5
    ),
}


@pytest.mark.parametrize("name", list(TRAYS))
def test_grid_tool_labels_a_3x4_tray_and_submits_in_at_most_6_actions(live_server, browser, name):
    tray = upload_tray(live_server, TRAYS[name])
    following = upload_tray(live_server, cell="cell-B")
    page = open_annotator(browser, live_server, live_server.labeller())
    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)
    lab = Labeller(page)

    seed_and_wait(lab, tray)  # 3 clicks; suggestions appear by themselves
    lab.press("a")  # accept all
    lab.settle()
    lab.press("Enter")  # submit and take the next scan
    page.wait_for_function(f"document.body.dataset.scan === '{following.scan_id}'", timeout=20_000)
    lab.settle()

    print_actions(lab, f"3x4 tray of {name} with the grid tool")
    assert lab.actions <= MAX_TRAY_ACTIONS
    labels = server_labels(live_server, tray.scan_id)
    accepted = [label for label in labels if label["status"] == "accepted"]
    assert len(accepted) == 12, labels
    matched = match_to_truth(tray.truth, accepted)
    assert len(matched) == 12, f"products labelled: {sorted(matched)}"
    assert max(matched.values()) < TOLERANCE_M, matched
    scan = live_server.admin.get(f"/api/scans/{tray.scan_id}").json()
    assert scan["status"] != "new" and scan["job"] is not None, scan
    assert page.js_errors == []


def test_screenshot_of_the_annotator_for_the_readme(live_server, browser, tmp_path):
    """A slightly turned tray: seeds, suggestions, one accepted, one selected. Written to
    docs/annotator.png when PICKGRID_UPDATE_SCREENSHOT=1, else into the test's temp dir."""
    target = (
        SCREENSHOT
        if os.environ.get("PICKGRID_UPDATE_SCREENSHOT") == "1"
        else tmp_path / "annotator.png"
    )
    spec = TraySpec(rows=3, cols=4, seed=3, camera_height=0.5, yaw=0.12, yaw_jitter=0.05)
    tray = upload_tray(live_server, spec, product_id=modelled_product(live_server))
    page = open_annotator(browser, live_server, live_server.labeller("ana"), tray.scan_id, scale=1)
    lab = Labeller(page)
    lab.press("f")  # the ring view, on demand
    page.wait_for_function("document.querySelector('#ring img.ring').naturalWidth > 0")
    box = page.locator("#ring img.ring").bounding_box()
    page.mouse.click(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.1)
    page.keyboard.press("Enter")  # confirm the previewed side
    page.wait_for_selector("#face .face-dot:not([hidden])")  # the face chosen, shown in the panel
    seed_and_wait(lab, tray)
    lab.click_pixel(*pixel_of(tray, (1, 1)))
    lab.press("y")  # accept that one
    lab.click_pixel(*pixel_of(tray, (2, 3)))  # and select another
    lab.settle()
    assert page.evaluate("document.body.dataset.accepted") == "4"
    page.wait_for_timeout(300)  # lets the last animation frame paint before the picture
    target.parent.mkdir(exist_ok=True)
    page.screenshot(path=str(target))
    assert target.stat().st_size > 10_000
