"""The annotator driven like a labeller would, in real headless Chromium against the real server.

Every assertion about labels is made on what the SERVER holds, not on what the page shows.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.browser.browser_support import (
    Labeller,
    match_to_truth,
    modelled_product,
    open_annotator,
    print_actions,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

MAX_TRAY_ACTIONS = 6  # the bound; labelling by hand takes 12 clicks
TOLERANCE_M = 0.02
SEED_CELLS = [(0, 0), (0, 1), (1, 0)]  # first two in one row, as the grid tool asks
SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "annotator.png"


def _pixel(tray, cell):
    (product,) = [p for p in tray.truth.products if tuple(p.index) == cell]
    return float(product.pixel[0]), float(product.pixel[1])


def _seed_and_wait(lab: Labeller, tray) -> None:
    for cell in SEED_CELLS:
        lab.click_pixel(*_pixel(tray, cell))
    lab.page.wait_for_function("Number(document.body.dataset.suggested) > 0", timeout=30_000)
    lab.settle()


def test_grid_tool_labels_a_3x4_tray_and_submits_in_at_most_6_actions(live_server, browser):
    tray = upload_tray(live_server)
    following = upload_tray(live_server, cell="cell-B")
    page = open_annotator(browser, live_server, live_server.labeller())
    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)
    lab = Labeller(page)

    _seed_and_wait(lab, tray)  # 3 clicks; suggestions appear by themselves
    lab.press("a")  # accept all
    lab.settle()
    lab.press("Enter")  # submit and take the next scan
    page.wait_for_function(f"document.body.dataset.scan === '{following.scan_id}'", timeout=20_000)
    lab.settle()

    print_actions(lab, "3x4 tray with the grid tool")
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


def test_one_suggestion_is_deleted_by_clicking_it_and_pressing_delete(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    _seed_and_wait(lab, tray)
    before = server_labels(live_server, tray.scan_id)
    target = [
        label
        for label in before
        if label["status"] == "suggested" and label["grid_index"] == [2, 3]
    ]
    if (
        not target
    ):  # the grid's own index order may differ: take the suggestion farthest from the seeds
        target = sorted(
            (label for label in before if label["status"] == "suggested"),
            key=lambda x: -(x["u"] + x["v"]),
        )
    victim = target[0]

    lab.click_pixel(victim["u"], victim["v"])
    lab.press("Delete")
    lab.settle()

    after = server_labels(live_server, tray.scan_id)
    assert lab.actions == 3 + 2
    assert victim["id"] not in {label["id"] for label in after}
    assert len(after) == len(before) - 1


def test_a_box_selected_group_moves_together(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    _seed_and_wait(lab, tray)
    before = {label["id"]: label for label in server_labels(live_server, tray.scan_id)}
    bottom = before_row_v(before)
    row = sorted((x for x in before.values() if abs(x["v"] - bottom) < 20), key=lambda x: x["u"])
    assert len(row) == 4, row
    pad = 25
    lab.drag_pixels(
        (row[0]["u"] - pad, row[0]["v"] - pad), (row[-1]["u"] + pad, row[-1]["v"] + pad), ("Shift",)
    )
    page.wait_for_function("window.pickgrid.selection.size === 4")
    lab.drag_pixels((row[1]["u"], row[1]["v"]), (row[1]["u"] + 30, row[1]["v"] + 12))
    lab.settle()

    after = {label["id"]: label for label in server_labels(live_server, tray.scan_id)}
    moved = {label["id"] for label in row}
    for label_id, label in after.items():
        du = label["u"] - before[label_id]["u"]
        dv = label["v"] - before[label_id]["v"]
        if label_id in moved:
            assert du == pytest.approx(30, abs=2) and dv == pytest.approx(12, abs=2), (
                label,
                before[label_id],
            )
        else:
            assert du == pytest.approx(0, abs=1e-6) and dv == pytest.approx(0, abs=1e-6)


def before_row_v(labels: dict) -> float:
    """v of the bottom row (largest v) of the labelled tray."""
    return max(label["v"] for label in labels.values())


def test_remapped_key_is_saved_and_works_after_a_reload(live_server, browser):
    tray = upload_tray(live_server)
    token = live_server.labeller()
    page = open_annotator(browser, live_server, token, tray.scan_id)
    lab = Labeller(page)
    lab.press("?")
    page.wait_for_selector("#help:not([hidden])")
    help_actions = page.eval_on_selector_all(
        "#help-table tr", "rows => rows.map(r => r.dataset.actionRow)"
    )
    buttons = set(
        page.eval_on_selector_all("#toolbar [data-action]", "bs => bs.map(b => b.dataset.action)")
    )
    assert len(help_actions) >= 40
    assert set(help_actions) - {"label.delete_alt"} <= buttons
    lab.click('[data-remap="grid.accept_all"]')
    lab.press("j")
    page.wait_for_function("window.pickgrid.keymap.keyFor('grid.accept_all') === 'j'")
    saved = live_server.client(token).get("/api/me").json()["keymap"]
    assert saved["grid.accept_all"] == "j"
    lab.press("Escape")

    page.reload()
    page.wait_for_function("document.body.dataset.scan && document.body.dataset.pending === '0'")
    _seed_and_wait(lab, tray)
    lab.press("a")  # no longer bound: nothing happens
    lab.settle()
    grid_accepted = [
        x
        for x in server_labels(live_server, tray.scan_id)
        if x["status"] == "accepted" and x["source"] == "grid"
    ]
    assert not grid_accepted
    lab.press("j")
    lab.settle()
    labels = server_labels(live_server, tray.scan_id)
    assert labels and all(label["status"] == "accepted" for label in labels)


def test_work_survives_a_reload(live_server, browser):
    tray = upload_tray(live_server)
    token = live_server.labeller()
    page = open_annotator(browser, live_server, token)
    lab = Labeller(page)
    _seed_and_wait(lab, tray)
    lab.click_pixel(*_pixel(tray, (1, 0)))  # select the third seed
    lab.press("Delete")
    lab.settle()
    before = sorted(
        (x["id"], x["status"], round(x["u"], 3)) for x in server_labels(live_server, tray.scan_id)
    )

    page.reload()
    page.wait_for_function("document.body.dataset.scan && document.body.dataset.pending === '0'")

    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)
    shown = page.evaluate(
        "window.pickgrid.store.list().map(l => [l.id, l.status, Math.round(l.u * 1000) / 1000])"
    )
    assert sorted(tuple(x) for x in shown) == before
    assert (
        page.evaluate("document.body.dataset.grid") == "4x3"
        or page.evaluate("document.body.dataset.grid") == "3x4"
    )


def test_screenshot_of_the_annotator_for_the_readme(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id, scale=1)
    lab = Labeller(page)
    _seed_and_wait(lab, tray)
    lab.click_pixel(*_pixel(tray, (2, 3)))  # select one suggestion
    page.wait_for_timeout(300)  # one animation frame for the redraw; not an assertion
    SCREENSHOT.parent.mkdir(exist_ok=True)
    page.screenshot(path=str(SCREENSHOT))
    assert SCREENSHOT.stat().st_size > 10_000


def test_undo_removes_a_new_label_on_the_server_and_redo_brings_it_back(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lab.click_pixel(*_pixel(tray, (0, 0)))
    lab.settle()
    assert len(server_labels(live_server, tray.scan_id)) == 1
    lab.press("Control+z")
    lab.settle()
    assert server_labels(live_server, tray.scan_id) == []
    lab.press("Control+y")
    lab.settle()
    (label,) = server_labels(live_server, tray.scan_id)
    assert label["u"] == pytest.approx(_pixel(tray, (0, 0))[0], abs=1.0)


def test_drag_from_a_new_label_sets_its_yaw(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    u, v = _pixel(tray, (0, 0))
    lab.drag_pixels((u, v), (u, v + 30))  # straight down the image
    lab.settle()
    (label,) = server_labels(live_server, tray.scan_id)
    assert label["yaw"] == pytest.approx(1.5708, abs=0.05)
    assert (label["u"], label["v"]) == pytest.approx((u, v), abs=1.0)


def test_server_errors_are_shown_to_the_labeller(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    Labeller(page).press("Enter")  # submit with no accepted labels: the server says 409
    alert = page.wait_for_selector(".toast.error")
    assert alert.text_content().startswith("409")
    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)  # still here


def test_canvas_is_crisp_on_hi_dpi_and_depth_overlay_toggles(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id, scale=2)
    size = page.evaluate(
        "(() => { const c = document.querySelector('#view'); const r = c.getBoundingClientRect();"
        " return [c.width, c.height, r.width, r.height]; })()"
    )
    assert size[0] == round(size[2] * 2) and size[1] == round(size[3] * 2)
    with page.expect_response(lambda r: "/depth.png?view=color" in r.url) as depth:
        Labeller(page).press("d")
    assert depth.value.status == 200
    page.wait_for_function("document.querySelector('#view').dataset.depth === 'on'")


def test_shown_left_and_tools_events_reach_the_server(live_server, browser):
    first = upload_tray(live_server)
    upload_tray(live_server, cell="cell-B")
    page_events: list[tuple[str, int]] = []

    def on_response(response):
        if response.url.endswith("/events") and response.request.method == "POST":
            page_events.append((response.request.post_data_json["type"], response.status))

    token = live_server.labeller()
    page = open_annotator(browser, live_server, token)
    page.on("response", on_response)
    lab = Labeller(page)
    lab.press("G")  # grid mode off: a "tools" event
    lab.click_pixel(*_pixel(first, (0, 0)))
    lab.settle()
    lab.press("Enter")  # submit and go on: "left", then "shown" for the next scan
    page.wait_for_function(
        f"document.body.dataset.scan && document.body.dataset.scan !== '{first.scan_id}'"
    )
    lab.settle()
    assert [t for t, _ in page_events] == ["tools", "left", "shown"]
    assert all(status == 201 for _, status in page_events)


def test_ring_view_opens_for_the_scan_product(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lab.press("f")
    page.wait_for_selector("#ring:not([hidden])")
    caption = page.text_content("#ring .ring-caption")
    assert "cylinder" in caption  # the product's name
    lab.press("Escape")
    page.wait_for_selector("#ring", state="hidden")


def _suggested(labels):
    return [x for x in labels if x["status"] == "suggested"]


def _mean(labels, key):
    return sum(x[key] for x in labels) / len(labels)


def _axis(labels, k):
    """Mean image angle (radians) and pixel length between index-neighbours along grid axis k."""
    by_index = {tuple(x["grid_index"]): x for x in labels if x["grid_index"]}
    steps = []
    for (i, j), x in by_index.items():
        y = by_index.get((i + 1, j) if k == 0 else (i, j + 1))
        if y:
            steps.append((y["u"] - x["u"], y["v"] - x["v"]))
    du = sum(s[0] for s in steps) / len(steps)
    dv = sum(s[1] for s in steps) / len(steps)
    return math.atan2(dv, du), math.hypot(du, dv)


def _run_every_grid_control(live_server, page, scan_id, act) -> None:
    """Drive each grid control through `act(action_id)` and check its effect on the server's labels."""
    labels = lambda: server_labels(live_server, scan_id)  # noqa: E731
    selected = lambda: page.evaluate("[...window.pickgrid.selection]")  # noqa: E731

    def step(action, check):
        before = labels()
        act(action)
        page.wait_for_function("document.body.dataset.pending === '0'")
        after = labels()
        assert check(before, after), (
            f"{action} had no effect: {_suggested(before)[:2]} -> {_suggested(after)[:2]}"
        )

    s = _suggested
    step("grid.suggest", lambda b, a: len(s(a)) >= 9)
    step("grid.up", lambda b, a: _mean(s(a), "v") < _mean(s(b), "v") - 3)
    step("grid.down", lambda b, a: _mean(s(a), "v") > _mean(s(b), "v") + 3)
    step("grid.left", lambda b, a: _mean(s(a), "u") < _mean(s(b), "u") - 3)
    step("grid.right", lambda b, a: _mean(s(a), "u") > _mean(s(b), "u") + 3)
    step("grid.rotate_cw", lambda b, a: _axis(s(a), 0)[0] > _axis(s(b), 0)[0] + 0.02)
    step("grid.rotate_ccw", lambda b, a: _axis(s(a), 0)[0] < _axis(s(b), 0)[0] - 0.02)
    step(
        "grid.yaw_cw",
        lambda b, a: _mean(s(a), "yaw") == pytest.approx(_mean(s(b), "yaw") + math.radians(15)),
    )
    step(
        "grid.yaw_ccw",
        lambda b, a: _mean(s(a), "yaw") == pytest.approx(_mean(s(b), "yaw") - math.radians(15)),
    )
    step("grid.grow_1", lambda b, a: _axis(s(a), 0)[1] > _axis(s(b), 0)[1] + 1)
    step("grid.shrink_1", lambda b, a: _axis(s(a), 0)[1] < _axis(s(b), 0)[1] - 1)
    step("grid.grow_2", lambda b, a: _axis(s(a), 1)[1] > _axis(s(b), 1)[1] + 1)
    step("grid.shrink_2", lambda b, a: _axis(s(a), 1)[1] < _axis(s(b), 1)[1] - 1)
    step("grid.add_col", lambda b, a: len(s(a)) > len(s(b)))
    step("grid.remove_col", lambda b, a: len(s(a)) < len(s(b)))
    step("grid.add_row", lambda b, a: len(s(a)) > len(s(b)))
    step("grid.remove_row", lambda b, a: len(s(a)) < len(s(b)))
    act("grid.next")
    first = selected()
    act("grid.next")
    assert selected() != first and len(selected()) == 1
    act("grid.prev")
    assert selected() == first
    step("grid.accept", lambda b, a: {x["id"]: x["status"] for x in a}[first[0]] == "accepted")
    act("grid.next")
    (victim,) = selected()
    step("grid.reject", lambda b, a: {x["id"]: x["status"] for x in a}[victim] == "rejected")
    step(
        "grid.save_template", lambda b, a: live_server.admin.get("/api/grids?latest=1").json() != []
    )
    step("grid.clear", lambda b, a: s(b) and not s(a))
    step("grid.load_template", lambda b, a: len(s(a)) >= 8)
    step("grid.reject_all", lambda b, a: s(b) and not s(a))
    step("edit.undo", lambda b, a: len(s(a)) >= 8)
    step(
        "grid.accept_all",
        lambda b, a: s(b) and not s(a) and all(x["status"] != "suggested" for x in a),
    )
    step("grid.mode", lambda b, a: page.evaluate("window.pickgrid.grid.enabled") is False)


