"""The numbers page (/apm) in Chromium: charts of real rows with readable units, "no data" on an
empty database, reached from the annotator, and a sign-in form when there is no token."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from tests.browser.browser_support import open_annotator, upload_tray
from tests.browser.conftest import ADMIN_TOKEN
from tests.browser.numbers_data import SESSIONS, make_working_day

pytestmark = pytest.mark.browser

DOCS = Path(__file__).resolve().parents[2] / "docs"


def screenshot_path(name: str, tmp_path: Path) -> str:
    """docs/<name> when PICKGRID_UPDATE_SCREENSHOT=1, else the test's temp dir."""
    folder = DOCS if os.environ.get("PICKGRID_UPDATE_SCREENSHOT") == "1" else tmp_path
    return str(folder / name)


LOADED = "document.body.dataset.loaded === 'yes'"
DURATION = re.compile(r"^(\d+ h( \d+ min)?|\d+ min( \d+ s)?|\d+(\.\d)? s)$")
PER_MINUTE = re.compile(r"^\d+(\.\d+)? per min$")


def _numbers_page(browser, url: str, token: str | None, size=(1400, 1000)):
    context = browser.new_context(viewport={"width": size[0], "height": size[1]})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.js_errors = errors
    page.goto(f"{url}/apm" + (f"?token={token}" if token else ""))
    return page


def _texts(page, selector: str) -> list[str]:
    return page.eval_on_selector_all(selector, "nodes => nodes.map(n => n.textContent)")


def test_the_numbers_page_charts_a_working_day_in_readable_units(fresh_server, browser, tmp_path):
    made = make_working_day(fresh_server, fresh_server.log.parent / "data" / "pickgrid.db")
    page = _numbers_page(browser, fresh_server.url, ADMIN_TOKEN)
    page.wait_for_function(LOADED, timeout=20_000)
    conditions = {(s[0], s[1], s[2]) for s in SESSIONS}
    rate_values = _texts(page, "#c-rate svg .bar .value")
    assert len(rate_values) == len(conditions)
    assert all(PER_MINUTE.match(v) for v in rate_values), rate_values
    scan_values = _texts(page, "#c-scan svg .bar .value")
    assert all(DURATION.match(v) for v in scan_values), scan_values
    assert "8 min 37 s" in scan_values  # ben's 517 s scan by hand
    labels = _texts(page, "#c-rate svg .bar text:first-child")
    assert any(t.startswith("ana") and "grid + auto-orient" in t for t in labels)
    assert any(t.startswith("ben") and "by hand" in t for t in labels)
    assert page.locator("#c-robot svg .column rect").count() == len(SESSIONS)  # one per period
    failures = dict(
        zip(
            _texts(page, "#c-fail svg .bar text:first-child"),
            _texts(page, "#c-fail .value"),
            strict=True,
        )
    )
    assert failures["no seal at the pick point"] == "7 picks"
    assert (
        failures["arm error"] == "1 pick" and failures["not attempted: worker stopped"] == "2 picks"
    )
    assert page.text_content("#t-robot") == f"{round(100 * made.succeeded / made.picks)} %"
    assert DURATION.match(page.text_content("#t-time"))
    assert page.text_content("#t-scans") == str(len(SESSIONS))
    body = page.text_content("main")
    assert "NaN" not in body and "undefined" not in body and "no data" not in body
    page.screenshot(path=screenshot_path("apm.png", tmp_path), full_page=True)
    assert page.js_errors == []


def test_an_empty_database_shows_no_data_rather_than_zeros(fresh_server, browser):
    page = _numbers_page(browser, fresh_server.url, ADMIN_TOKEN)
    page.wait_for_function(LOADED, timeout=20_000)
    for tile in ("time", "labels", "scans", "robot"):
        assert page.text_content(f"#t-{tile}") == "no data"
    for card in ("c-rate", "c-scan", "c-robot", "c-fail"):
        assert page.text_content(f"#{card} .chart").startswith("no data: ")
        assert page.locator(f"#{card} svg").count() == 0
    assert "0 per min" not in page.text_content("main")
    assert page.js_errors == []


def test_the_annotator_links_to_the_numbers_signed_in(live_server, browser):
    upload_tray(live_server)
    token = live_server.labeller("lena")
    page = open_annotator(browser, live_server, token)
    link = page.locator("#apm-link")
    assert link.is_visible() and link.get_attribute("href") == "/apm"
    link.click()
    page.wait_for_function(LOADED, timeout=20_000)
    assert page.url.endswith("/apm")
    assert page.text_content("#user").startswith("lena")
    assert not page.is_visible("#signin")


def test_without_a_token_the_numbers_page_offers_sign_in(live_server, browser):
    page = _numbers_page(browser, live_server.url, None)
    page.wait_for_selector("#signin", state="visible")
    assert not page.is_visible("#numbers")
    assert "pickgrid token create" in page.text_content("#signin")
    page.fill("#signin input[name=token]", ADMIN_TOKEN)
    page.click("#signin button[type=submit]")
    page.wait_for_function(LOADED, timeout=20_000)
    assert page.is_visible("#numbers") and not page.is_visible("#signin")


def test_a_rejected_token_on_the_numbers_page_says_so(live_server, browser):
    page = _numbers_page(browser, live_server.url, "not-a-token")
    page.wait_for_selector("#signin", state="visible")
    assert page.text_content("#signin [data-message]") == "that token was not accepted"


def test_a_robot_token_on_the_numbers_page_is_asked_to_sign_in_as_a_person(live_server, browser):
    r = live_server.admin.post("/api/tokens", json={"name": "apm-robot", "role": "robot"})
    page = _numbers_page(browser, live_server.url, r.json()["token"])
    page.wait_for_selector("#signin", state="visible")
    assert "robot's token" in page.text_content("#signin [data-message]")
    assert not page.is_visible("#numbers")
