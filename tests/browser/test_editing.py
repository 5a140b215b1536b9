"""Editing labels on the canvas: delete, box and lasso groups, undo/redo, yaw by dragging."""

from __future__ import annotations

import math

import pytest

from tests.browser.browser_support import (
    Labeller,
    bottom_row_v,
    image_angle,
    match_to_truth,
    open_annotator,
    pixel_of,
    seed_and_wait,
    server_labels,
    upload_tray,
    world_yaw_of_drag,
)

pytestmark = pytest.mark.browser


def test_one_suggestion_is_deleted_by_clicking_it_and_pressing_delete(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    before = server_labels(live_server, tray.scan_id)
    target = [
        label
        for label in before
        if label["status"] == "suggested" and label["grid_index"] == [2, 3]
    ]
    if (
        not target
    ):  # the grid's own index order may differ: take the suggestion farthest from the seeds
        target = sorted(
            (label for label in before if label["status"] == "suggested"),
            key=lambda x: -(x["u"] + x["v"]),
        )
    victim = target[0]

    lab.click_pixel(victim["u"], victim["v"])
    lab.press("Delete")
    lab.settle()

    after = server_labels(live_server, tray.scan_id)
    assert lab.actions == 3 + 2
    assert victim["id"] not in {label["id"] for label in after}
    assert len(after) == len(before) - 1


def test_a_box_selected_group_moves_turns_and_is_rejected_together(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    before = {label["id"]: label for label in server_labels(live_server, tray.scan_id)}
    bottom = bottom_row_v(before)
    row = sorted((x for x in before.values() if abs(x["v"] - bottom) < 20), key=lambda x: x["u"])
    assert len(row) == 4, row
    pad = 25
    lab.drag_pixels(
        (row[0]["u"] - pad, row[0]["v"] - pad), (row[-1]["u"] + pad, row[-1]["v"] + pad), ("Shift",)
    )
    page.wait_for_function("window.pickgridTest.selection().length === 4")
    lab.drag_pixels((row[1]["u"], row[1]["v"]), (row[1]["u"] + 30, row[1]["v"] + 12))
    lab.settle()

    after = {label["id"]: label for label in server_labels(live_server, tray.scan_id)}
    moved = {label["id"] for label in row}
    for label_id, label in after.items():
        du = label["u"] - before[label_id]["u"]
        dv = label["v"] - before[label_id]["v"]
        if label_id in moved:
            assert du == pytest.approx(30, abs=2) and dv == pytest.approx(12, abs=2), (
                label,
                before[label_id],
            )
        else:
            assert du == pytest.approx(0, abs=1e-6) and dv == pytest.approx(0, abs=1e-6)

    lab.press(".")  # turn the group clockwise on screen
    lab.press("x")  # and reject it
    lab.settle()
    turned = {label["id"]: label for label in server_labels(live_server, tray.scan_id)}
    for label_id, label in turned.items():
        was = after[label_id]
        turn = math.remainder(
            image_angle(tray.truth, label["u"], label["v"], label["yaw"])
            - image_angle(tray.truth, was["u"], was["v"], was["yaw"]),
            math.tau,
        )
        if label_id in moved:
            assert (
                turn == pytest.approx(math.radians(15), abs=0.01) and label["status"] == "rejected"
            )
        else:
            assert label["yaw"] == was["yaw"] and label["status"] == was["status"]


def test_a_lasso_selects_an_irregular_group_and_delete_removes_it_together(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    before = server_labels(live_server, tray.scan_id)
    # an L around cells (2, 2), (2, 3) and (1, 3): the top-right corner of the tray, not (1, 2)
    c = {cell: pixel_of(tray, cell) for cell in [(2, 2), (2, 3), (1, 3), (1, 2)]}
    pitch = abs(c[(2, 3)][0] - c[(2, 2)][0])
    h = pitch / 2
    (u22, v22), (u23, _), (_, v13) = c[(2, 2)], c[(2, 3)], c[(1, 3)]
    outline = [
        (u22 - h, v22 - h),
        (u23 + h, v22 - h),
        (u23 + h, v13 + h),
        (u23 - h, v13 + h),
        (u23 - h, v22 + h),
        (u22 - h, v22 + h),
    ]
    lab.lasso_pixels(outline)
    page.wait_for_function("window.pickgridTest.selection().length === 3")
    lab.press("Backspace")
    lab.settle()
    after = server_labels(live_server, tray.scan_id)
    assert len(after) == len(before) - 3
    gone = [x for x in before if x["id"] not in {y["id"] for y in after}]
    assert sorted(match_to_truth(tray.truth, gone)) == [(1, 3), (2, 2), (2, 3)]


def test_undo_removes_a_new_label_on_the_server_and_redo_brings_it_back(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    lab.click_pixel(*pixel_of(tray, (0, 0)))
    lab.settle()
    assert len(server_labels(live_server, tray.scan_id)) == 1
    lab.press("Control+z")
    lab.settle()
    assert server_labels(live_server, tray.scan_id) == []
    lab.press("Control+y")
    lab.settle()
    (label,) = server_labels(live_server, tray.scan_id)
    assert label["u"] == pytest.approx(pixel_of(tray, (0, 0))[0], abs=1.0)


def test_drag_from_a_new_label_sets_its_yaw(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    u, v = pixel_of(tray, (0, 0))
    lab.drag_pixels((u, v), (u, v + 30))  # straight down the image
    lab.settle()
    (label,) = server_labels(live_server, tray.scan_id)
    # yaw is the world angle about z of the dragged direction (the robot's wrist yaw)
    expected = world_yaw_of_drag(tray.truth, (u, v), (u, v + 30))
    assert math.remainder(label["yaw"] - expected, math.tau) == pytest.approx(0, abs=0.02)
    assert (
        abs(image_angle(tray.truth, u, v, label["yaw"]) - math.pi / 2) < 0.02
    )  # and it looks like the drag
    assert (label["u"], label["v"]) == pytest.approx((u, v), abs=1.0)


def _suggested_yaws(server, scan_id) -> dict[tuple[int, int], float]:
    return {
        tuple(x["grid_index"]): x["yaw"]
        for x in server_labels(server, scan_id)
        if x["status"] == "suggested" and x["grid_index"]
    }


def _yaw_change(before: dict, after: dict) -> list[float]:
    """Yaw change (radians) of every grid cell present in both states."""
    return [math.remainder(after[k] - before[k], math.tau) for k in before.keys() & after.keys()]


def test_undo_of_turning_the_suggestions_also_undoes_it_for_later_grid_edits(live_server, browser):
    tray = upload_tray(live_server)
    page = open_annotator(browser, live_server, live_server.labeller(), tray.scan_id)
    lab = Labeller(page)
    seed_and_wait(lab, tray)
    start = _suggested_yaws(live_server, tray.scan_id)
    lab.press("o")  # turn every suggestion by 15 degrees
    lab.settle()
    turned = _suggested_yaws(live_server, tray.scan_id)
    changes = _yaw_change(start, turned)
    assert changes and all(abs(abs(d) - math.radians(15)) < 0.01 for d in changes), changes

    lab.press("Control+z")  # the turn is undone ...
    lab.press("Control+y")  # ... and redone: later grid edits keep it
    lab.press("ArrowUp")
    lab.settle()
    changes = _yaw_change(turned, _suggested_yaws(live_server, tray.scan_id))
    assert changes and max(abs(d) for d in changes) < 0.01, changes

    lab.press("Control+z")  # the move
    lab.press("Control+z")  # the turn: later grid edits no longer turn the suggestions
    lab.press("ArrowDown")
    lab.settle()
    changes = _yaw_change(start, _suggested_yaws(live_server, tray.scan_id))
    assert changes and max(abs(d) for d in changes) < 0.01, changes
