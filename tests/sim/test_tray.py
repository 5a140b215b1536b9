"""The tray simulator renders what its ground truth says."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pickgrid.geometry import is_rigid
from pickgrid.sim.tray import (
    TraySpec,
    click_seeds,
    render_scene,
    render_tray_scan,
    seed_cells,
    tray_camera,
    without,
)

SMALL = dict(width_px=640, height_px=360)


@pytest.fixture(scope="module")
def cans():
    return render_tray_scan(TraySpec(**SMALL))


def _depth_at(scan, uv):
    u, v = np.round(uv).astype(int)
    return scan.depth_m[v, u]


def test_default_spec_is_a_3x4_tray_of_cans_with_pixels_inside_the_image(cans):
    assert len(cans.products) == 12
    assert sorted(p.index for p in cans.products) == [(i, j) for i in range(3) for j in range(4)]
    pixels = np.array([p.pixel for p in cans.products])
    assert np.all((pixels >= 0) & (pixels < [640, 360]))
    assert cans.rgb.shape == (360, 640, 3) and cans.rgb.dtype == np.uint8
    assert cans.depth_raw.shape == (360, 640) and cans.depth_raw.dtype == np.uint16


def test_depth_at_each_product_pixel_deprojects_to_its_top_face_centre(cans):
    for product in cans.products:
        depth = _depth_at(cans, product.pixel)
        point = cans.camera.deproject_world(np.round(product.pixel)[None], np.array([depth]))[0]
        assert_allclose(point[2], cans.spec.height, atol=0.005)
        assert_allclose(point[:2], product.centre_world[:2], atol=0.003)


def test_centres_follow_the_spacing_of_the_spec():
    spec = TraySpec(
        shape="box", width=0.058, length=0.135, height=0.04, rows=2, cols=3, pitch=(0.07, 0.15)
    )
    scan = render_tray_scan(spec)
    by = {p.index: p.centre_world for p in scan.products}
    assert_allclose(by[(0, 1)] - by[(0, 0)], [0.07, 0.0, 0.0], atol=1e-12)
    assert_allclose(by[(1, 0)] - by[(0, 0)], [0.0, 0.15, 0.0], atol=1e-12)


def test_hex_packing_shifts_every_other_row_by_half_a_pitch():
    scan = render_tray_scan(TraySpec(packing="hex", rows=3, cols=3, **SMALL))
    by = {p.index: p.centre_world for p in scan.products}
    px, py = scan.spec.spacing
    assert_allclose(by[(1, 0)] - by[(0, 0)], [px / 2, py, 0.0], atol=1e-12)
    assert_allclose(by[(2, 0)] - by[(0, 0)], [0.0, 2 * py, 0.0], atol=1e-12)
    assert_allclose(py, px * np.sqrt(3) / 2)


def test_missing_cells_show_the_tray_floor():
    scan = render_tray_scan(TraySpec(missing=((1, 1),), **SMALL))
    assert (1, 1) not in [p.index for p in scan.products]
    full = render_tray_scan(TraySpec(**SMALL))
    hole = next(p for p in full.products if p.index == (1, 1))
    floor = scan.camera.deproject_world(
        np.round(hole.pixel)[None], np.array([_depth_at(scan, hole.pixel)])
    )[0]
    assert_allclose(floor[2], 0.0, atol=0.005)


def test_removing_products_rerenders_the_floor_where_they_stood(cans):
    after = without(cans, [(0, 0)])
    assert len(after.products) == 11
    gone = next(p for p in cans.products if p.index == (0, 0))
    assert _depth_at(after, gone.pixel) > _depth_at(cans, gone.pixel) + 0.08
    rgb, depth_raw = render_scene(cans.camera, cans.products, cans.spec)
    assert_allclose(cans.camera.depth_metres(depth_raw), cans.depth_m, atol=0.006)


def test_hole_fraction_removes_that_share_of_depth():
    scan = render_tray_scan(TraySpec(hole_fraction=0.3, **SMALL))
    assert_allclose(np.mean(scan.depth_raw == 0), 0.3, atol=0.01)


def test_tilted_camera_stays_rigid_at_the_requested_height_and_still_sees_the_tray():
    spec = TraySpec(camera_tilt=0.2, **SMALL)
    camera = tray_camera(spec)
    assert is_rigid(camera.T_world_camera)
    assert_allclose(camera.T_world_camera[2, 3], spec.camera_height)
    scan = render_tray_scan(spec)
    pixels = np.array([p.pixel for p in scan.products])
    assert np.all((pixels >= 0) & (pixels < [640, 360]))
    depths = np.array([_depth_at(scan, p.pixel) for p in scan.products])
    # rows two pitches apart along the tilt are 2 * pitch * sin(tilt) apart in depth
    assert_allclose(np.ptp(depths), 2 * spec.spacing[1] * np.sin(0.2), atol=0.004)


def test_labelled_lids_are_textured_and_plain_ones_are_not():
    labelled = render_tray_scan(TraySpec(image_noise=0.0, **SMALL))
    plain = render_tray_scan(TraySpec(texture="plain", image_noise=0.0, **SMALL))
    u, v = np.round(labelled.products[5].pixel).astype(int)
    r = 12
    assert labelled.rgb[v - r : v + r, u - r : u + r].reshape(-1, 3).std(axis=0).max() > 20
    assert plain.rgb[v - r : v + r, u - r : u + r].reshape(-1, 3).std(axis=0).max() < 2


@pytest.mark.parametrize(
    "protocol, expected",
    [
        ("corners", [(0, 0), (0, 3), (2, 3), (2, 0)]),
        ("neighbours_far", [(0, 0), (0, 1), (1, 0), (2, 3)]),
        ("row", [(0, 0), (0, 1), (0, 2), (0, 3)]),
    ],
)
def test_seed_protocols_click_the_cells_they_name(cans, protocol, expected):
    assert seed_cells(cans, protocol, None, np.random.default_rng(0)) == expected


def test_random_seeds_are_distinct_and_start_with_two_in_one_row(cans):
    for seed in range(10):
        cells = seed_cells(cans, "random", 6, np.random.default_rng(seed))
        assert len(set(cells)) == len(cells) == 6
        assert cells[0][0] == cells[1][0]


def test_clicks_land_near_the_true_pixels_with_the_product_yaw(cans):
    seeds = click_seeds(cans, "row", None, np.random.default_rng(1), noise_px=2.0)
    truth = np.array([p.pixel for p in cans.products if p.index[0] == 0])
    assert seeds.shape == (4, 3)
    assert np.all(np.linalg.norm(seeds[:, :2] - truth, axis=1) < 10)
    assert_allclose(seeds[:, 2], cans.spec.yaw, atol=0.15)


def test_missing_clicked_cell_is_replaced_by_the_nearest_present_product():
    scan = render_tray_scan(TraySpec(missing=((0, 0),), **SMALL))
    cells = seed_cells(scan, "corners", None, np.random.default_rng(0))
    assert (0, 0) not in cells and cells[0] in [(0, 1), (1, 0)]


def test_flat_depth_puts_everything_at_the_top_faces_depth_and_none_is_all_zero():
    flat = render_tray_scan(TraySpec(depth_mode="flat", depth_noise=0.0, **SMALL))
    z = flat.camera.deproject_world(
        np.array([[50.0, 50.0], [320.0, 180.0]]), flat.depth_m[[50, 180], [50, 320]]
    )[:, 2]
    assert_allclose(z, flat.spec.height, atol=0.002)
    none = render_tray_scan(TraySpec(depth_mode="none", **SMALL))
    assert not none.depth_raw.any()
    assert_allclose(none.rgb, render_tray_scan(TraySpec(**SMALL)).rgb, atol=0)
    with pytest.raises(ValueError, match="depth_mode"):
        TraySpec(depth_mode="deep")


def _top_colour_at(scan, product):
    u, v = np.round(product.pixel).astype(int)
    return scan.rgb[v - 2 : v + 3, u - 2 : u + 3].reshape(-1, 3).mean(axis=0)


def test_flavours_print_products_in_several_colours_and_photos_cover_the_lid():
    plain = render_tray_scan(TraySpec(texture="plain", flavours=True, rows=3, cols=4, **SMALL))
    colours = {tuple(np.round(_top_colour_at(plain, p) / 20)) for p in plain.products}
    assert len(colours) >= 2
    photo = render_tray_scan(
        TraySpec(shape="box", texture="photo", width=0.12, length=0.15, rows=1, cols=2, **SMALL)
    )
    u, v = np.round(photo.products[0].pixel).astype(int)
    lid = photo.rgb[v - 20 : v + 20, u - 20 : u + 20].reshape(-1, 3)
    assert lid.std(axis=0).max() > 10  # a picture, not a flat colour
    a, b = (_top_colour_at(photo, p) for p in photo.products)
    assert_allclose(a, b, atol=12)  # the same picture on every product


def test_light_gradient_dims_the_left_of_the_scan_against_the_right():
    even = render_tray_scan(TraySpec(**SMALL)).rgb.astype(float)
    lit = render_tray_scan(TraySpec(light_gradient=0.3, **SMALL)).rgb.astype(float)
    assert lit[:, :40].mean() < 0.8 * even[:, :40].mean()
    assert lit[:, -40:].mean() > 1.15 * even[:, -40:].mean()


def test_the_all_protocol_clicks_every_product_once(cans):
    cells = seed_cells(cans, "all", None, np.random.default_rng(0))
    assert sorted(cells) == sorted(p.index for p in cans.products) and len(set(cells)) == 12
