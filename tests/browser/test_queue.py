"""The labelling queue from the page: Skip moves on to another waiting scan, a reload leases the
scan in the URL again, and a scan someone else took meanwhile is refused with a clear message."""

from __future__ import annotations

from datetime import datetime

import pytest

from tests.browser.browser_support import Labeller, open_annotator, upload_tray

pytestmark = pytest.mark.browser


def _holder(server, scan_id: int) -> str | None:
    """Name of the labeller the server has leased the scan to (None: nobody)."""
    r = server.admin.get(f"/api/scans/{scan_id}")
    assert r.status_code == 200, r.text
    return r.json()["leased_to"]


def _shown(page, scan_id: int) -> None:
    page.wait_for_function(
        f"window.pickgridTest?.scanId() === {scan_id} && window.pickgridTest.settled()",
        timeout=20_000,
    )


def test_skip_moves_to_another_waiting_scan_and_cycles_through_all(live_server, browser):
    a, b, c = (upload_tray(live_server, cell=f"cell-{x}") for x in "ABC")
    page = open_annotator(browser, live_server, live_server.labeller("sam"))
    lab = Labeller(page)
    assert page.evaluate("document.body.dataset.scan") == str(a.scan_id)
    assert _holder(live_server, a.scan_id) == "sam"

    for shown in (b, c, a, b):  # passed-over scans come back only once every other was passed
        lab.press("N")
        _shown(page, shown.scan_id)
        held = {s.scan_id: _holder(live_server, s.scan_id) for s in (a, b, c)}
        assert held == {s.scan_id: "sam" if s is shown else None for s in (a, b, c)}
    assert page.js_errors == []


def test_skip_with_nothing_else_waiting_keeps_the_scan(live_server, browser):
    only = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller("solo"))
    Labeller(page).press("N")
    page.wait_for_selector(".toast:has-text('no other scan is waiting')")
    assert page.evaluate("document.body.dataset.scan") == str(only.scan_id)
    assert _holder(live_server, only.scan_id) == "solo"


def test_a_reload_leases_the_scan_again_or_says_who_took_it(live_server, browser):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    token = live_server.labeller("rita")
    page = open_annotator(browser, live_server, token)
    assert page.evaluate("document.body.dataset.scan") == str(first.scan_id)
    rita = live_server.client(token)

    # the lease runs out (released here), the page is reloaded: the scan is leased again
    assert rita.post(f"/api/scans/{first.scan_id}/release").status_code == 200
    assert _holder(live_server, first.scan_id) is None
    page.reload()
    _shown(page, first.scan_id)
    assert _holder(live_server, first.scan_id) == "rita"

    # it runs out again and another labeller takes it: the reload says so and moves on
    assert rita.post(f"/api/scans/{first.scan_id}/release").status_code == 200
    other = live_server.client(live_server.labeller("otto"))
    assert other.post(f"/api/scans/{first.scan_id}/lease", json={}).status_code == 200
    page.reload()
    _shown(page, second.scan_id)
    page.wait_for_selector(
        f".toast.warn:has-text('scan {first.scan_id} is being labelled by someone else')"
    )
    assert _holder(live_server, first.scan_id) == "otto"
    assert _holder(live_server, second.scan_id) == "rita"


def test_the_lease_is_renewed_while_the_labeller_works_and_not_while_the_page_is_idle(
    live_server, browser
):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller("wendy"), clock=True)
    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)

    def expires() -> datetime:
        scan = live_server.admin.get(f"/api/scans/{tray.scan_id}").json()
        return datetime.fromisoformat(scan["lease_expires_at"])

    leased = expires()

    Labeller(page).press("d")  # some work on the scan
    with page.expect_response(lambda r: r.url.endswith(f"/scans/{tray.scan_id}/lease")) as renewal:
        page.clock.fast_forward("02:30")
    assert renewal.value.status == 200
    renewed = expires()
    assert renewed > leased

    page.clock.fast_forward("05:00")  # nobody at the page: the lease is left to run out
    page.wait_for_timeout(200)
    assert expires() == renewed
