"""In-hand registration on rendered scans: accuracy, featureless and half-turn prints, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from pickgrid.geometry import wrap_angle
from pickgrid.orient import OrientError, ViewsError, estimate_orientation
from pickgrid.sim.inhand import HARD


def _err_deg(a: float, b: float) -> float:
    return float(abs(np.rad2deg(wrap_angle(a - b))))


@pytest.mark.parametrize("yaw, seed", [(-2.8, 1), (-1.0, 2), (0.4, 3), (2.2, 4)])
def test_ours_recovers_the_yaw_of_a_labelled_can_confidently(labelled_can, yaw, seed):
    view, depth = labelled_can.inhand(yaw, seed=seed)
    res = estimate_orientation(
        labelled_can.model, view.rgb, depth, view.camera, view.T_world_gripper
    )
    assert res.object_yaw is not None and _err_deg(res.object_yaw, view.true_yaw) < 2.0
    assert res.confidence >= 0.5 and not res.symmetric


def test_ours_recovers_the_yaw_in_dim_blurred_tilted_views(labelled_can):
    for seed, yaw in enumerate((-1.5, 0.9, 3.0)):
        view, depth = labelled_can.inhand(yaw, seed=20 + seed, conditions=HARD)
        res = estimate_orientation(
            labelled_can.model, view.rgb, depth, view.camera, view.T_world_gripper
        )
        assert res.object_yaw is not None and _err_deg(res.object_yaw, view.true_yaw) < 3.0


def test_thesis_method_answers_in_the_same_convention(labelled_can):
    view, depth = labelled_can.inhand(1.1, seed=7)
    res = estimate_orientation(
        labelled_can.model, view.rgb, depth, view.camera, view.T_world_gripper, method="thesis"
    )
    assert res.method == "thesis" and res.matches == 50
    assert _err_deg(res.object_yaw, view.true_yaw) < 5.0


def test_featureless_can_gets_no_yaw_or_a_low_confidence(plain_can):
    for seed, yaw in enumerate((-2.0, 0.0, 1.7)):
        view, depth = plain_can.inhand(yaw, seed=30 + seed)
        out = estimate_orientation(
            plain_can.model, view.rgb, depth, view.camera, view.T_world_gripper
        ).to_dict()
        assert out["object_yaw"] is None or out["confidence"] < 0.5


def test_half_turn_print_is_reported_symmetric_with_both_yaws(half_turn_can):
    for seed, yaw in enumerate((-2.5, -0.3, 1.4)):
        view, depth = half_turn_can.inhand(yaw, seed=40 + seed)
        res = estimate_orientation(
            half_turn_can.model, view.rgb, depth, view.camera, view.T_world_gripper
        )
        assert res.symmetric and res.confidence < 0.5
        assert len(res.alternatives) == 2
        assert _err_deg(res.alternatives[0] + np.pi, res.alternatives[1]) < 1e-6
        assert min(_err_deg(a, view.true_yaw) for a in res.alternatives) < 3.0


def test_result_dict_follows_the_contract(labelled_can):
    view, depth = labelled_can.inhand(3.1, seed=8)
    out = estimate_orientation(
        labelled_can.model, view.rgb, depth, view.camera, view.T_world_gripper
    ).to_dict()
    assert {
        "object_yaw",
        "confidence",
        "inliers",
        "symmetric",
        "alternatives",
        "method",
    } <= out.keys()
    assert -np.pi < out["object_yaw"] <= np.pi and 0.0 <= out["confidence"] <= 1.0
    assert out["method"] == "ours" and isinstance(out["inliers"], int)


def test_unknown_method_raises_orient_error(labelled_can):
    view, depth = labelled_can.inhand(0.0, seed=9)
    with pytest.raises(OrientError, match="method"):
        estimate_orientation(
            labelled_can.model, view.rgb, depth, view.camera, view.T_world_gripper, method="icp"
        )


def test_non_rigid_gripper_pose_raises_views_error(labelled_can):
    view, depth = labelled_can.inhand(0.0, seed=9)
    bad = view.T_world_gripper.copy()
    bad[3] = [0.0, 0.0, 0.1, 1.0]
    with pytest.raises(ViewsError, match="not a rigid transform"):
        estimate_orientation(labelled_can.model, view.rgb, depth, view.camera, bad)


def test_something_that_is_not_a_model_raises_orient_error(labelled_can):
    view, depth = labelled_can.inhand(0.0, seed=9)
    with pytest.raises(OrientError, match="ObjectModel"):
        estimate_orientation(b"blob", view.rgb, depth, view.camera, view.T_world_gripper)


def test_zero_depth_is_treated_as_no_depth_like_nan(labelled_can):
    view, depth = labelled_can.inhand(-0.7, seed=10)
    zeros = np.nan_to_num(depth, nan=0.0)
    a = estimate_orientation(
        labelled_can.model, view.rgb, depth, view.camera, view.T_world_gripper, method="thesis"
    )
    b = estimate_orientation(
        labelled_can.model, view.rgb, zeros, view.camera, view.T_world_gripper, method="thesis"
    )
    assert a.object_yaw == b.object_yaw and a.inliers == b.inliers and a.keypoints == b.keypoints
