"""Building, summarising and serialising the object model; bad object-scan input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from pickgrid.geometry import CameraModel
from pickgrid.orient import (
    ModelError,
    ObjectModel,
    OrientError,
    ViewsError,
    build_object_model,
    estimate_orientation,
    pair_views,
)
from tests.orient.conftest import format1_bytes


def test_model_summary_reports_views_keypoints_and_a_measured_size_close_to_the_stated(
    labelled_can,
):
    summary = labelled_can.model.summary()
    assert summary["views"] == 12
    assert summary["keypoints"] == sum(summary["keypoints_per_view"]) > 12 * 50
    assert summary["size_ok"] is True
    assert_allclose(summary["measured_size"], labelled_can.scan.product.size, atol=0.008)


def test_model_keypoints_lie_on_the_product_in_the_canonical_frame(labelled_can):
    model, scan = labelled_can.model, labelled_can.scan
    body = (model.points - scan.T_gripper_body[:3, 3]) @ scan.T_gripper_body[
        :3, :3
    ]  # canonical -> body
    radius = np.hypot(body[:, 0], body[:, 1])
    w, _, h = scan.product.size
    assert np.median(np.abs(radius - w / 2)) < 0.0015
    assert body[:, 2].min() > -0.004 and body[:, 2].max() < h + 0.004


def test_model_round_trips_through_bytes_and_answers_the_same(labelled_can):
    model = labelled_can.model
    loaded = ObjectModel.from_bytes(model.to_bytes())
    for name in ("points", "descriptors", "view_of", "crops", "face_azimuths", "centre_xy"):
        assert_array_equal(getattr(loaded, name), getattr(model, name))
    assert loaded.summary() == model.summary()
    view, depth = labelled_can.inhand(1.2, seed=5)
    a = estimate_orientation(model, view.rgb, depth, view.camera, view.T_world_gripper).to_dict()
    b = estimate_orientation(loaded, view.rgb, depth, view.camera, view.T_world_gripper).to_dict()
    # each model builds its own (approximate) FLANN index, so allow a match or two of difference
    assert abs(a["object_yaw"] - b["object_yaw"]) < np.deg2rad(0.5)
    assert abs(a["inliers"] - b["inliers"]) <= 3


def test_model_keeps_the_scan_camera_and_every_views_pose_through_bytes(labelled_can):
    model, scan = labelled_can.model, labelled_can.scan
    order = model.strip_order
    assert sorted(order.tolist()) == list(range(12))
    poses = np.stack([T for _, _, T in scan.views])
    loaded = ObjectModel.from_bytes(model.to_bytes())
    for m in (model, loaded):
        assert m.has_scan_geometry
        assert_array_equal(m.T_world_gripper, poses[order])  # strip order, like the crops
        assert_array_equal(m.camera.K, scan.camera.K)
        assert_array_equal(m.camera.T_world_camera, scan.camera.T_world_camera)
        assert_array_equal(m.camera.distortion, scan.camera.distortion)
        assert m.camera.depth_scale == scan.camera.depth_scale
        assert_array_equal(m.strip_order, order)
        x0, y0, x1, y1 = m.crop_box
        assert_array_equal(m.crops, np.stack([scan.views[j][0][y0:y1, x0:x1] for j in order]))


def test_a_lens_distortion_survives_the_round_trip(labelled_can):
    cam = labelled_can.scan.camera
    distorted = CameraModel(cam.K, 0.0005, cam.T_world_camera, np.array([-0.3, 0.1, 1e-3, 0, 0]))
    model = replace(labelled_can.model, camera=distorted)
    loaded = ObjectModel.from_bytes(model.to_bytes())
    assert_array_equal(loaded.camera.distortion, distorted.distortion)
    assert loaded.camera.depth_scale == 0.0005


def test_a_format_1_blob_from_before_the_scan_geometry_still_loads_and_answers_the_same(
    labelled_can,
):
    model = labelled_can.model
    old = ObjectModel.from_bytes(format1_bytes(model))
    assert not old.has_scan_geometry
    assert old.camera is None and old.T_world_gripper is None
    assert old.crop_box is None and old.strip_order is None
    for name in ("points", "descriptors", "view_of", "crops", "face_azimuths", "centre_xy"):
        assert_array_equal(getattr(old, name), getattr(model, name))
    assert old.summary() == model.summary()
    view, depth = labelled_can.inhand(-2.0, seed=6)
    a = estimate_orientation(model, view.rgb, depth, view.camera, view.T_world_gripper).to_dict()
    b = estimate_orientation(old, view.rgb, depth, view.camera, view.T_world_gripper).to_dict()
    assert abs(a["object_yaw"] - b["object_yaw"]) < np.deg2rad(0.5)
    # re-saved, it stays a model without scan geometry
    assert not ObjectModel.from_bytes(old.to_bytes()).has_scan_geometry


def test_a_blob_of_an_unknown_format_version_raises_model_error(labelled_can):
    blob = format1_bytes(labelled_can.model, version=9)
    with pytest.raises(ModelError, match="format 9"):
        ObjectModel.from_bytes(blob)


@pytest.mark.parametrize("blob", [b"", b"not a model", np.zeros(10).tobytes()])
def test_bytes_that_are_not_a_model_raise_model_error(blob):
    with pytest.raises(ModelError):
        ObjectModel.from_bytes(blob)


def test_progress_is_reported_after_every_view_and_at_the_end(labelled_can):
    calls = []
    views = labelled_can.views_m[:4]
    build_object_model(
        views,
        labelled_can.scan.camera,
        labelled_can.scan.product.size,
        progress=lambda d, t: calls.append((d, t)),
    )
    assert calls == [(1, 5), (2, 5), (3, 5), (4, 5), (5, 5)]


def test_no_views_raise_views_error(labelled_can):
    with pytest.raises(ViewsError, match="no views"):
        build_object_model([], labelled_can.scan.camera, (0.066, 0.066, 0.11))


def test_mismatched_view_counts_raise_views_error(labelled_can):
    rgbs = [v[0] for v in labelled_can.views_m]
    depths = [v[1] for v in labelled_can.views_m][:-1]
    poses = [v[2] for v in labelled_can.views_m]
    with pytest.raises(ViewsError, match="mismatched view counts: 12 rgb, 11 depth, 12 poses"):
        pair_views(rgbs, depths, poses)


def test_non_rigid_pose_raises_views_error_naming_the_view(labelled_can):
    views = labelled_can.views_m[:3]
    bad = views[1][2].copy()
    bad[:3, :3] *= 1.1
    views[1] = (views[1][0], views[1][1], bad)
    with pytest.raises(ViewsError, match="view 1: T_world_gripper: not a rigid transform"):
        build_object_model(views, labelled_can.scan.camera, (0.066, 0.066, 0.11))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda v: (v[0].astype(float), v[1], v[2]), "uint8"),
        (lambda v: (v[0], v[1][:-1], v[2]), "differ in size"),
        (lambda v: (v[0], np.zeros(v[1].shape, np.uint16), v[2]), "float image in metres"),
        (lambda v: (v[0], v[1]), "expected \\(rgb, depth_m, T_world_gripper\\)"),
    ],
)
def test_malformed_views_raise_views_error(labelled_can, change, message):
    views = labelled_can.views_m[:2]
    views[0] = change(views[0])
    with pytest.raises(ViewsError, match=message):
        build_object_model(views, labelled_can.scan.camera, (0.066, 0.066, 0.11))


def test_bad_product_size_raises_orient_error(labelled_can):
    with pytest.raises(OrientError, match="product_size"):
        build_object_model(labelled_can.views_m[:2], labelled_can.scan.camera, (0.066, -1.0, 0.11))
