"""Segmentation of the held product (thesis 4.2.2) against the simulator's per-pixel ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from pickgrid.orient import SegmentationError, segment_held_product
from pickgrid.sim.inhand import HARD, SURFACES, Conditions, make_product, render_inhand_view


def _score(mask: np.ndarray, view, depth: np.ndarray) -> tuple[float, float]:
    held = (view.surfaces == SURFACES["held"]) & np.isfinite(depth)
    precision = (mask & held).sum() / max(mask.sum(), 1)
    recall = (mask & held).sum() / held.sum()
    return float(precision), float(recall)


@pytest.mark.parametrize("kind", ["cylinder", "box"])
@pytest.mark.parametrize("method, min_recall", [("thesis", 0.75), ("ours", 0.93)])
def test_segmentation_keeps_the_held_product_and_drops_gripper_wall_and_next_product(
    kind, method, min_recall
):
    product = make_product(kind, "label", seed=3)
    for seed in range(3):
        view = render_inhand_view(product, 0.7 * seed, seed=seed, conditions=HARD)
        depth = view.camera.depth_metres(view.depth_raw)
        seg = segment_held_product(
            depth, view.camera, view.T_world_gripper, product.size, method=method
        )
        precision, recall = _score(seg.mask, view, depth)
        assert precision >= 0.98, f"{method}: {precision:.3f} of the mask is not the held product"
        assert recall >= min_recall, f"{method}: only {recall:.3f} of the held product kept"
        for other in ("next_product", "cup", "gripper", "wall", "belt"):
            leaked = int((seg.mask & (view.surfaces == SURFACES[other])).sum())
            assert leaked < 30, f"{method}: {leaked} pixels of the {other} in the mask"


def test_thesis_cut_rows_bracket_the_product_between_tip_and_bottom():
    product = make_product("cylinder", "label", seed=3)
    view = render_inhand_view(
        product, 0.0, seed=1, conditions=Conditions(tilt_deg=0.0, grasp_offset=0.0)
    )
    depth = view.camera.depth_metres(view.depth_raw)
    seg = segment_held_product(
        depth, view.camera, view.T_world_gripper, product.size, method="thesis"
    )
    rows = np.nonzero(seg.mask.any(axis=1))[0]
    assert rows.min() >= seg.tip_row - 1 and rows.max() <= seg.bottom_row + 1
    gripper_rows = np.nonzero((view.surfaces == SURFACES["gripper"]).any(axis=1))[0]
    next_rows = np.nonzero((view.surfaces == SURFACES["next_product"]).any(axis=1))[0]
    assert gripper_rows.max() < seg.bottom_row and gripper_rows.min() < seg.tip_row
    assert next_rows.min() > seg.tip_row


def test_segmentation_box_is_the_bounding_box_of_the_mask():
    product = make_product("box", "label", seed=4)
    view = render_inhand_view(product, 1.0, seed=2)
    depth = view.camera.depth_metres(view.depth_raw)
    seg = segment_held_product(
        depth, view.camera, view.T_world_gripper, product.size, method="ours"
    )
    rows, cols = np.nonzero(seg.mask)
    assert seg.box == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)


def test_no_depth_near_the_gripper_raises_segmentation_error():
    product = make_product("cylinder", "label", seed=3)
    view = render_inhand_view(product, 0.0, seed=1)
    empty = np.full(view.depth_raw.shape, np.nan)
    for method in ("thesis", "ours"):
        with pytest.raises(SegmentationError, match="no held product"):
            segment_held_product(
                empty, view.camera, view.T_world_gripper, product.size, method=method
            )
