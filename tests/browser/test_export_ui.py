"""The training export from the numbers page: an admin downloads COCO keypoints or JSONL with a
progress bar that follows the streamed body; a labeller has no export button."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.browser.conftest import ADMIN_TOKEN
from tests.browser.numbers_data import SESSIONS, make_working_day

pytestmark = pytest.mark.browser

LOADED = "document.body.dataset.loaded === 'yes'"


@pytest.fixture(scope="module")
def numbers_server(tmp_path_factory, browser):
    from tests.browser.conftest import serve

    with serve(tmp_path_factory.mktemp("export")) as server:
        make_working_day(server, server.log.parent / "data" / "pickgrid.db")
        yield server


def _page(browser, server, token):
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    page = context.new_page()
    page.goto(f"{server.url}/apm?token={token}")
    page.wait_for_function(LOADED, timeout=20_000)
    return page


def _download(page, button: str, tmp_path: Path) -> tuple[Path, str]:
    with page.expect_download(timeout=30_000) as info:
        page.click(f"#export button[data-format={button}]")
    download = info.value
    path = tmp_path / download.suggested_filename
    download.save_as(path)
    page.wait_for_function("document.querySelector('#export').dataset.done !== undefined")
    return path, download.suggested_filename


def test_an_admin_downloads_coco_keypoints_with_progress(numbers_server, browser, tmp_path):
    page = _page(browser, numbers_server, ADMIN_TOKEN)
    assert page.is_visible("#export button[data-format=coco]")
    path, name = _download(page, "coco", tmp_path)
    assert name.startswith("pickgrid-coco-") and name.endswith(".json")
    coco = json.loads(path.read_text())
    assert len(coco["images"]) == len(SESSIONS)
    assert len(coco["annotations"]) == sum(s[4] for s in SESSIONS)
    assert all(a["keypoints"][2] == 2 for a in coco["annotations"])
    assert page.evaluate("document.querySelector('#export progress').value") == 1
    assert int(page.get_attribute("#export", "data-updates")) >= 2  # started, then body chunks
    status = page.text_content("#export [data-status]")
    assert status.startswith(f"saved {name}: {len(SESSIONS)} scans, ") and "kB" in status


def test_an_admin_downloads_jsonl_one_scan_per_line(numbers_server, browser, tmp_path):
    page = _page(browser, numbers_server, ADMIN_TOKEN)
    path, name = _download(page, "jsonl", tmp_path)
    assert name.endswith(".jsonl")
    records = [json.loads(line) for line in path.read_text().splitlines()]
    assert len(records) == len(SESSIONS)
    outcomes = [a["outcome"]["success"] for r in records for a in r["annotations"]]
    assert sum(outcomes) == sum(s[5].count("ok") for s in SESSIONS)


def test_a_labeller_sees_no_export_button(numbers_server, browser):
    page = _page(browser, numbers_server, numbers_server.labeller("lab-no-export"))
    assert not page.is_visible("#export")
    assert page.locator("#export button:visible").count() == 0
    assert page.locator("#c-rate svg").count() == 1  # the numbers themselves are there
