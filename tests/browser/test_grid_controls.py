"""Every grid control, once by its key and once by its button, checked on the server's labels."""

from __future__ import annotations

import math

import pytest

from tests.browser.browser_support import (
    SETTLED,
    Labeller,
    image_angle,
    open_annotator,
    seed_and_wait,
    server_labels,
    upload_tray,
)

pytestmark = pytest.mark.browser


def _suggested(labels):
    return [x for x in labels if x["status"] == "suggested"]


def _mean(labels, key):
    return sum(x[key] for x in labels) / len(labels)


def _axis(labels, k):
    """Mean image angle (radians) and pixel length between index-neighbours along grid axis k."""
    by_index = {tuple(x["grid_index"]): x for x in labels if x["grid_index"]}
    steps = []
    for (i, j), x in by_index.items():
        y = by_index.get((i + 1, j) if k == 0 else (i, j + 1))
        if y:
            steps.append((y["u"] - x["u"], y["v"] - x["v"]))
    du = sum(s[0] for s in steps) / len(steps)
    dv = sum(s[1] for s in steps) / len(steps)
    return math.atan2(dv, du), math.hypot(du, dv)


def _turned(tray, before, after) -> float:
    """Mean change of the arrows' image angle between two states of the same labels (radians)."""
    old = {x["id"]: x for x in before}
    turns = [
        math.remainder(
            image_angle(tray.truth, x["u"], x["v"], x["yaw"])
            - image_angle(tray.truth, x["u"], x["v"], old[x["id"]]["yaw"]),
            math.tau,
        )
        for x in after
        if x["id"] in old
    ]
    return sum(turns) / len(turns)


def _save_template(live_server, page, act, typed: str | None) -> None:
    """Save the grid as a template: the name is asked for, prefilled; Enter accepts it (or `typed`)."""
    act("grid.save_template")
    page.wait_for_selector("#name-dialog:not([hidden])")
    offered = page.input_value("#name-dialog input")
    assert "cylinder" in offered and any(n in offered for n in ("3x4", "4x3")), offered
    if typed is not None:
        page.keyboard.type(typed)  # the prefilled name is selected: typing replaces it
    page.keyboard.press("Enter")
    page.wait_for_selector("#name-dialog", state="hidden")
    page.wait_for_function(SETTLED)
    newest = live_server.admin.get("/api/grids?latest=1").json()[0]
    assert newest["name"] == (typed if typed is not None else offered)


