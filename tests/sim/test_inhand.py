"""The in-hand simulator: poses, ground truth, depth consistency and the special prints."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from pickgrid.geometry import is_rigid, transform_points, wrap_angle, yaw_of
from pickgrid.sim.inhand import (
    SURFACES,
    Conditions,
    SimError,
    make_product,
    render_inhand_view,
    render_object_scan,
)


def test_object_scan_turns_the_wrist_in_equal_steps_with_rigid_poses():
    scan = render_object_scan(make_product("box", "label", seed=1), n_views=8, seed=2)
    assert len(scan.views) == 8
    yaws = [yaw_of(T[:3, :3]) for _, _, T in scan.views]
    assert_allclose(wrap_angle(np.diff(yaws)), 2 * np.pi / 8, atol=1e-9)
    for rgb, depth, T in scan.views:
        assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
        assert depth.shape == (480, 640) and depth.dtype == np.uint16
        assert is_rigid(T) and T[2, 2] == pytest.approx(-1.0)  # gripper z points down


def test_inhand_view_holds_the_product_at_the_true_yaw_relative_to_the_scan():
    product = make_product("cylinder", "label", seed=1)
    scan = render_object_scan(product, 4, seed=3)
    view = render_inhand_view(
        product,
        2.5,
        seed=4,
        conditions=Conditions(tilt_deg=0.0),
        T_gripper_body_scan=scan.T_gripper_body,
    )
    R_rel = view.T_gripper_body[:3, :3] @ scan.T_gripper_body[:3, :3].T
    assert yaw_of(R_rel) == pytest.approx(2.5, abs=1e-9) and view.true_yaw == pytest.approx(2.5)
    assert np.linalg.norm(
        view.T_gripper_body[:2, 3] - (R_rel @ scan.T_gripper_body[:3, 3])[:2]
    ) <= 0.004 * np.sqrt(2)


def test_depth_of_the_held_product_matches_its_pose():
    product = make_product("cylinder", "label", seed=1)
    view = render_inhand_view(
        product, 0.3, seed=5, conditions=Conditions(depth_noise=0.0, dropout=0.0)
    )
    cam = view.camera
    # the point of the can's side facing the camera, half-way down
    T_world_body = view.T_world_gripper @ view.T_gripper_body
    axis_mid = transform_points(T_world_body, np.array([[0.0, 0.0, product.size[2] / 2]]))[0]
    facing = axis_mid - np.array([0.0, product.size[0] / 2, 0.0])  # camera looks along world +y
    u, v = np.round(cam.project_world(facing[None])[0]).astype(int)
    assert view.surfaces[v, u] == SURFACES["held"]
    z_expected = transform_points(cam.T_camera_world, facing[None])[0, 2]
    assert view.depth_raw[v, u] * cam.depth_scale == pytest.approx(z_expected, abs=0.0015)


def test_scene_shows_gripper_wall_belt_and_the_next_product():
    view = render_inhand_view(make_product("box", "label", seed=2), 0.0, seed=1)
    present = set(np.unique(view.surfaces).tolist())
    assert {SURFACES[k] for k in ("held", "next_product", "gripper", "wall", "belt")} <= present


def test_half_turn_print_repeats_exactly_every_half_turn():
    tex = make_product("cylinder", "half_turn", seed=3).texture
    half = tex.shape[1] // 2
    assert_array_equal(tex[:, :half], tex[:, half:])


def test_plain_print_has_no_texture_across_the_wrap():
    tex = make_product("cylinder", "plain", seed=3).texture.astype(int)
    assert np.abs(np.diff(tex, axis=1)).max() == 0


def test_renders_are_reproducible_from_the_seed():
    product = make_product("cylinder", "label", seed=9)
    a = render_inhand_view(product, 1.0, seed=3)
    b = render_inhand_view(product, 1.0, seed=3)
    assert_array_equal(a.rgb, b.rgb)
    assert_array_equal(a.depth_raw, b.depth_raw)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kind": "sphere"},
        {"print_kind": "glossy"},
        {"size": (0.2, 0.05, 0.1)},
        {"size": (0.05, 0.05)},
    ],
)
def test_bad_product_requests_raise_sim_error(kwargs):
    with pytest.raises(SimError):
        make_product(**kwargs)


def test_bad_view_count_raises_sim_error():
    with pytest.raises(SimError, match="n_views"):
        render_object_scan(make_product(), n_views=1)
