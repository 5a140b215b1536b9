"""Suggestions on arrival in the annotator (issue 10): a repeat tray is shown with its suggestions
before any click and takes two actions (`a`, Enter); low-confidence suggestions wait for a second
`a`; suggestions computed after the scan was opened arrive live; outside models' predictions (both
formats) show with their source; a tray of another product gets none and says why. Trays are
rendered (`pickgrid.sim.tray`) and uploaded through the API; the earlier trays' labels are posted
as a labeller's accepted picks would be."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import pytest

from pickgrid.sim.tray import TraySpec
from tests.browser.browser_support import (
    SEED_CELLS,
    SHOWN_AND_SETTLED,
    Labeller,
    UploadedTray,
    match_to_truth,
    open_annotator,
    pixel_of,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

TOLERANCE = 0.02  # metres: a suggestion within this of a product's top-face centre is on it
HIGH = 0.6  # pickgrid.repeat.HIGH_CONFIDENCE
DOCS = Path(__file__).resolve().parents[2] / "docs"
SCREENSHOT = DOCS / "arrival.png"
LOW_SCREENSHOT = DOCS / "arrival-low.png"
SOAP = TraySpec(
    shape="box", width=0.058, length=0.135, height=0.03, rows=3, cols=4,
    colour=(60, 140, 200), seed=21,
)  # fmt: skip
CANS = TraySpec(rows=3, cols=4, seed=22)
SUGGESTIONS = "window.pickgridTest.suggestions()"
ARRIVAL = "window.pickgridTest.arrival()"


@pytest.fixture
def annotator(browser):
    """open_annotator for this test; its pages are closed afterwards (an open page without a scan
    would take the next test's scan from the queue)."""
    pages = []

    def open_page(server, token, scan_id=None):
        pages.append(open_annotator(browser, server, token, scan_id))
        return pages[-1]

    yield open_page
    for page in pages:
        page.context.close()


def label_all(server, tray: UploadedTray) -> None:
    """A labeller's accepted picks on an earlier tray: every product at its yaw."""
    labels = [
        {"kind": "pick", "u": float(p.pixel[0]), "v": float(p.pixel[1]), "yaw": float(p.yaw)}
        for p in tray.truth.products
    ]
    r = server.admin.post(f"/api/scans/{tray.scan_id}/labels/bulk", json={"labels": labels})
    assert r.status_code == 201, r.text


def settled_status(server, scan_id: int, seconds: float = 60.0) -> dict:
    """GET .../suggestions once it is no longer pending."""
    deadline = time.monotonic() + seconds
    while True:
        body = server.admin.get(f"/api/scans/{scan_id}/suggestions").json()
        if body["status"] != "pending" or time.monotonic() > deadline:
            return body
        time.sleep(0.1)


def repeat_tray(server, spec: TraySpec = SOAP) -> tuple[UploadedTray, UploadedTray]:
    """An earlier tray of a product, labelled and submitted, and a new one turned, shifted and
    with gaps, whose suggestions on arrival are computed (not yet opened by anyone)."""
    first = upload_tray(server, spec)
    label_all(server, first)
    assert server.admin.post(f"/api/scans/{first.scan_id}/submit").status_code == 201
    later = replace(
        spec, seed=spec.seed + 100, yaw=0.5, offset=(0.03, -0.02), missing=((1, 1), (0, 3))
    )
    second = upload_tray(server, later, product_id=first.product_id)
    assert settled_status(server, second.scan_id)["status"] == "ready"
    return first, second


def on_products(tray: UploadedTray, labels: list[dict]) -> dict:
    """{product index: error metres} of the labels, each product once (see match_to_truth)."""
    matched = match_to_truth(tray.truth, labels)
    assert max(matched.values(), default=0.0) < TOLERANCE, matched
    return matched


def submitted_job(server, scan_id: int, seconds: float = 20.0) -> dict:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        scan = server.admin.get(f"/api/scans/{scan_id}").json()
        if scan["job"] is not None:
            return scan
        time.sleep(0.1)
    raise AssertionError(f"scan {scan_id} was not submitted")


def robot(server, role: str = "robot"):
    r = server.admin.post("/api/tokens", json={"name": f"{role}-{time.time_ns()}", "role": role})
    assert r.status_code == 201, r.text
    return server.client(r.json()["token"])


def test_a_repeat_tray_is_suggested_before_any_click_and_submitted_in_two_actions(
    live_server, annotator
):
    _, tray = repeat_tray(live_server)
    page = annotator(live_server, live_server.labeller())
    assert page.evaluate("window.pickgridTest.scanId()") == tray.scan_id  # the queue's next scan
    shown = page.evaluate(SUGGESTIONS)
    assert {s["source"] for s in shown} == {"repeat"}
    assert all(s["score"] >= HIGH and not s["low"] for s in shown)
    assert len(on_products(tray, shown)) == len(tray.truth.products) == len(shown)
    legend = page.inner_text("#arrival-legend")
    assert f"on arrival: {len(shown)}" in legend, legend
    page.screenshot(path=str(SCREENSHOT))

    lab = Labeller(page)
    lab.press("a")
    lab.press("Enter")
    scan = submitted_job(live_server, tray.scan_id)
    assert lab.actions == 2
    assert page.locator("#submit-dialog").is_hidden()  # nothing was left to ask about
    labels = server_labels(live_server, tray.scan_id)
    assert {x["status"] for x in labels} == {"accepted"}
    assert len(on_products(tray, labels)) == len(tray.truth.products) == len(labels)
    worker = robot(live_server)
    jobs = [
        worker.post("/api/jobs/claim", json={"worker": "w", "lease_seconds": 30}) for _ in range(2)
    ]
    (job,) = [
        j.json() for j in jobs if j.status_code == 200 and j.json()["id"] == scan["job"]["id"]
    ]
    assert {p["label_id"] for p in job["picks"]} == {x["id"] for x in labels}
    assert page.js_errors == []


def test_low_confidence_suggestions_wait_for_a_second_accept_all(live_server, annotator):
    tray = upload_tray(live_server, replace(CANS, seed=31))
    products = tray.truth.products
    scores = [0.95 if k % 3 else 0.3 for k in range(len(products))]
    body = {
        "model_version": "det-7",
        "suggestions": [
            {"u": float(p.pixel[0]), "v": float(p.pixel[1]), "yaw": float(p.yaw), "score": s}
            for p, s in zip(products, scores, strict=True)
        ],
    }
    r = robot(live_server).post(f"/api/scans/{tray.scan_id}/predictions", json=body)
    assert r.status_code == 201, r.text
    low = sum(s < HIGH for s in scores)

    page = annotator(live_server, live_server.labeller(), tray.scan_id)
    shown = page.evaluate(SUGGESTIONS)
    assert sorted(s["score"] for s in shown) == sorted(scores)
    assert sum(s["low"] for s in shown) == low
    assert "low ?" in page.inner_text("#arrival-legend")
    page.screenshot(path=str(LOW_SCREENSHOT))
    lab = Labeller(page)
    lab.press("a")
    lab.settle()
    left = page.evaluate(SUGGESTIONS)
    assert len(left) == low and all(s["low"] for s in left)
    assert f"model det-7: {low} ({low} low ?)" in page.inner_text("#arrival-legend")
    lab.press("Enter")  # low ones still pending: the dialog is right to ask
    page.wait_for_selector("#submit-dialog", state="visible")
    assert page.inner_text("#submit-dialog .submit-count") == (
        f"{low} suggestions are not reviewed yet ({low} of low confidence)"
    )
    lab.press("Escape")
    lab.press("a")
    lab.settle()
    assert page.evaluate(SUGGESTIONS) == []
    assert page.inner_text("#arrival-legend") == ""
    statuses = [x["status"] for x in server_labels(live_server, tray.scan_id)]
    assert statuses == ["accepted"] * len(products)
    assert page.js_errors == []


def test_ctrl_a_takes_low_confidence_ones_at_once_and_the_dialog_accepts_them_all(
    live_server, annotator
):
    tray = upload_tray(live_server, replace(CANS, seed=32, rows=2, cols=3))
    products = tray.truth.products
    scores = [0.9, 0.2, 0.9, 0.4, 0.9, 0.5]
    body = {
        "model_version": "det-8",
        "suggestions": [
            {"u": float(p.pixel[0]), "v": float(p.pixel[1]), "yaw": 0.0, "score": s}
            for p, s in zip(products, scores, strict=True)
        ],
    }
    model = robot(live_server, role="model")
    assert model.post(f"/api/scans/{tray.scan_id}/predictions", json=body).status_code == 201
    page = annotator(live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lab.press("Control+a")
    lab.settle()
    assert page.evaluate(SUGGESTIONS) == []
    lab.press("Control+z")
    lab.settle()
    assert len(page.evaluate(SUGGESTIONS)) == len(products)
    lab.press("Enter")  # all pending: the dialog asks, and its `a` takes every one
    page.wait_for_selector("#submit-dialog", state="visible")
    lab.press("a")
    submitted_job(live_server, tray.scan_id)
    statuses = [x["status"] for x in server_labels(live_server, tray.scan_id)]
    assert statuses == ["accepted"] * len(products)
    assert page.js_errors == []


def test_suggestions_computed_after_the_scan_was_opened_arrive_live(live_server, annotator):
    first = upload_tray(live_server, replace(SOAP, seed=41))
    later = replace(SOAP, seed=42, yaw=-0.4, offset=(0.02, 0.01), missing=((2, 0),))
    second = upload_tray(live_server, later, product_id=first.product_id)
    assert settled_status(live_server, second.scan_id)["status"] == "none"  # nothing learned yet
    page = annotator(live_server, live_server.labeller(), second.scan_id)
    assert page.evaluate(SUGGESTIONS) == []
    assert "has no accepted labels on earlier scans" in page.inner_text("#arrival-legend")
    assert page.inner_text("#grid-notice") == ""  # a first tray: nothing to warn about

    label_all(live_server, first)  # meanwhile another labeller finishes the first tray
    assert live_server.admin.post(f"/api/scans/{first.scan_id}/submit").status_code == 201
    page.wait_for_function(f"{SUGGESTIONS}.length > 0", timeout=30_000)  # no reload, no poll yet
    page.wait_for_function("window.pickgridTest.settled()")
    shown = page.evaluate(SUGGESTIONS)
    assert {s["source"] for s in shown} == {"repeat"}
    assert len(on_products(second, shown)) == len(second.truth.products) == len(shown)
    assert page.evaluate(ARRIVAL)["status"] == "ready"
    assert f"on arrival: {len(shown)}" in page.inner_text("#arrival-legend")
    assert page.js_errors == []


def test_external_predictions_in_both_formats_show_with_their_source(live_server, annotator):
    tray = upload_tray(live_server, replace(CANS, seed=51))
    products = tray.truth.products
    half = len(products) // 2
    ours = {
        "model_version": "v3",
        "suggestions": [
            {"u": float(p.pixel[0]), "v": float(p.pixel[1]), "yaw": 0.4, "score": 0.9}
            for p in products[:half]
        ],
    }
    client = robot(live_server)
    assert client.post(f"/api/scans/{tray.scan_id}/predictions", json=ours).status_code == 201
    page = annotator(live_server, live_server.labeller(), tray.scan_id)
    assert {s["source"] for s in page.evaluate(SUGGESTIONS)} == {"model:v3"}

    W, H = tray.truth.spec.width_px, tray.truth.spec.height_px
    studio = {
        "model_version": "kp-2",
        "score": 0.8,
        "result": [
            {
                "type": "keypointlabels",
                "original_width": W,
                "original_height": H,
                "value": {
                    "x": (p.pixel[0] + 0.5) / W * 100,
                    "y": (p.pixel[1] + 0.5) / H * 100,
                    "keypointlabels": ["pick"],
                },
                "meta": {"yaw": 1.0},
            }  # fmt: skip
            for p in products  # the first half overlaps v3's: one suggestion per site
        ],
    }
    assert client.post(f"/api/scans/{tray.scan_id}/predictions", json=studio).status_code == 201
    page.wait_for_function(f"{SUGGESTIONS}.some((s) => s.source === 'model:kp-2')", timeout=30_000)
    page.wait_for_function("window.pickgridTest.settled()")
    shown = page.evaluate(SUGGESTIONS)
    by_source = {
        src: [s for s in shown if s["source"] == src] for src in ("model:v3", "model:kp-2")
    }
    assert len(by_source["model:v3"]) == half
    assert len(by_source["model:kp-2"]) == len(products) - half
    assert all(s["score"] == pytest.approx(0.8) for s in by_source["model:kp-2"])
    assert all(s["yaw"] == pytest.approx(1.0) for s in by_source["model:kp-2"])
    assert len(on_products(tray, shown)) == len(products) == len(shown)
    legend = page.inner_text("#arrival-legend")
    assert "model v3" in legend and "model kp-2" in legend, legend
    p = page.evaluate(
        "([u, v]) => window.pickgridTest.imageToClient(u, v)", list(products[-1].pixel)
    )
    page.mouse.move(p["x"], p["y"])
    assert "model kp-2 · score 0.80" in page.get_attribute("#view", "title")
    assert page.js_errors == []


def test_a_can_tray_under_the_soap_product_gets_no_suggestions_and_a_notice(live_server, annotator):
    first = upload_tray(live_server, replace(SOAP, seed=61))
    label_all(live_server, first)
    cans = upload_tray(live_server, replace(CANS, seed=62), product_id=first.product_id)
    assert settled_status(live_server, cans.scan_id)["status"] == "none"
    page = annotator(live_server, live_server.labeller(), cans.scan_id)
    assert page.evaluate(SUGGESTIONS) == []
    assert page.evaluate("window.pickgridTest.labels()") == []
    product = live_server.admin.get(f"/api/scans/{cans.scan_id}").json()["product"]["name"]
    notice = page.inner_text("#grid-notice")
    assert (
        notice
        == f"products look different from earlier trays of {product}: no suggestions on arrival"
    )
    lab = Labeller(page)
    lab.press("a")  # nothing to accept: nothing happens
    lab.settle()
    assert server_labels(live_server, cans.scan_id) == []
    assert page.js_errors == []


def test_a_click_replaces_the_offer_at_its_site_and_grid_suggestions_supersede_offers(
    live_server, annotator
):
    tray = upload_tray(live_server, replace(CANS, seed=71))
    by_cell = {tuple(p.index): p for p in tray.truth.products}
    last = max(i for i, _ in by_cell)
    wrong = 25.0  # pixels: a model's suggestion off its product (beyond a marker's hit radius)
    offers = [
        {"u": float(p.pixel[0]), "v": float(p.pixel[1]), "yaw": 0.0, "score": 0.9}
        for cell, p in by_cell.items()
        if cell[0] == last
    ]
    corner = by_cell[SEED_CELLS[0]]
    offers.append({"u": corner.pixel[0] + wrong, "v": corner.pixel[1], "yaw": 0.0, "score": 0.9})
    body = {"model_version": "rows", "suggestions": offers}
    assert (
        robot(live_server).post(f"/api/scans/{tray.scan_id}/predictions", json=body).status_code
        == 201
    )
    page = annotator(live_server, live_server.labeller(), tray.scan_id)
    offered = page.evaluate(SUGGESTIONS)
    assert len(offered) == len(offers)
    (off,) = [s for s in offered if abs(s["u"] - corner.pixel[0] - wrong) < 1]

    lab = Labeller(page)
    seeds = [pixel_of(tray, cell) for cell in SEED_CELLS]  # first two in one row, as the grid asks
    lab.click_pixel(*seeds[0])  # where the product really is: replaces the wrong suggestion there
    lab.click_pixel(*seeds[1])  # a seed where nothing was suggested: replaces nothing
    lab.settle()
    after = page.evaluate(SUGGESTIONS)
    assert {s["id"] for s in after} == {s["id"] for s in offered} - {off["id"]}
    labels = page.evaluate("window.pickgridTest.labels()")
    assert len(on_products(tray, labels)) == len(labels)  # one label per product

    lab.click_pixel(*seeds[2])  # the third seed: the grid suggests the whole tray
    page.wait_for_function(f"{SUGGESTIONS}.some((s) => s.source === 'grid')", timeout=30_000)
    lab.settle()
    labels = page.evaluate("window.pickgridTest.labels()")
    assert len(on_products(tray, labels)) == len(labels) == len(tray.truth.products)
    sources = {s["source"] for s in page.evaluate(SUGGESTIONS)}
    assert sources == {"grid"}  # at every offer's site a grid suggestion took over, no duplicate
    assert page.js_errors == []


def test_while_pending_a_quiet_line_says_suggestions_are_coming(live_server, browser):
    _, tray = repeat_tray(live_server, replace(SOAP, seed=81))
    context = browser.new_context(viewport={"width": 1400, "height": 860})
    page = context.new_page()
    computed = []  # empty: the page is answered as while the computation still runs

    def answer(route):
        if computed:
            route.continue_()
        else:
            route.fulfill(json={"status": "pending", "reason": None, "suggestions": []})

    page.route(f"**/api/scans/{tray.scan_id}/suggestions", answer)
    try:
        page.goto(f"{live_server.url}/?token={live_server.labeller()}#scan={tray.scan_id}")
        page.wait_for_function(SHOWN_AND_SETTLED, timeout=20_000)
        assert page.inner_text("#grid-notice") == "suggestions coming…"
        assert page.evaluate(SUGGESTIONS) == []
        # a model posts for this scan: the event makes the page ask again, and all arrive
        computed.append(True)
        body = {
            "model_version": "m1",
            "suggestions": [{"u": 5.0, "v": 5.0, "yaw": 0.0, "score": 0.9}],
        }
        assert (
            robot(live_server).post(f"/api/scans/{tray.scan_id}/predictions", json=body).status_code
            == 201
        )
        page.wait_for_function(f"{SUGGESTIONS}.some((s) => s.source === 'repeat')", timeout=30_000)
        page.wait_for_function("window.pickgridTest.settled()")
        assert {s["source"] for s in page.evaluate(SUGGESTIONS)} == {"repeat", "model:m1"}
        assert page.inner_text("#grid-notice") == ""
    finally:
        context.close()
