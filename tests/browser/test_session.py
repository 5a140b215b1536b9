"""The labeller's session: key map, reloads, errors, display, events, ring view, robot results, live updates."""

from __future__ import annotations

import time

import pytest

from tests.browser.browser_support import (
    SEED_CELLS,
    SHOWN_AND_SETTLED,
    Labeller,
    open_annotator,
    pixel_of,
    seed_and_wait,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser


def test_remapped_key_is_saved_and_works_after_a_reload(live_server, browser):
    tray = upload_tray(live_server)
    token = live_server.labeller()
    page = open_annotator(browser, live_server, token, tray.scan_id)
    lab = Labeller(page)
    lab.press("?")
    page.wait_for_selector("#help:not([hidden])")
    help_actions = page.eval_on_selector_all(
        "#help-table tr[data-action-row]", "rows => rows.map(r => r.dataset.actionRow)"
    )
    buttons = set(
        page.eval_on_selector_all(
            "#toolbar [data-action], #scanbar [data-action]", "bs => bs.map(b => b.dataset.action)"
        )
    )
    assert len(help_actions) >= 40
    assert set(help_actions) - {"label.delete_alt", "edit.redo_alt"} <= buttons
    lab.click('[data-remap="grid.accept_all"]')
    lab.press("j")
    page.wait_for_function("window.pickgridTest.keymap()['grid.accept_all'] === 'j'")
    saved = live_server.client(token).get("/api/me").json()["keymap"]
    assert saved["grid.accept_all"] == "j"
    lab.press("Escape")

    page.reload()
    page.wait_for_function(SHOWN_AND_SETTLED)
    seed_and_wait(lab, tray)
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
    seed_and_wait(lab, tray)
    lab.click_pixel(*pixel_of(tray, (1, 0)))  # select the third seed
    lab.press("Delete")
    lab.settle()
    before = sorted(
        (x["id"], x["status"], round(x["u"], 3)) for x in server_labels(live_server, tray.scan_id)
    )

    page.reload()
    page.wait_for_function(SHOWN_AND_SETTLED)

    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)
    shown = page.evaluate(
        "window.pickgridTest.labels().map(l => [l.id, l.status, Math.round(l.u * 1000) / 1000])"
    )
    assert sorted(tuple(x) for x in shown) == before
    assert (
        page.evaluate("document.body.dataset.grid") == "4x3"
        or page.evaluate("document.body.dataset.grid") == "3x4"
    )


def test_server_errors_are_shown_to_the_labeller(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    Labeller(page).press("Enter")  # submit with no accepted labels: the server says 409
    alert = page.wait_for_selector(".toast.error")
    text = alert.text_content()  # in words (issue 12), not a raw status code
    assert (
        text
        == f"could not submit the scan: scan {tray.scan_id} has no accepted pick labels to submit"
    )
    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)  # still here


def test_canvas_is_crisp_on_hi_dpi_and_depth_overlay_toggles(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id, scale=2)
    size = page.evaluate(
        "(() => { const c = document.querySelector('#view'); const r = c.getBoundingClientRect();"
        " return [c.width, c.height, r.width, r.height]; })()"
    )
    assert size[0] == round(size[2] * 2) and size[1] == round(size[3] * 2)
    fitted = page.evaluate("window.pickgridTest.viewScale()")
    zoomed_to = "(s) => Math.abs(window.pickgridTest.viewScale() - s) < 1e-9"
    Labeller(page).press("+")
    page.wait_for_function(zoomed_to, arg=fitted * 1.25)
    Labeller(page).press("0")
    page.wait_for_function(zoomed_to, arg=fitted)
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
    lab.click_pixel(*pixel_of(first, (0, 0)))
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


def test_robot_outcome_per_label_is_shown_when_the_job_completes(fresh_server, browser):
    live_server = fresh_server  # the job claimed below must be this test's: no other submissions
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller())
    lab = Labeller(page)
    lab.press("G")  # grid off: three plain manual labels
    for cell in SEED_CELLS:
        lab.click_pixel(*pixel_of(tray, cell))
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
    outcomes = page.evaluate("window.pickgridTest.outcomes().map(r => r.success)")
    assert sorted(outcomes) == [False, True, True]


