"""Clear state (issue 12): at 1280x720 nothing needed is below the fold, the region list beside the
canvas, toggles that show whether they are on, the grid drawn, zoom and grid mode carried over, the
help overlay (every group, search, remap messages in words), redo on Ctrl+Shift+Z, and the ring view
opened on demand, asked before it changes a face for everyone, and undone with Ctrl+Z."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from pickgrid.sim.tray import TraySpec
from tests.browser.browser_support import (
    SHOWN_AND_SETTLED,
    Labeller,
    modelled_product,
    open_annotator,
    print_actions,
    seed_and_wait,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

SMALL = {"width": 1280, "height": 720}
GROUPS = ["Grid", "Labels", "View", "Orientation", "Scan", "Mouse"]
RING_LOADED = "document.querySelector('#ring img.ring').naturalWidth > 0"
DOCS = Path(__file__).resolve().parents[2] / "docs"
LIGHT = TraySpec(rows=3, cols=4, seed=3, camera_height=0.5, yaw=0.1)  # light metal lids
DARK = TraySpec(
    rows=3, cols=4, seed=3, camera_height=0.5, yaw=0.1, texture="plain", colour=(25, 25, 30)
)


def _in_view(page, selector: str) -> bool:
    box = page.locator(selector).first.bounding_box()
    if box is None:
        return False
    vp = page.viewport_size
    return (
        box["x"] >= 0
        and box["y"] >= 0
        and box["x"] + box["width"] <= vp["width"]
        and box["y"] + box["height"] <= vp["height"]
    )


def _rotation(server, product_id: int) -> float | None:
    return server.admin.get(f"/api/products/{product_id}").json()["requested_rotation"]


def _screenshot(page, name: str, tmp_path: Path) -> Path:
    """docs/<name> when PICKGRID_UPDATE_SCREENSHOT=1, else the test's temp dir."""
    target = DOCS / name if os.environ.get("PICKGRID_UPDATE_SCREENSHOT") == "1" else tmp_path / name
    page.wait_for_timeout(300)  # the last animation frame paints
    page.screenshot(path=str(target))
    assert target.stat().st_size > 10_000
    return target


def _toast(page, text: str) -> None:
    page.wait_for_function(
        "t => [...document.querySelectorAll('#toasts .toast')].some(e => e.textContent.includes(t))",
        arg=text,
    )


def _review_some(lab: Labeller) -> None:
    """Accept one suggestion, reject another, select a third (a tray half reviewed)."""
    sugs = [
        x for x in lab.page.evaluate("window.pickgridTest.labels()") if x["status"] == "suggested"
    ]
    lab.click_pixel(sugs[0]["u"], sugs[0]["v"])
    lab.press("y")
    lab.click_pixel(sugs[1]["u"], sugs[1]["v"])
    lab.press("x")
    lab.click_pixel(sugs[2]["u"], sugs[2]["v"])
    lab.settle()


@pytest.mark.parametrize("name,spec", [("light", LIGHT), ("dark", DARK)])
def test_at_1280x720_submit_the_region_list_and_every_help_group_are_in_view(
    live_server, browser, tmp_path, name, spec
):
    tray = upload_tray(live_server, spec)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    page.set_viewport_size(SMALL)
    lab = Labeller(page)
    toolbar_y = page.locator("#toolbar").bounding_box()["y"]
    seed_and_wait(lab, tray)
    _review_some(lab)
    # the suggestions stand on products the scan sees: no "only 2 distinct columns" doubt shown
    assert page.locator("#grid-warnings li").count() == 0
    assert page.locator("#toolbar").bounding_box()["y"] == toolbar_y  # nothing pushed it
    for selector in ['[data-action="scan.submit"]', "#regions", "#regions li[data-label-id]"]:
        assert _in_view(page, selector), selector
    assert page.evaluate("window.pickgridTest.gridCells()") == 12  # the grid is drawn, cell by cell
    _screenshot(page, f"annotator-{name}.png", tmp_path)

    lab.press("?")
    page.wait_for_selector("#help:not([hidden])")
    groups = page.eval_on_selector_all(".help-group", "s => s.map(g => g.dataset.group)")
    assert groups == GROUPS
    for group in GROUPS:
        assert _in_view(page, f'.help-group[data-group="{group}"]'), group
    assert "shift-drag" in page.text_content('.help-group[data-group="Mouse"]')
    assert page.js_errors == []