def test_every_grid_control_works_by_key(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    _seed_and_wait(lab, tray)
    keymap = page.evaluate("window.pickgrid.keymap.toJSON()")
    playwright_key = {"Ctrl+z": "Control+z"}
    _run_every_grid_control(
        live_server,
        page,
        tray.scan_id,
        lambda action: lab.press(playwright_key.get(keymap[action], keymap[action])),
    )


def test_every_grid_control_works_by_button(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    _seed_and_wait(lab, tray)
    _run_every_grid_control(
        live_server,
        page,
        tray.scan_id,
        lambda action: lab.click(f'#toolbar [data-action="{action}"]'),
    )


def test_a_lasso_selects_an_irregular_group_and_delete_removes_it_together(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    _seed_and_wait(lab, tray)
    before = server_labels(live_server, tray.scan_id)
    # an L around cells (2, 2), (2, 3) and (1, 3): the top-right corner of the tray, not (1, 2)
    c = {cell: _pixel(tray, cell) for cell in [(2, 2), (2, 3), (1, 3), (1, 2)]}
    pitch = abs(c[(2, 3)][0] - c[(2, 2)][0])
    h = pitch / 2
    (u22, v22), (u23, _), (_, v13) = c[(2, 2)], c[(2, 3)], c[(1, 3)]
    outline = [
        (u22 - h, v22 - h),
        (u23 + h, v22 - h),
        (u23 + h, v13 + h),
        (u23 - h, v13 + h),
        (u23 - h, v22 + h),
        (u22 - h, v22 + h),
    ]
    lab.lasso_pixels(outline)
    page.wait_for_function("window.pickgrid.selection.size === 3")
    lab.press("Backspace")
    lab.settle()
    after = server_labels(live_server, tray.scan_id)
    assert len(after) == len(before) - 3
    gone = [x for x in before if x["id"] not in {y["id"] for y in after}]
    assert sorted(match_to_truth(tray.truth, gone)) == [(1, 3), (2, 2), (2, 3)]


def test_face_is_chosen_by_a_click_on_the_ring_view(live_server, browser):
    product_id = modelled_product(live_server)
    tray = upload_tray(live_server, product_id=product_id)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lab.press("f")
    page.wait_for_function("document.querySelector('#ring img.ring').naturalWidth > 0")
    box = page.locator("#ring img.ring").bounding_box()
    lab.page.mouse.click(
        box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.1
    )  # top of the ring
    lab._count("click ring")
    page.wait_for_function(
        "document.querySelector('#ring .ring-rotation').textContent.startsWith('chosen')"
    )
    product = live_server.admin.get(f"/api/products/{product_id}").json()
    assert product["requested_rotation"] is not None


def test_robot_outcome_per_label_is_shown_when_the_job_completes(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller())
    lab = Labeller(page)
    lab.press("G")  # grid off: three plain manual labels
    for cell in SEED_CELLS:
        lab.click_pixel(*_pixel(tray, cell))
    lab.settle()
    lab.press("Enter")
    page.wait_for_function("document.body.dataset.scan === ''")  # the queue is empty now
    job = live_server.admin.post(
        "/api/jobs/claim", json={"worker": "test-arm", "lease_seconds": 30}
    ).json()
    picks = job["picks"]
    assert len(picks) == 3
    results = [{"label_id": p["label_id"], "success": i != 1} for i, p in enumerate(picks)]
    r = live_server.admin.post(
        f"/api/jobs/{job['id']}/complete", json={"worker": "test-arm", "results": results}
    )
    assert r.status_code == 200, r.text
    entry = page.wait_for_selector("#recent button:has-text('2/3 ok')")
    lab.click("#recent button:has-text('2/3 ok')")
    assert entry is not None
    page.wait_for_function(f"document.body.dataset.scan === '{tray.scan_id}'")
    outcomes = page.evaluate("[...window.pickgrid.canvas.outcomes.values()].map(r => r.success)")
    assert sorted(outcomes) == [False, True, True]


def test_labels_made_by_someone_else_appear_without_a_reload(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    u, v = _pixel(tray, (1, 1))
    r = live_server.admin.post(
        f"/api/scans/{tray.scan_id}/labels", json={"kind": "pick", "u": u, "v": v, "yaw": 0.5}
    )
    assert r.status_code == 201, r.text
    page.wait_for_function(f"window.pickgrid.store.list().some(l => l.id === {r.json()['id']})")


def test_a_new_scan_shows_up_by_itself_when_the_queue_was_empty(live_server, browser):
    context = browser.new_context(viewport={"width": 1200, "height": 800})
    page = context.new_page()
    page.goto(f"{live_server.url}/?token={live_server.labeller()}")
    page.wait_for_selector(".toast:has-text('no scan waiting')")
    page.wait_for_function("document.querySelector('#conn').dataset.state === 'live'")
    tray = upload_tray(live_server)
    page.wait_for_function(f"document.body.dataset.scan === '{tray.scan_id}'")
