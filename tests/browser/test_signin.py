"""The sign-in page stands alone (no empty annotator under it) and says where tokens come from; the
empty queue says so and what happens next, with no header or selection left from the last scan."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.browser.browser_support import SHOWN_AND_SETTLED, Labeller, upload_tray

pytestmark = pytest.mark.browser

DOCS = Path(__file__).resolve().parents[2] / "docs"


def screenshot_path(name: str, tmp_path: Path) -> str:
    """docs/<name> when PICKGRID_UPDATE_SCREENSHOT=1, else the test's temp dir."""
    folder = DOCS if os.environ.get("PICKGRID_UPDATE_SCREENSHOT") == "1" else tmp_path
    return str(folder / name)


def _page(browser, url: str):
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.js_errors = errors
    page.goto(url)
    return page


def test_the_sign_in_page_shows_no_annotator_and_says_where_tokens_come_from(
    live_server, browser, tmp_path
):
    page = _page(browser, live_server.url + "/")
    page.wait_for_selector("#signin", state="visible")
    assert not page.is_visible("#app")
    for part in ("#view", "header", "aside", "#toolbar"):
        assert not page.is_visible(part), part
    assert "pickgrid token create --role labeller" in page.text_content("#signin")
    page.screenshot(path=screenshot_path("signin.png", tmp_path))
    assert page.js_errors == []


def test_a_rejected_token_shows_the_sign_in_page_alone(live_server, browser):
    page = _page(browser, live_server.url + "/?token=not-a-token")
    page.wait_for_selector("#signin", state="visible")
    assert page.text_content("#signin-message") == "that token was not accepted"
    assert not page.is_visible("#app")


def _empty(page) -> None:
    page.wait_for_function("document.body.dataset.queue === 'empty'", timeout=20_000)


def test_an_empty_queue_says_so_and_what_happens_next(live_server, browser, tmp_path):
    token = live_server.labeller("early-bird")
    page = _page(browser, f"{live_server.url}/?token={token}")
    _empty(page)
    note = page.locator("#empty-queue")
    assert note.is_visible()
    text = note.text_content()
    assert "No scan is waiting" in text and "opens here by itself" in text
    assert not page.is_visible("#view") and not page.is_visible("#counts")
    assert page.text_content("#scan-info") == "no scan"
    page.screenshot(path=screenshot_path("empty-queue.png", tmp_path))
    tray = upload_tray(live_server)  # a new scan opens by itself and the note goes
    page.wait_for_function(SHOWN_AND_SETTLED, timeout=20_000)
    assert page.evaluate("document.body.dataset.scan") == str(tray.scan_id)
    assert not note.is_visible() and page.is_visible("#view")
    assert page.js_errors == []


def test_after_the_last_scan_nothing_of_it_is_left_on_screen(live_server, browser):
    tray = upload_tray(live_server)
    token = live_server.labeller("last-one")
    page = _page(browser, f"{live_server.url}/?token={token}")
    page.wait_for_function(SHOWN_AND_SETTLED, timeout=20_000)
    lab = Labeller(page)
    product = tray.truth.products[0]
    lab.click_pixel(*product.pixel)
    page.wait_for_function("document.body.dataset.accepted === '1'", timeout=20_000)
    lab.press("Enter")
    _empty(page)
    assert page.text_content("#scan-info") == "no scan"
    assert page.text_content("#outcome") == ""
    assert page.evaluate("document.body.dataset.scan") == ""
    assert not page.is_visible("#counts") and not page.is_visible("#grid-info")
    assert page.is_visible("#empty-queue")