def test_region_list_selects_on_click_points_on_hover_filters_and_keeps_up(
    live_server, browser, tmp_path
):
    tray = upload_tray(live_server, LIGHT)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    page.set_viewport_size(SMALL)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    labels = page.evaluate("window.pickgridTest.labels()")
    rows = page.eval_on_selector_all(
        "#regions li[data-label-id]", "r => r.map(x => x.dataset.labelId)"
    )
    assert rows == [str(x["id"]) for x in labels]  # one row per label, in the store's order
    suggested = [x for x in labels if x["status"] == "suggested"]
    row = page.locator(f'#regions li[data-label-id="{suggested[0]["id"]}"]')
    assert "suggested" in row.inner_text() and "pick" in row.inner_text()

    row.click()
    lab.settle()  # the list is drawn on the next animation frame
    assert page.evaluate("window.pickgridTest.selection()") == [suggested[0]["id"]]
    assert row.get_attribute("aria-selected") == "true"
    page.locator(f'#regions li[data-label-id="{suggested[1]["id"]}"]').click(modifiers=["Shift"])
    assert sorted(page.evaluate("window.pickgridTest.selection()")) == sorted(
        x["id"] for x in suggested[:2]
    )
    page.locator(f'#regions li[data-label-id="{suggested[2]["id"]}"]').hover()
    assert page.evaluate("window.pickgridTest.highlight()") == suggested[2]["id"]
    page.mouse.move(5, 5)
    assert page.evaluate("window.pickgridTest.highlight()") is None

    lab.press("y")  # accept the two selected: the rows follow
    lab.settle()
    assert "accepted" in row.inner_text()
    page.click('#regions [data-filter="accepted"]')
    lab.settle()
    assert page.get_attribute('#regions [data-filter="accepted"]', "aria-pressed") == "true"
    visible = page.eval_on_selector_all(
        "#regions li[data-label-id]", "r => r.filter(x => !x.hidden).map(x => x.dataset.status)"
    )
    assert visible == ["accepted"] * 5  # the 3 seeds and the 2 just accepted

    body = {"kind": "place", "u": 30, "v": 30, "yaw": 0, "status": "rejected"}  # someone else, live
    r = live_server.admin.post(f"/api/scans/{tray.scan_id}/labels", json=body)
    assert r.status_code == 201, r.text
    added = page.wait_for_selector(
        f'#regions li[data-label-id="{r.json()["id"]}"]', state="attached"
    )
    assert "place" in added.text_content() and added.is_hidden()  # filtered out: rejected
    page.click('#regions [data-filter="all"]')
    page.locator(f'#regions li[data-label-id="{suggested[3]["id"]}"]').hover()
    _screenshot(page, "regions.png", tmp_path)
    assert page.js_errors == []


