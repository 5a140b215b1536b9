"""The same labeller in two tabs (issue 12, "must not happen" 3): both tabs get the same scan and
show the same live state: what one tab does appears in the other, and when one submits, the other
moves on instead of going on editing a scan that is gone. Never a stale tab."""

from __future__ import annotations

import math

import pytest

from tests.browser.browser_support import (
    SHOWN_AND_SETTLED,
    Labeller,
    open_annotator,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

LABELS = "window.pickgridTest.labels()"


def _second_tab(first_page, server, token: str):
    """Another tab of the same browser (the same signed-in labeller)."""
    page = first_page.context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(f"{server.url}/?token={token}")
    page.wait_for_function(SHOWN_AND_SETTLED, timeout=20_000)
    page.js_errors = errors
    return page


def _same_labels(page, wanted: list[dict]) -> None:
    """Wait until `page` shows exactly `wanted` (the server's labels): ids, places, statuses."""
    key = sorted([x["id"], math.floor(x["u"]), math.floor(x["v"]), x["status"]] for x in wanted)
    shown = f"""{LABELS}.map((l) => [l.id, Math.floor(l.u), Math.floor(l.v), l.status])
        .sort((a, b) => a[0] - b[0])"""
    page.wait_for_function(
        f"(key) => JSON.stringify({shown}) === JSON.stringify(key)", arg=key, timeout=15_000
    )


def test_two_tabs_of_one_labeller_show_the_same_live_state(live_server, browser):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    token = live_server.labeller("tess")
    tab1 = open_annotator(browser, live_server, token)
    tab2 = _second_tab(tab1, live_server, token)
    assert tab1.evaluate("window.pickgridTest.scanId()") == first.scan_id
    assert tab2.evaluate("window.pickgridTest.scanId()") == first.scan_id
    lab1, lab2 = Labeller(tab1), Labeller(tab2)
    products = [tuple(map(float, p.pixel)) for p in first.truth.products]

    lab2.click_pixel(*products[0])  # tab 2 places a label: tab 1 shows it
    lab2.settle()
    _same_labels(tab1, server_labels(live_server, first.scan_id))
    lab1.click_pixel(*products[3])  # and the other way round
    lab1.settle()
    _same_labels(tab2, server_labels(live_server, first.scan_id))

    lab1.press("Control+z")  # tab 1 undoes its label: gone in tab 2 too
    lab1.settle()
    assert len(server_labels(live_server, first.scan_id)) == 1
    _same_labels(tab2, server_labels(live_server, first.scan_id))

    lab2.press("Enter")  # tab 2 submits; tab 1 must not go on editing the submitted scan
    tab2.wait_for_function(f"window.pickgridTest.scanId() === {second.scan_id}", timeout=20_000)
    tab1.wait_for_function(f"window.pickgridTest.scanId() === {second.scan_id}", timeout=20_000)
    tab1.wait_for_selector(".toast >> text=was submitted elsewhere")
    lab2.click_pixel(*map(float, second.truth.products[1].pixel))
    lab2.settle()
    _same_labels(tab1, server_labels(live_server, second.scan_id))
    assert tab1.js_errors == [] and tab2.js_errors == []
