"""The labeller benchmark (benchmarks/labeller.py) kept from rotting: its counting of clicks, drags
and keys in the real UI, its fixes, and its judging against the simulator's truth. No timing is
asserted here (KLM seconds are computed from the counts, not measured)."""

from __future__ import annotations

import numpy as np
import pytest
from benchmarks.labeller import (
    KLM_CLICK,
    KLM_K,
    KLM_M,
    TOLERANCE_M,
    Annotator,
    Session,
    assess,
    fix_until_right,
    judge_accepted,
    run_condition,
    tray_sequence,
    upload,
)


@pytest.fixture(scope="module")
def trays():
    return tray_sequence(3, seed=0)  # a tray each of cans, soap bars and boxes


def pixel(scan, world_xy) -> tuple[float, float]:
    uv = scan.camera.project_world(np.array([[*world_xy, scan.spec.height]]))[0]
    return float(uv[0]), float(uv[1])


def truth_labels(scan) -> list[dict]:
    return [
        {"id": k, "u": p.pixel[0], "v": p.pixel[1], "status": "accepted", "kind": "pick"}
        for k, p in enumerate(scan.products)
    ]


def test_assess_plans_an_add_a_removal_and_a_move(trays):
    scan = trays[0].scan
    labels = truth_labels(scan)
    off = scan.products[1].centre_world[:2] + [0.03, 0.0]  # 3 cm off: moved onto its product
    labels[1] |= dict(zip(("u", "v"), pixel(scan, off), strict=True))
    labels[2]["status"] = "rejected"  # a rejected label counts for nothing: add one
    far = pixel(scan, scan.products[0].centre_world[:2] + [0.0, -0.3])  # nowhere near a product
    labels.append({"id": 99, "u": far[0], "v": far[1], "status": "suggested", "kind": "pick"})

    fixes, summary = assess(scan, labels)

    assert [f.kind for f in fixes] == ["add", "remove", "move"]
    assert fixes[1].label_id == 99 and fixes[1].status == "suggested"
    assert fixes[2].label_id == 1 and np.allclose(fixes[2].to, scan.products[1].pixel)
    assert summary == {"right": 10, "wrong": 2, "missing": 1, "worst_mm": pytest.approx(30, 0.1)}
    assert judge_accepted(scan, truth_labels(scan)) == (True, pytest.approx(0, abs=1e-6))
    assert judge_accepted(scan, labels)[0] is False


@pytest.mark.browser
def test_hand_trays_cost_one_click_per_product_and_enter(fresh_server, browser, trays):
    results = run_condition(browser, fresh_server, "hand", trays)

    for r, plan in zip(results, trays, strict=True):
        n = len(plan.scan.products)
        assert (r.labels, r.clicks, r.drags, r.keys, r.actions) == (n, n, 0, 1, n + 1), r.log
        assert r.mental == n + 1  # one per product located, one before Enter
        assert r.klm_seconds == pytest.approx(n * (KLM_M + KLM_CLICK) + KLM_M + KLM_K, abs=0.01)
        assert r.ok and r.worst_mm < 1000 * TOLERANCE_M, r  # judged on the server's labels
        assert r.page_errors == []


@pytest.mark.browser
def test_wrong_labels_are_fixed_in_the_ui_by_a_drag_and_a_delete(fresh_server, browser, trays):
    """A label 3 cm off its product and one on the table: one drag, one click and `Delete`."""
    plan = trays[2]
    scan = plan.scan
    session = Session(browser, fresh_server, "hand")
    try:
        scan_id = upload(fresh_server, plan, session.product_for(plan))
        session.open(scan_id)
        session.page.evaluate("window.pickgridTest.dispatch('grid.mode')")  # grid off
        lab = Annotator(session.page)
        lab.settle()
        lab.click(*pixel(scan, scan.products[0].centre_world[:2] + [0.0, 0.03]))
        for p in scan.products[1:]:
            lab.click(float(p.pixel[0]), float(p.pixel[1]))
        lab.click(*pixel(scan, scan.products[0].centre_world[:2] + [-0.3, 0.0]))
        placed = lab.effort.clicks

        fix_until_right(lab, scan)

        e = lab.effort
        assert (e.fixes, e.drags, e.clicks - placed, e.keys) == (2, 1, 1, 1), e.log
        assert "key(Delete)" in e.log
        assert judge_accepted(scan, lab.labels())[0]
        lab.press("Enter")
        session.page.wait_for_function("window.pickgridTest.scanId() === null")
        labels = fresh_server.admin.get(f"/api/scans/{scan_id}/labels").json()
        ok, worst = judge_accepted(scan, labels)
        assert ok and worst < TOLERANCE_M
    finally:
        session.close()


@pytest.mark.browser
def test_a_repeat_tray_takes_review_a_and_enter(fresh_server, browser):
    """Suggestions on arrival: the first tray of cans with the grid tool (3 seeds, `a`, Enter),
    the second (hex-packed, turned, shifted, products missing) offered whole on arrival."""
    first, repeat = run_condition(
        browser, fresh_server, "arrival", tray_sequence(2, seed=0, products=("cans",))
    )

    assert first.arrival["status"] == "none" and (first.clicks, first.keys) == (3, 2), first.log
    assert repeat.arrival["status"] == "ready" and repeat.arrival["offers"] >= repeat.labels
    assert repeat.log == ["M(review suggestions)", "key(a)", "M(submit)", "key(Enter)"]
    assert (repeat.actions, repeat.mental) == (2, 2)
    assert repeat.klm_seconds == pytest.approx(2 * (KLM_M + KLM_K), abs=0.01)
    assert first.ok and repeat.ok, (first, repeat)
    assert first.page_errors == repeat.page_errors == []