def test_toggles_show_whether_they_are_on_and_col_plus_draws_one_more_column(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    toggles = {
        "grid.mode": "true",
        "label.kind": "false",
        "view.depth": "false",
        "orient.mode": "true",
    }
    for action, pressed in toggles.items():
        assert page.get_attribute(f'#toolbar [data-action="{action}"]', "aria-pressed") == pressed
    for key in ["G", "P", "d", "A"]:
        lab.press(key)
    lab.settle()
    page.wait_for_function("document.querySelector('#view').dataset.depth === 'on'")
    for action, pressed in toggles.items():
        flipped = "false" if pressed == "true" else "true"
        button = f'#toolbar [data-action="{action}"]'
        page.wait_for_function(
            "([s, v]) => document.querySelector(s).getAttribute('aria-pressed') === v",
            arg=[button, flipped],
        )
    assert "off" in page.text_content('#toolbar [data-action="grid.mode"] .toggle-state')
    assert page.text_content('#toolbar [data-action="label.kind"] .toggle-state') == "place"
    for key in ["G", "P"]:
        lab.press(key)

    seed_and_wait(lab, tray)
    cells = page.evaluate("window.pickgridTest.gridCells()")
    counts = page.evaluate("window.pickgridTest.grid().grid.counts")
    assert cells == counts[0] * counts[1]
    lab.press("c")  # Col +
    lab.settle()
    page.wait_for_function(f"window.pickgridTest.gridCells() === {(counts[0] + 1) * counts[1]}")
    assert page.js_errors == []


def test_zoom_and_grid_mode_carry_over_to_the_next_scan(live_server, browser):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    page = open_annotator(browser, live_server, live_server.labeller())
    lab = Labeller(page)
    assert page.evaluate("document.body.dataset.scan") == str(first.scan_id)
    seed_and_wait(lab, first)
    lab.press("a")
    lab.settle()
    whole = page.evaluate("window.pickgridTest.viewScale()")
    lab.press("0")  # fit: to the tray, not to the whole image
    lab.settle()
    tray_scale = page.evaluate("window.pickgridTest.viewScale()")
    assert tray_scale > whole * 1.2
    lab.press("+")
    lab.press("G")  # grid mode off
    lab.settle()
    zoomed = page.evaluate("window.pickgridTest.viewScale()")
    lab.press("Enter")
    page.wait_for_function(f"document.body.dataset.scan === '{second.scan_id}'", timeout=20_000)
    lab.settle()
    assert page.evaluate("window.pickgridTest.viewScale()") == pytest.approx(zoomed)
    assert page.evaluate("window.pickgridTest.grid().enabled") is False
    assert page.get_attribute('#toolbar [data-action="grid.mode"]', "aria-pressed") == "false"
    assert page.js_errors == []


def test_help_search_remap_messages_in_words_reset_feedback_and_redo_on_ctrl_shift_z(
    live_server, browser
):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lab.press("?")
    page.fill("#help-search", "zoom")
    shown = page.wait_for_function(
        """() => {
          const rows = [...document.querySelectorAll('#help-table tr[data-action-row]')];
          const shown = rows.filter(x => !x.hidden).map(x => x.dataset.actionRow);
          return shown.length < rows.length && shown;
        }"""
    ).json_value()
    assert shown == ["view.zoom_in", "view.zoom_out"]
    assert page.locator('.help-group[data-group="Grid"]').is_hidden()
    page.fill("#help-search", "")
    page.wait_for_selector('.help-group[data-group="Grid"]')
    assert "zero" in page.text_content('tr[data-action-row="view.fit"]')  # 0, not O
    assert "capital O" in page.text_content('tr[data-action-row="grid.yaw_ccw"]')

    page.click('[data-remap="grid.accept_all"]')
    page.keyboard.press("j")
    _toast(page, "Accept all is now j")
    page.click('[data-remap="grid.accept_all"]')
    page.keyboard.press("g")  # held by Suggest: the two swap
    _toast(page, "Accept all is now g; Suggest moved to j")
    page.click("#keymap-reset")
    _toast(page, "key map reset to the defaults (2 keys changed back)")
    page.wait_for_function("window.pickgridTest.keymap()['grid.accept_all'] === 'a'")
    lab.press("?")
    page.wait_for_selector("#help", state="hidden")  # the click below must reach the canvas

    lab.click_pixel(300, 300)
    lab.settle()
    assert len(server_labels(live_server, tray.scan_id)) == 1
    lab.press("Control+z")
    lab.settle()
    assert server_labels(live_server, tray.scan_id) == []
    lab.press("Control+Shift+Z")
    lab.settle()
    assert len(server_labels(live_server, tray.scan_id)) == 1
    assert page.js_errors == []


def test_ring_view_opens_on_demand_previews_asks_and_is_undone(live_server, browser, tmp_path):
    product_id = modelled_product(live_server)
    tray = upload_tray(live_server, product_id=product_id)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    page.set_viewport_size(SMALL)
    lab = Labeller(page)
    page.wait_for_timeout(500)
    assert page.locator("#ring").is_hidden()  # the first screen is the tray
    assert "choose the face" in page.text_content("#face .face-text")

    page.click("#face")  # the panel's face button (or f) opens it
    page.wait_for_function(RING_LOADED)
    assert "place direction is where the arrow of a place label points" in page.text_content(
        "#ring .ring-explain"
    )
    box = page.locator("#ring img.ring").bounding_box()
    page.mouse.click(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.1)
    page.wait_for_selector("#ring canvas.face-side:not([hidden])")  # the side clicked, previewed
    assert _rotation(live_server, product_id) is None  # not yet: it asks first
    assert _in_view(page, "#ring [data-ring=confirm]")
    _screenshot(page, "ring.png", tmp_path)
    page.keyboard.press("Enter")
    page.wait_for_selector("#ring", state="hidden")
    first = _rotation(live_server, product_id)
    assert first is not None

    lab.press("f")  # change it: the question says it is for everyone
    page.wait_for_function(RING_LOADED)
    page.mouse.click(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.9)
    page.wait_for_selector("#ring .ring-confirm:not([hidden])")
    assert "for everyone" in page.text_content("#ring .ring-question")
    page.keyboard.press("Escape")  # back: nothing changes, the view stays open
    assert page.locator("#ring .ring-confirm").is_hidden() and page.locator("#ring").is_visible()
    page.mouse.click(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.9)
    page.click("#ring [data-ring=confirm]")
    page.wait_for_selector("#ring", state="hidden")
    second = _rotation(live_server, product_id)
    assert abs(math.remainder(second - first, math.tau)) > math.radians(90)

    lab.press("Control+z")  # undo: the first face comes back, for everyone
    lab.settle()
    assert _rotation(live_server, product_id) == pytest.approx(first)
    lab.press("Control+z")  # and before it: no face at all
    lab.settle()
    assert _rotation(live_server, product_id) is None
    page.wait_for_function(
        "document.querySelector('#face .face-text').textContent.includes('choose')"
    )
    lab.press("Control+Shift+Z")
    lab.settle()
    assert _rotation(live_server, product_id) == pytest.approx(first)
    page.reload()
    page.wait_for_function(SHOWN_AND_SETTLED)
    page.wait_for_timeout(300)
    assert page.locator("#ring").is_hidden()
    assert page.js_errors == []


def test_hand_labelling_12_products_takes_13_actions_once_grid_mode_is_off(live_server, browser):
    """Grid mode carries over: a labeller who labels by hand switches it off once, and each tray
    after that is 12 clicks and Enter."""
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    third = upload_tray(live_server, cell="cell-C")
    page = open_annotator(browser, live_server, live_server.labeller())
    lab = Labeller(page)
    lab.press("G")  # once, on the first tray
    for tray, following in [(first, second), (second, third)]:
        assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)
        before = lab.actions
        for product in tray.truth.products:
            lab.click_pixel(float(product.pixel[0]), float(product.pixel[1]))
        lab.settle()
        lab.press("Enter")
        page.wait_for_function(f"document.body.dataset.scan === '{following.scan_id}'")
        lab.settle()
        accepted = [
            x for x in server_labels(live_server, tray.scan_id) if x["status"] == "accepted"
        ]
        assert len(accepted) == 12
        assert lab.actions - before == 13  # 12 clicks and Enter
    print_actions(lab, "two 3x4 trays by hand, grid mode off once")
    assert lab.actions == 1 + 13 + 13
    assert page.js_errors == []