def test_labels_made_by_someone_else_appear_without_a_reload(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    u, v = pixel_of(tray, (1, 1))
    r = live_server.admin.post(
        f"/api/scans/{tray.scan_id}/labels", json={"kind": "pick", "u": u, "v": v, "yaw": 0.5}
    )
    assert r.status_code == 201, r.text
    page.wait_for_function(f"window.pickgridTest.labels().some(l => l.id === {r.json()['id']})")


def test_a_new_scan_shows_up_by_itself_when_the_queue_was_empty(live_server, browser):
    context = browser.new_context(viewport={"width": 1200, "height": 800})
    page = context.new_page()
    page.goto(f"{live_server.url}/?token={live_server.labeller()}")
    page.wait_for_selector(".toast:has-text('no scan waiting')")
    page.wait_for_function("document.querySelector('#conn').dataset.state === 'live'")
    tray = upload_tray(live_server)
    page.wait_for_function(f"document.body.dataset.scan === '{tray.scan_id}'")


def test_a_label_made_while_offline_reaches_the_server_when_the_connection_returns(
    live_server, browser
):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    page.context.set_offline(True)
    lab.click_pixel(*pixel_of(tray, (1, 1)))
    page.wait_for_selector("#offline:not([hidden])")
    assert server_labels(live_server, tray.scan_id) == []
    page.context.set_offline(False)
    lab.settle()
    (label,) = server_labels(live_server, tray.scan_id)
    assert (label["u"], label["v"]) == pytest.approx(pixel_of(tray, (1, 1)), abs=1.0)
    page.wait_for_selector("#offline", state="hidden")


def test_signing_in_with_the_form_keeps_the_token_and_opens_the_queue(live_server, browser):
    tray = upload_tray(live_server)
    context = browser.new_context(viewport={"width": 1200, "height": 800})
    page = context.new_page()
    page.goto(f"{live_server.url}/")
    page.fill("#signin-token", "not-a-token")
    page.click("#signin button[type=submit]")
    page.wait_for_selector("#signin-message:has-text('not accepted')")
    page.fill("#signin-token", live_server.labeller())
    page.click("#signin button[type=submit]")
    page.wait_for_function(f"document.body.dataset.scan === '{tray.scan_id}'")
    assert "token=" not in page.url


def test_keys_do_not_edit_the_hidden_scan_while_the_help_is_open(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    lab.press("?")
    page.wait_for_selector("#help:not([hidden])")
    lab.press("a")
    lab.settle()
    assert any(x["status"] == "suggested" for x in server_labels(live_server, tray.scan_id))
    lab.press("?")
    page.wait_for_selector("#help", state="hidden")


def test_the_grid_carries_on_in_another_browser(live_server, browser):
    tray = upload_tray(live_server)
    token = live_server.labeller()
    page = open_annotator(browser, live_server, token, tray.scan_id)
    seed_and_wait(Labeller(page), tray)
    deadline = time.monotonic() + 10  # the grid object reaches the server shortly after the edit
    while not live_server.admin.get(f"/api/scans/{tray.scan_id}").json()["grid_state"]:
        assert time.monotonic() < deadline
        time.sleep(0.1)
    page.context.close()

    other = open_annotator(
        browser, live_server, token, tray.scan_id
    )  # fresh context: no local copy
    assert other.evaluate("document.body.dataset.grid") in ("4x3", "3x4")
    before = _mean_suggested_v(live_server, tray.scan_id)
    lab = Labeller(other)
    lab.press("ArrowDown")  # edit the grid right away, no "generate" first
    lab.settle()
    assert _mean_suggested_v(live_server, tray.scan_id) > before + 1.0  # pixels


def _mean_suggested_v(server, scan_id: int) -> float:
    suggested = [s["v"] for s in server_labels(server, scan_id) if s["status"] == "suggested"]
    assert suggested
    return sum(suggested) / len(suggested)
