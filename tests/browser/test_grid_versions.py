"""One grid, two browsers: the scan's versioned copy of the grid is the only one. What one browser
edited is what the other carries on from; a write from a browser that missed an edit gets 409 and
that browser takes the newer grid over (with its suggestions) instead of overwriting it."""

from __future__ import annotations

import numpy as np
import pytest

from tests.browser.browser_support import (
    SHOWN_AND_SETTLED,
    Labeller,
    open_annotator,
    seed_and_wait,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

MOVE_M = 0.005  # metres per arrow-key press (frontend/js/gridtool.js)


def _server_grid(server, scan_id: int) -> tuple[int, np.ndarray]:
    """The scan's grid_version and its grid's origin (metres, world frame)."""
    scan = server.admin.get(f"/api/scans/{scan_id}").json()
    return scan["grid_version"], np.array(scan["grid_state"]["grid"]["origin"])


def _page_grid(page) -> tuple[int, np.ndarray]:
    grid = page.evaluate("window.pickgridTest.grid()")
    return grid["version"], np.array(grid["grid"]["origin"])


def _suggested(labels: list[dict]) -> dict[int, tuple[float, float]]:
    return {
        x["id"]: (round(x["u"], 3), round(x["v"], 3)) for x in labels if x["status"] == "suggested"
    }


def _press_expecting(page, key: str, status: int, scan_id: int) -> None:
    """Press `key` (one grid edit) and check the status of the grid write it makes."""
    is_grid_write = lambda r: (  # noqa: E731
        r.request.method == "PUT" and r.url.endswith(f"/api/scans/{scan_id}/grid")
    )
    with page.expect_response(is_grid_write) as response:
        Labeller(page).press(key)
    assert response.value.status == status
    Labeller(page).settle()


def _page_errors(page) -> list[str]:
    """Script errors of the page (the browser also logs each 409 answer, which is expected here)."""
    return [e for e in page.js_errors if "status of 409" not in e]


def test_a_grid_edited_in_one_browser_is_what_the_other_continues_from(live_server, browser):
    tray = upload_tray(live_server)
    token = live_server.labeller()  # one labeller, two browsers (a labeller's lease is per person)
    a = open_annotator(browser, live_server, token, tray.scan_id)
    seed_and_wait(Labeller(a), tray)
    seeded, seeded_origin = _server_grid(live_server, tray.scan_id)
    assert seeded >= 1

    b = open_annotator(browser, live_server, token, tray.scan_id)  # a context of its own
    assert _page_grid(b)[0] == seeded

    _press_expecting(a, "ArrowDown", 200, tray.scan_id)  # A moves the grid: version seeded + 1
    moved, moved_origin = _server_grid(live_server, tray.scan_id)
    assert moved == seeded + 1
    assert np.linalg.norm(moved_origin - seeded_origin) == pytest.approx(MOVE_M, rel=0.05)
    after_a = server_labels(live_server, tray.scan_id)

    # B still holds the grid before A's edit: its edit is refused, B takes A's grid over
    _press_expecting(b, "ArrowRight", 409, tray.scan_id)
    b.wait_for_selector(".toast:has-text('changed in another browser')")
    assert _server_grid(live_server, tray.scan_id)[0] == moved  # nothing of B's stale edit landed
    assert server_labels(live_server, tray.scan_id) == after_a
    version, origin = _page_grid(b)
    assert version == moved and np.allclose(origin, moved_origin)
    assert _suggested(b.evaluate("window.pickgridTest.labels()")) == _suggested(after_a)

    # ... and carries on from it: B's next edit lands on A's grid
    _press_expecting(b, "ArrowRight", 200, tray.scan_id)
    carried, carried_origin = _server_grid(live_server, tray.scan_id)
    assert carried == moved + 1
    assert np.linalg.norm(carried_origin - moved_origin) == pytest.approx(MOVE_M, rel=0.05)
    after_b = server_labels(live_server, tray.scan_id)
    mean_u = lambda labels: np.mean([uv[0] for uv in _suggested(labels).values()])  # noqa: E731
    assert mean_u(after_b) > mean_u(after_a) + 1.0  # pixels: moved right from where A left it

    # now A is the one that missed an edit: the same happens the other way round
    _press_expecting(a, "ArrowUp", 409, tray.scan_id)
    version, origin = _page_grid(a)
    assert version == carried and np.allclose(origin, carried_origin)
    assert server_labels(live_server, tray.scan_id) == after_b
    assert _page_errors(a) == [] and _page_errors(b) == []


def test_a_stale_browser_copy_of_the_grid_never_comes_back(live_server, browser):
    tray = upload_tray(live_server)
    token = live_server.labeller()
    page = open_annotator(browser, live_server, token, tray.scan_id)
    seed_and_wait(Labeller(page), tray)
    version, origin = _server_grid(live_server, tray.scan_id)
    # what an earlier version of the page kept in this browser: another grid, long out of date
    stale = {"grid": {"origin": [9, 9, 9], "counts": [1, 1]}, "suggestions": [], "yawOffset": 0}
    key = f"pickgrid.grid.{tray.scan_id}"
    page.evaluate("([k, v]) => localStorage.setItem(k, JSON.stringify(v))", [key, stale])
    page.reload()
    page.wait_for_function(SHOWN_AND_SETTLED, timeout=20_000)
    shown_version, shown_origin = _page_grid(page)
    assert shown_version == version and np.allclose(shown_origin, origin)
    assert page.evaluate("document.body.dataset.grid") in ("4x3", "3x4")
    assert page.evaluate("(k) => localStorage.getItem(k)", key) is None
