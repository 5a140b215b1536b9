"""Submitting with suggestions still unreviewed asks first (issue 12, the first "must not happen"):
Enter shows a dialog and sends nothing; `a` there accepts all and submits, Enter again submits as
is, Esc goes back. The dialog's keys never reach the key bindings underneath."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.browser.browser_support import (
    Labeller,
    open_annotator,
    seed_and_wait,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

DIALOG = "#submit-dialog"
SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "submit-dialog.png"


def _submitted(server, scan_id: int) -> bool:
    scan = server.admin.get(f"/api/scans/{scan_id}").json()
    return scan["status"] != "new" or scan["job"] is not None


def _statuses(server, scan_id: int) -> list[str]:
    return sorted(label["status"] for label in server_labels(server, scan_id))


def _shown(page, scan_id: int) -> None:
    page.wait_for_function(
        f"window.pickgridTest.scanId() === {scan_id} && window.pickgridTest.settled()",
        timeout=20_000,
    )


def test_submit_with_pending_suggestions_asks_first(live_server, browser, tmp_path):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    third = upload_tray(live_server, cell="cell-C")
    page = open_annotator(browser, live_server, live_server.labeller("uma"))
    assert page.evaluate("window.pickgridTest.scanId()") == first.scan_id
    lab = Labeller(page)

    seed_and_wait(lab, first)  # 3 accepted seeds, 9 suggestions pending
    assert _statuses(live_server, first.scan_id) == ["accepted"] * 3 + ["suggested"] * 9
    lab.press("Enter")
    page.wait_for_selector(f"{DIALOG}:not([hidden])")
    assert "9" in page.inner_text(f"{DIALOG} .submit-count")
    lab.settle()
    assert not _submitted(live_server, first.scan_id)
    target = (
        SCREENSHOT
        if os.environ.get("PICKGRID_UPDATE_SCREENSHOT") == "1"
        else tmp_path / "submit-dialog.png"
    )
    page.screenshot(path=str(target))

    lab.press("X")  # reject all underneath: swallowed by the dialog
    lab.press("Escape")  # back: nothing happened
    page.wait_for_selector(DIALOG, state="hidden")
    lab.settle()
    assert page.evaluate("window.pickgridTest.scanId()") == first.scan_id
    assert not _submitted(live_server, first.scan_id)
    assert _statuses(live_server, first.scan_id) == ["accepted"] * 3 + ["suggested"] * 9

    lab.press("Enter")
    page.wait_for_selector(f"{DIALOG}:not([hidden])")
    lab.press("a")  # accept all and submit
    _shown(page, second.scan_id)
    assert page.is_hidden(DIALOG)
    assert _statuses(live_server, first.scan_id) == ["accepted"] * 12
    assert _submitted(live_server, first.scan_id)

    seed_and_wait(lab, second)
    lab.press("Enter")
    page.wait_for_selector(f"{DIALOG}:not([hidden])")
    lab.press("Enter")  # submit as is: only the 3 accepted go to the robot
    _shown(page, third.scan_id)
    assert page.is_hidden(DIALOG)
    assert _submitted(live_server, second.scan_id)
    assert _statuses(live_server, second.scan_id) == ["accepted"] * 3 + ["suggested"] * 9
    assert page.js_errors == []


def test_the_dialog_buttons_do_the_same(live_server, browser):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    page = open_annotator(browser, live_server, live_server.labeller("vic"))
    lab = Labeller(page)
    seed_and_wait(lab, first)
    lab.click("button[data-action='scan.submit']")
    page.wait_for_selector(f"{DIALOG}:not([hidden])")
    lab.click(f"{DIALOG} [data-choice='back']")
    page.wait_for_selector(DIALOG, state="hidden")
    lab.settle()
    assert not _submitted(live_server, first.scan_id)
    lab.click("button[data-action='scan.submit']")
    lab.click(f"{DIALOG} [data-choice='accept']")
    _shown(page, second.scan_id)
    assert _statuses(live_server, first.scan_id) == ["accepted"] * 12
    assert page.js_errors == []


def test_the_dialog_follows_a_remapped_accept_all_key(live_server, browser):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    token = live_server.labeller("wes")
    r = live_server.client(token).put("/api/me/keymap", json={"keymap": {"grid.accept_all": "z"}})
    assert r.status_code == 200, r.text
    page = open_annotator(browser, live_server, token)
    lab = Labeller(page)
    seed_and_wait(lab, first)
    lab.press("Enter")
    page.wait_for_selector(f"{DIALOG}:not([hidden])")
    assert page.inner_text(f"{DIALOG} [data-choice='accept'] kbd") == "z"
    lab.press("a")  # no longer the accept-all key: the dialog stays and nothing is sent
    lab.settle()
    assert page.is_visible(DIALOG) and not _submitted(live_server, first.scan_id)
    lab.press("z")
    _shown(page, second.scan_id)
    assert _statuses(live_server, first.scan_id) == ["accepted"] * 12
    assert page.js_errors == []
