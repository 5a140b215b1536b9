"""A scan from an RGB-only camera: the grid tool still suggests, and says what its suggestions rest on."""

from __future__ import annotations

import pytest

from tests.browser.browser_support import (
    Labeller,
    match_to_truth,
    open_annotator,
    seed_and_wait,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser


def test_an_rgb_only_scan_gets_suggestions_from_the_image_and_says_so(live_server, browser):
    tray = upload_tray(live_server, with_depth=False)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    assert page.locator("#grid-notice").inner_text() == ""
    seed_and_wait(Labeller(page), tray)
    assert page.locator("#grid-notice").inner_text() == "no depth: suggestions from the image alone"
    assert page.locator("#grid-notice").is_visible()
    matched = match_to_truth(tray.truth, server_labels(live_server, tray.scan_id))
    assert len(matched) == 12 and max(matched.values()) < 0.02  # metres