def _run_every_grid_control(live_server, page, tray, act, typed_name=None) -> None:
    """Drive each grid control through `act(action_id)` and check its effect on the server's labels."""
    labels = lambda: server_labels(live_server, tray.scan_id)  # noqa: E731
    selected = lambda: page.evaluate("window.pickgridTest.selection()")  # noqa: E731

    def step(action, check):
        before = labels()
        act(action)
        page.wait_for_function(SETTLED)
        after = labels()
        assert check(before, after), (
            f"{action} had no effect: {_suggested(before)[:2]} -> {_suggested(after)[:2]}"
        )

    s = _suggested
    step("grid.suggest", lambda b, a: len(s(a)) >= 9)
    step("grid.up", lambda b, a: _mean(s(a), "v") < _mean(s(b), "v") - 3)
    step("grid.down", lambda b, a: _mean(s(a), "v") > _mean(s(b), "v") + 3)
    step("grid.left", lambda b, a: _mean(s(a), "u") < _mean(s(b), "u") - 3)
    step("grid.right", lambda b, a: _mean(s(a), "u") > _mean(s(b), "u") + 3)
    step("grid.rotate_cw", lambda b, a: _axis(s(a), 0)[0] > _axis(s(b), 0)[0] + 0.02)
    step("grid.rotate_ccw", lambda b, a: _axis(s(a), 0)[0] < _axis(s(b), 0)[0] - 0.02)
    # turning suggestions is seen on screen: clockwise = a larger image angle (v points down)
    step(
        "grid.yaw_cw",
        lambda b, a: _turned(tray, s(b), s(a)) == pytest.approx(math.radians(15), abs=0.01),
    )
    step(
        "grid.yaw_ccw",
        lambda b, a: _turned(tray, s(b), s(a)) == pytest.approx(-math.radians(15), abs=0.01),
    )
    step("grid.grow_1", lambda b, a: _axis(s(a), 0)[1] > _axis(s(b), 0)[1] + 1)
    step("grid.shrink_1", lambda b, a: _axis(s(a), 0)[1] < _axis(s(b), 0)[1] - 1)
    step("grid.grow_2", lambda b, a: _axis(s(a), 1)[1] > _axis(s(b), 1)[1] + 1)
    step("grid.shrink_2", lambda b, a: _axis(s(a), 1)[1] < _axis(s(b), 1)[1] - 1)
    step("grid.add_col", lambda b, a: len(s(a)) > len(s(b)))
    step("grid.remove_col", lambda b, a: len(s(a)) < len(s(b)))
    step("grid.add_row", lambda b, a: len(s(a)) > len(s(b)))
    step("grid.remove_row", lambda b, a: len(s(a)) < len(s(b)))
    act("grid.next")
    first = selected()
    act("grid.next")
    assert selected() != first and len(selected()) == 1
    act("grid.prev")
    assert selected() == first
    step("grid.accept", lambda b, a: {x["id"]: x["status"] for x in a}[first[0]] == "accepted")
    act("grid.next")
    (victim,) = selected()
    step("grid.reject", lambda b, a: {x["id"]: x["status"] for x in a}[victim] == "rejected")
    _save_template(live_server, page, act, typed_name)
    saved = len(s(labels()))  # the template holds this grid: the same cells come back
    step("grid.clear", lambda b, a: s(b) and not s(a))
    step("grid.load_template", lambda b, a: abs(len(s(a)) - saved) <= 1 and len(s(a)) >= 4)
    step("grid.reject_all", lambda b, a: s(b) and not s(a))
    rejected = lambda labels: {x["id"] for x in labels if x["status"] == "rejected"} - {victim}  # noqa: E731
    step("edit.undo", lambda b, a: s(a) and {x["id"] for x in s(a)} == rejected(b))
    step(
        "grid.accept_all",
        lambda b, a: s(b) and not s(a) and all(x["status"] != "suggested" for x in a),
    )
    step("grid.mode", lambda b, a: page.evaluate("window.pickgridTest.grid().enabled") is False)


def test_every_grid_control_works_by_key(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    keymap = page.evaluate("window.pickgridTest.keymap()")
    playwright_key = {"Ctrl+z": "Control+z"}
    _run_every_grid_control(
        live_server,
        page,
        tray,
        lambda action: lab.press(playwright_key.get(keymap[action], keymap[action])),
    )


def test_every_grid_control_works_by_button(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    _run_every_grid_control(
        live_server,
        page,
        tray,
        lambda action: lab.click(f'#toolbar [data-action="{action}"]'),
        typed_name="tray of cans",
    )


def test_loading_the_last_template_prefers_the_one_saved_for_the_scans_product(
    live_server, browser
):
    token = live_server.labeller()
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, token, tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    _save_template(live_server, page, lambda _action: lab.press("t"), typed=None)
    mine = live_server.admin.get("/api/grids?latest=1").json()[0]
    assert mine["product_id"] == tray.product_id and mine["grid"]["counts"] in ([3, 4], [4, 3])

    # someone saves a one-cell grid for another product afterwards: the newest template overall
    other = upload_tray(live_server, cell="cell-B")
    one_cell = {**mine["grid"], "counts": [1, 1]}
    body = {"name": "other product", "scan_id": other.scan_id, "grid": one_cell}
    assert live_server.admin.post("/api/grids", json=body).status_code == 201
    assert live_server.admin.get("/api/grids?latest=1").json()[0]["name"] == "other product"

    again = upload_tray(live_server, product_id=tray.product_id)
    page = open_annotator(browser, live_server, token, again.scan_id)
    lab = Labeller(page)
    lab.press("T")  # one key: this product's grid comes back
    page.wait_for_function("Number(document.body.dataset.suggested) > 0", timeout=30_000)
    lab.settle()
    assert len(_suggested(server_labels(live_server, again.scan_id))) == 12
