"""Auto-orientation from the labeller's side: the ring view opens on demand (never by itself), the
chosen face is shown (on the ring and in the side panel) and chosen or changed with one key, one
click and Enter; switched off, nothing about orientation gets in the way."""

from __future__ import annotations

import math

import pytest

from tests.browser.browser_support import (
    SEED_CELLS,
    SHOWN_AND_SETTLED,
    Labeller,
    modelled_product,
    open_annotator,
    pixel_of,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser

RING_LOADED = "document.querySelector('#ring img.ring').naturalWidth > 0"


def _rotation(server, product_id: int) -> float | None:
    return server.admin.get(f"/api/products/{product_id}").json()["requested_rotation"]


def _click_ring(lab: Labeller, fx: float, fy: float) -> dict:
    """Click the ring image at a share (fx, fy) of its size; returns the client point clicked."""
    box = lab.page.locator("#ring img.ring").bounding_box()
    point = {"x": box["x"] + box["width"] * fx, "y": box["y"] + box["height"] * fy}
    lab.page.mouse.click(point["x"], point["y"])
    lab._count(f"click ring ({fx}, {fy})")
    return point


def _centre(page, selector: str) -> tuple[float, float]:
    box = page.locator(selector).bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def test_the_face_is_chosen_and_changed_with_one_key_one_click_and_enter(live_server, browser):
    product_id = modelled_product(live_server)
    tray = upload_tray(live_server, product_id=product_id)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)

    # no face chosen yet: the panel says so, the tray stays in view until the labeller asks
    page.wait_for_selector("#face:not([hidden])")
    assert page.locator("#ring").is_hidden()
    lab.press("f")
    page.wait_for_function(RING_LOADED)
    _click_ring(lab, 0.5, 0.1)
    lab.press("Enter")  # confirms the previewed side
    page.wait_for_selector("#ring", state="hidden")  # chosen, and the view closed
    first = _rotation(live_server, product_id)
    assert first is not None
    page.wait_for_selector("#face:not([hidden]) .face-dot:not([hidden])")
    assert f"{round(math.degrees(first)):d}°" in page.text_content("#face .face-text")

    # change it: one key, one click on the other side of the ring
    lab.press("f")
    page.wait_for_function(RING_LOADED)
    clicked = _click_ring(lab, 0.5, 0.9)
    lab.press("Enter")
    page.wait_for_selector("#ring", state="hidden")
    second = _rotation(live_server, product_id)
    assert abs(math.remainder(second - first, math.tau)) > math.radians(90)
    assert lab.actions == 6
    assert f"{round(math.degrees(second)):d}°" in page.text_content("#face .face-text")

    # the ring marks the chosen face (the server's marker, on the ray through the click), also after a
    # reload
    page.reload()
    page.wait_for_function(SHOWN_AND_SETTLED)
    page.wait_for_selector("#face .face-dot:not([hidden])")
    assert page.locator("#ring").is_hidden()
    lab.press("f")
    page.wait_for_selector("#ring .ring-marker:not([hidden])")
    x, y = _centre(page, "#ring .ring-marker")
    cx, cy = _centre(page, "#ring img.ring")
    ray = math.atan2(clicked["y"] - cy, clicked["x"] - cx)
    assert abs(math.remainder(math.atan2(y - cy, x - cx) - ray, math.tau)) < math.radians(3)
    lab.press("Escape")
    page.wait_for_selector("#ring", state="hidden")
    assert _rotation(live_server, product_id) == pytest.approx(second)
    assert page.js_errors == []


def test_with_auto_orientation_off_nothing_about_orientation_gets_in_the_way(live_server, browser):
    product_id = modelled_product(live_server)
    tray = upload_tray(live_server, product_id=product_id)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    tools: list[dict] = []
    page.on(
        "request",
        lambda r: (
            tools.append(r.post_data_json)
            if r.url.endswith("/events") and r.method == "POST"
            else None
        ),
    )
    lab = Labeller(page)
    page.wait_for_selector("#face:not([hidden])")  # asks for a face in the panel, not in the way
    assert page.locator("#ring").is_hidden()
    lab.press("A")  # auto-orientation off
    page.wait_for_selector("#face", state="hidden")
    for cell in SEED_CELLS:  # the canvas takes clicks at once: labels and grid as usual
        lab.click_pixel(*pixel_of(tray, cell))
    page.wait_for_function("Number(document.body.dataset.suggested) > 0", timeout=30_000)
    lab.settle()

    page.reload()  # the choice is kept: no ring view offered, no face indicator
    page.wait_for_function(SHOWN_AND_SETTLED)
    page.wait_for_timeout(300)
    assert page.locator("#ring").is_hidden() and page.locator("#face").is_hidden()
    assert tools[0] == {"type": "tools", "tools": {"grid": True, "orient": False}}
    assert tools[-1] == {"type": "shown", "tools": {"grid": True, "orient": False}}
    assert _rotation(live_server, product_id) is None
    manual = [x for x in server_labels(live_server, tray.scan_id) if x["source"] == "manual"]
    assert len(manual) == 3
    assert page.js_errors == []


def test_a_face_chosen_by_another_labeller_shows_up_live(live_server, browser):
    product_id = modelled_product(live_server)
    tray = upload_tray(live_server, product_id=product_id)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    page.wait_for_selector("#face:not([hidden])")  # this labeller leaves the face to someone else

    chosen = live_server.admin.put(f"/api/products/{product_id}/face", json={"angle": 1.0}).json()
    assert chosen["ring_marker"] is not None  # the server marks the face for every browser
    page.wait_for_function(
        "document.querySelector('#face .face-text')?.textContent.includes('57°')"
    )
    page.wait_for_selector("#face .face-dot:not([hidden])")