def test_region_list_shows_the_robots_outcome_per_label_with_its_reason(fresh_server, browser):
    server = fresh_server  # the job claimed below must be this test's
    tray = upload_tray(server)
    page = open_annotator(browser, server, server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lab.press("G")  # grid off: three plain labels
    for product in tray.truth.products[:3]:
        lab.click_pixel(float(product.pixel[0]), float(product.pixel[1]))
    lab.settle()
    lab.press("Enter")
    page.wait_for_function("document.body.dataset.scan === ''")
    job = server.admin.post("/api/jobs/claim", json={"worker": "arm", "lease_seconds": 30}).json()
    results = [
        {"label_id": p["label_id"], "success": i != 1, "error": None if i != 1 else "lost suction"}
        for i, p in enumerate(job["picks"])
    ]
    body = {"worker": "arm", "results": results}
    assert server.admin.post(f"/api/jobs/{job['id']}/complete", json=body).status_code == 200
    page.click(f'#recent button[data-open-scan="{tray.scan_id}"]')
    page.wait_for_function(f"document.body.dataset.scan === '{tray.scan_id}'")
    failed = page.locator('#regions li[data-outcome="failed"]')
    failed.wait_for()
    assert failed.count() == 1 and "✗ lost suction" in failed.inner_text()
    assert page.locator('#regions li[data-outcome="ok"]').count() == 2
    assert page.js_errors == []
