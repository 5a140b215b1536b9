"""Offline (issue 12, "must not happen" 2): with the server down, label edits are kept and shown
as waiting, each one listed; submit and scan changes are refused in words; when the server is
back every change lands, in order, on the scan it was made on, once, and no key pressed offline
runs later on another scan. Answers lost on the way back (the server did the change) make no
second label either."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.browser.browser_support import Labeller, open_annotator, server_labels, upload_tray
from tests.browser.conftest import ADMIN_TOKEN, LiveServer
from tests.served import free_port, serve_process

pytestmark = pytest.mark.browser

SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "offline.png"
BANNER = "#offline"


class Restartable:
    """A `pickgrid serve` that a test stops (the server is down) and starts again at one address."""

    def __init__(self, data_dir: Path) -> None:
        self.data_dir = data_dir
        self.port = free_port()
        env = {k: v for k, v in os.environ.items() if not k.startswith("PICKGRID_")}
        self.env = env | {
            "PICKGRID_DATA_DIR": str(data_dir / "data"),
            "PICKGRID_ADMIN_TOKEN": ADMIN_TOKEN,
        }
        self._stack: contextlib.ExitStack | None = None
        self.starts = 0

    def start(self) -> None:
        self.starts += 1
        stack = contextlib.ExitStack()
        log = self.data_dir / f"server-{self.starts}.log"
        stack.enter_context(serve_process(self.env, log=log, port=self.port))
        self._stack = stack

    def stop(self) -> None:
        assert self._stack is not None
        self._stack.close()
        self._stack = None


@pytest.fixture
def restartable(tmp_path: Path) -> Iterator[tuple[Restartable, LiveServer]]:
    server = Restartable(tmp_path)
    server.start()
    url = f"http://127.0.0.1:{server.port}"
    admin = httpx.Client(
        base_url=url, headers={"Authorization": f"Bearer {ADMIN_TOKEN}"}, timeout=30
    )
    try:
        yield server, LiveServer(url=url, admin=admin, log=tmp_path / "server-1.log")
    finally:
        admin.close()
        if server._stack is not None:
            server.stop()


def _labels_on(page) -> int:
    return page.evaluate("window.pickgridTest.labels().length")


def _waiting_list(page) -> list[str]:
    return page.eval_on_selector_all(f"{BANNER} li", "items => items.map((li) => li.textContent)")


def test_offline_edits_wait_in_order_and_land_on_their_own_scan(restartable, browser, tmp_path):
    server, live = restartable
    first = upload_tray(live)
    second = upload_tray(live, cell="cell-B")
    page = open_annotator(browser, live, live.labeller("ona"))
    assert page.evaluate("window.pickgridTest.scanId()") == first.scan_id
    lab = Labeller(page)
    products = [tuple(map(float, p.pixel)) for p in first.truth.products]
    lab.click_pixel(*products[0])  # online: saved at once
    lab.settle()

    server.stop()
    page.wait_for_function("document.querySelector('#conn').dataset.state === 'down'")
    lab.click_pixel(*products[5])  # offline: kept, shown at once
    page.wait_for_selector(f"{BANNER}:not([hidden])")
    lab.click_pixel(*products[10])
    lab.press("Control+z")  # undo the last place
    lab.press("Control+y")  # and redo it
    lab.press("Tab")
    lab.press("+")
    page.wait_for_function("document.querySelectorAll('#offline li').length === 4")
    assert _labels_on(page) == 3
    lab.press("Enter")  # submit: refused while changes wait
    refusal = page.wait_for_selector(".toast.error >> text=cannot submit now")
    assert "4 changes to scan" in refusal.text_content()
    lab.press("N")  # skip: refused too
    page.wait_for_selector(".toast.error >> text=cannot skip now")
    assert page.evaluate("window.pickgridTest.scanId()") == first.scan_id

    summary = page.text_content(f"{BANNER} summary")
    assert summary == f"4 changes to scan {first.scan_id} waiting"
    page.click(f"{BANNER} summary")  # the whole list
    waiting = _waiting_list(page)
    assert [w.split(" · ", 1)[1].split(" (tried")[0] for w in waiting] == [
        f"place label: place 1 pick label at ({products[5][0]:.0f}, {products[5][1]:.0f})",
        f"place label: place 1 pick label at ({products[10][0]:.0f}, {products[10][1]:.0f})",
        "undo place label: delete 1 label",
        f"redo place label: place 1 pick label at ({products[10][0]:.0f}, {products[10][1]:.0f})",
    ]
    target = (
        SCREENSHOT
        if os.environ.get("PICKGRID_UPDATE_SCREENSHOT") == "1"
        else tmp_path / "offline.png"
    )
    page.screenshot(path=str(target))

    server.start()  # the server is back: every change lands, in order, on the first scan
    page.wait_for_selector(BANNER, state="hidden", timeout=30_000)
    page.wait_for_selector(f".toast >> text=every change to scan {first.scan_id} is saved")
    lab.settle(timeout=30_000)
    on_server = sorted((round(x["u"]), round(x["v"])) for x in server_labels(live, first.scan_id))
    wanted = sorted((round(u), round(v)) for u, v in (products[0], products[5], products[10]))
    assert on_server == wanted
    assert sorted(x["id"] for x in server_labels(live, first.scan_id)) == sorted(
        x["id"] for x in page.evaluate("window.pickgridTest.labels()")
    )
    # nothing pressed offline ran later: the first scan is not submitted, the second untouched
    assert live.admin.get(f"/api/scans/{first.scan_id}").json()["status"] == "new"
    assert page.evaluate("window.pickgridTest.scanId()") == first.scan_id
    assert server_labels(live, second.scan_id) == []

    lab.press("Enter")  # online again: submit works
    page.wait_for_function(
        f"window.pickgridTest.scanId() === {second.scan_id} && window.pickgridTest.settled()",
        timeout=30_000,
    )
    assert server_labels(live, second.scan_id) == []


def test_a_create_whose_answer_was_lost_is_not_made_twice(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lost = {"count": 0}

    def lose_answer(route):
        if route.request.method != "POST":
            route.fallback()
            return
        response = route.fetch()  # the server makes the label ...
        if lost["count"] < 2:
            lost["count"] += 1
            route.abort()  # ... and its answer never reaches the page
        else:
            route.fulfill(response=response)

    page.route(f"**/api/scans/{tray.scan_id}/labels", lose_answer)
    u, v = map(float, tray.truth.products[0].pixel)
    lab.click_pixel(u, v)
    page.wait_for_function("() => window.pickgridTest.settled()", timeout=30_000)
    page.unroute(f"**/api/scans/{tray.scan_id}/labels")
    assert lost["count"] == 2
    labels = server_labels(live_server, tray.scan_id)
    assert len(labels) == 1, labels
    assert [x["id"] for x in page.evaluate("window.pickgridTest.labels()")] == [labels[0]["id"]]


def test_actions_queued_behind_a_submit_never_run_on_the_next_scan(live_server, browser):
    first = upload_tray(live_server)
    second = upload_tray(live_server, cell="cell-B")
    page = open_annotator(browser, live_server, live_server.labeller())
    assert page.evaluate("window.pickgridTest.scanId()") == first.scan_id
    lab = Labeller(page)
    products = [tuple(map(float, p.pixel)) for p in first.truth.products]
    lab.click_pixel(*products[0])
    lab.settle()
    held = []
    page.route("**/api/scans/*/submit", held.append)  # the submit waits for its answer ...
    lab.press("Enter")
    page.wait_for_function("Number(document.body.dataset.pending) > 0")
    while not held:
        page.wait_for_timeout(50)
    lab.click_pixel(*products[5])  # ... while the labeller goes on pressing and clicking
    lab.press("Tab")
    lab.press("+")
    held[0].continue_()
    page.wait_for_function(
        f"window.pickgridTest.scanId() === {second.scan_id} && window.pickgridTest.settled()",
        timeout=20_000,
    )
    page.unroute("**/api/scans/*/submit")
    assert server_labels(live_server, second.scan_id) == []
    assert page.evaluate("window.pickgridTest.labels()") == []
    assert len(server_labels(live_server, first.scan_id)) == 1
    page.wait_for_selector(f".toast >> text=made on scan {first.scan_id} not applied")
