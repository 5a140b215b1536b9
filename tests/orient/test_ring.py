"""The ring view: the strip's column -> angle map and click <-> marker round trips."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from pickgrid.geometry import wrap_angle
from pickgrid.orient import ObjectModel, RingError, render_ring, ring_angle_at, ring_point_at
from pickgrid.orient.panorama import ScanCameras, ScanViews, model_panorama
from pickgrid.orient.ring import column_angle_map
from tests.orient.conftest import format1_bytes


@pytest.fixture(scope="module")
def ring(labelled_can):
    return render_ring(labelled_can.model)


def test_column_map_gives_each_crop_centre_its_face_azimuth():
    phi = wrap_angle(np.deg2rad(170.0) - np.deg2rad(30.0) * np.arange(12))
    angles = column_angle_map(phi, 100)
    centres = angles[np.arange(12) * 100 + 49] * 0.5 + angles[np.arange(12) * 100 + 50] * 0.5
    assert_allclose(wrap_angle(centres - phi), 0.0, atol=1e-9)
    assert np.all(np.diff(angles) < 0)
    assert abs(angles[0] - angles[-1]) == pytest.approx(2 * np.pi * (1 - 1 / 1200), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(angle=st.floats(-np.pi, np.pi, allow_nan=False), share=st.floats(0.05, 0.95))
def test_marker_for_an_angle_is_clicked_back_to_the_same_angle(ring, angle, share):
    x, y = ring_point_at(ring, angle, share)
    assert abs(wrap_angle(ring_angle_at(ring, x, y) - angle)) < 1e-6


def test_ring_angles_match_the_faces_that_looked_at_the_camera(labelled_can, ring):
    # the centre column of crop i shows face_azimuths[i]; on the ring it sits at that direction
    model = labelled_can.model
    for phi in model.face_azimuths:
        x, y = ring_point_at(ring, phi)
        assert abs(
            wrap_angle(np.arctan2(y - ring.centre[1], x - ring.centre[0]) - phi)
        ) < np.deg2rad(2)


def test_ring_is_large_and_encodes_as_png(ring):
    assert ring.image.shape == (1000, 1000, 3) and ring.r_outer - ring.r_inner > 200
    decoded = cv2.imdecode(np.frombuffer(ring.to_png(), np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == ring.image.shape


def test_ring_angle_accepts_the_model_directly(labelled_can, ring):
    x, y = ring_point_at(ring, 0.5)
    assert ring_angle_at(labelled_can.model, x, y) == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize("where", [(500, 500), (0, 0), (999, 500)])
def test_a_click_off_the_ring_raises_ring_error(ring, where):
    with pytest.raises(RingError, match="off the ring"):
        ring_angle_at(ring, *where)


def test_the_labelled_can_gets_a_panorama_ring_with_an_exact_linear_map(ring):
    assert ring.surface is not None and ring.surface.kind == "cylinder"
    step = np.diff(ring.column_angles)
    assert_allclose(step, ring.turn * 2 * np.pi / ring.strip_width, atol=1e-9)
    # image angle is the canonical azimuth: the marker for 0.3 rad sits at image angle 0.3 rad
    x, y = ring_point_at(ring, 0.3)
    assert np.arctan2(y - ring.centre[1], x - ring.centre[0]) == pytest.approx(0.3, abs=1e-9)


def test_a_featureless_can_gets_a_panorama_from_its_recorded_scan_cameras(plain_can):
    # nothing to match the crops back with, but the model keeps the cameras: no fit needed
    ring = render_ring(plain_can.model)
    assert ring.surface is not None and ring.surface.kind == "cylinder"
    assert ring.surface.half[0] == pytest.approx(0.033, abs=0.0015)
    for angle in np.linspace(-3.0, 3.0, 13):
        x, y = ring_point_at(ring, angle)
        assert ring_angle_at(ring, x, y) == pytest.approx(angle, abs=1e-6)


def test_an_old_model_without_scan_cameras_gets_them_fitted_and_the_same_ring(labelled_can, ring):
    old = ObjectModel.from_bytes(format1_bytes(labelled_can.model))
    assert isinstance(
        old.matcher("ring_panorama", lambda _: model_panorama(old)).cameras, ScanCameras
    )
    assert isinstance(
        labelled_can.model.matcher("ring_panorama", lambda _: None).cameras, ScanViews
    )
    fitted = render_ring(old)
    assert fitted.surface is not None and fitted.theta_start == ring.theta_start
    assert fitted.turn == ring.turn
    # the fit is near-exact on a well-printed can: the two rings draw the same picture
    diff = np.abs(fitted.image.astype(float) - ring.image.astype(float))
    assert np.median(diff) < 1.0 and np.mean(diff) < 1.0


def test_an_old_featureless_model_falls_back_to_the_concatenated_ring_and_still_round_trips(
    plain_can,
):
    ring = render_ring(ObjectModel.from_bytes(format1_bytes(plain_can.model)))
    assert ring.surface is None and ring.image.shape == (1000, 1000, 3)
    for angle in np.linspace(-3.0, 3.0, 13):
        x, y = ring_point_at(ring, angle)
        assert abs(wrap_angle(ring_angle_at(ring, x, y) - angle)) < 1e-6


@pytest.mark.parametrize("size", [0, 10, 1000.5, "big"])
def test_a_bad_ring_size_raises_ring_error(labelled_can, size):
    with pytest.raises(RingError, match="size"):
        render_ring(labelled_can.model, size=size)


def test_stored_poses_that_do_not_match_the_crops_are_not_trusted(labelled_can, caplog):
    model = labelled_can.model
    broken = replace(model, T_world_gripper=model.T_world_gripper[:3])
    with caplog.at_level("WARNING", logger="pickgrid.orient.panorama"):
        panorama = model_panorama(broken)
    assert "do not match" in caplog.text
    assert panorama is not None and isinstance(panorama.cameras, ScanCameras)
