"""Our method on rendered scans: every protocol, packing, gap and poor depth the issue names."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pickgrid.grid import Grid, apply_template, render_grid, suggest_grid
from pickgrid.sim.tray import PROTOCOLS, TraySpec, click_seeds, render_tray_scan
from tests.grid.grid_helpers import CANS, match, size_of

CASES = {
    "cans": {},
    "soap": dict(
        shape="box", width=0.058, length=0.135, height=0.03, rows=4, cols=3, camera_height=0.9
    ),
    "gaps": dict(pitch=(0.095, 0.09), camera_height=0.9),
    "hex": dict(packing="hex", rows=4, cols=5, yaw=0.3),
    "oblique": dict(packing="oblique", shear=0.3, rows=3, cols=4, pitch=(0.07, 0.07)),
    "poor_depth": dict(hole_fraction=0.3, camera_tilt=0.2),
    "plain_boxes": dict(
        shape="box", texture="plain", width=0.08, length=0.12, height=0.06, camera_height=0.9
    ),
}


def _suggest(scan, protocol, seed=0, **kw):
    seeds = click_seeds(scan, protocol, 5, np.random.default_rng(seed))
    return suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec), **kw), seeds


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_every_product_is_suggested_once_within_the_pick_tolerance(render, case, protocol):
    scan = render(**CASES[case])
    res, _ = _suggest(scan, protocol)
    correct, n, _ = match(scan, res, tol=0.02)  # 2 cm, the thesis' pick tolerance for cans
    assert (correct, n) == (len(scan.products), len(scan.products))


def test_steps_follow_width_and_length_separately(render):
    scan = render(**CASES["soap"])
    res, _ = _suggest(scan, "corners")
    px, py = scan.spec.spacing
    assert_allclose(sorted(res.grid.steps), sorted([px, py]), atol=0.002)


def test_hexagonal_packing_is_a_half_step_stagger_with_perpendicular_rows(render):
    scan = render(**CASES["hex"])
    res, _ = _suggest(scan, "neighbours_far")
    assert abs(res.grid.stagger) == 0.5
    assert abs(res.grid.axes[0] @ res.grid.axes[1]) < 0.05
    assert_allclose(res.grid.steps[1], scan.spec.spacing[1], atol=0.002)


def test_oblique_packing_keeps_v_oblique(render):
    scan = render(**CASES["oblique"])
    res, _ = _suggest(scan, "neighbours_far")
    px, py = scan.spec.spacing
    expected = np.array([0.3 * px, py]) / np.hypot(0.3 * px, py)
    assert_allclose(abs(res.grid.axes[0] @ res.grid.axes[1]), expected[0], atol=0.03)
    assert res.grid.stagger == 0.0


def test_ransac_plane_survives_holes_and_tilt(render):
    scan = render(**CASES["poor_depth"])
    res, _ = _suggest(scan, "row")
    assert_allclose(res.grid.plane.normal, [0, 0, 1], atol=0.01)
    assert_allclose(
        res.grid.plane.distance(np.array([[0, 0, scan.spec.height]]))[0], 0.0, atol=0.003
    )


def test_missing_products_are_not_suggested(render):
    scan = render(missing=((1, 1), (2, 3)))
    res, _ = _suggest(scan, "corners")
    assert res.grid.counts == (4, 3)
    assert sorted(tuple(s["index"]) for s in res.suggestions) == sorted(
        (j, i) for i in range(3) for j in range(4) if (i, j) not in {(1, 1), (2, 3)}
    )


def test_snapping_moves_suggestions_onto_jittered_products(render):
    scan = render(jitter=0.004, rows=3, cols=4)
    snapped, _ = _suggest(scan, "neighbours_far")
    raw, _ = _suggest(scan, "neighbours_far", snap=False)
    _, _, worst_snapped = match(scan, snapped, tol=0.02)
    _, _, worst_raw = match(scan, raw, tol=0.02)
    assert worst_snapped < 0.004 < worst_raw


def test_axis_support_asks_for_another_click_when_an_axis_has_two_rows(cans):
    res, _ = _suggest(cans, "corners")
    assert res.axis_support["u"]["distinct"] == 2 and not res.axis_support["u"]["enough"]
    assert any("axis u" in w and "click one more" in w for w in res.warnings)
    seeds = np.vstack(
        [
            click_seeds(cans, "row", None, np.random.default_rng(0)),
            click_seeds(cans, "corners", None, np.random.default_rng(0))[2:],
        ]
    )
    res = suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, CANS)
    assert res.axis_support["u"]["enough"] and res.axis_support["u"]["distinct"] == 4


def test_online_update_keeps_the_basis_and_refines_the_rest(cans):
    seeds = click_seeds(cans, "neighbours_far", None, np.random.default_rng(0))
    first = suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds[:3], CANS)
    more = np.vstack([seeds[:3], click_seeds(cans, "corners", None, np.random.default_rng(1))[1:]])
    second = suggest_grid(cans.rgb, cans.depth_m, cans.camera, more, CANS, previous=first.grid)

    def directions(grid):  # in-plane directions; the plane itself is refitted with the new seeds
        xy = grid.axes[:, :2]
        return xy / np.linalg.norm(xy, axis=1, keepdims=True)

    assert_allclose(directions(second.grid), directions(first.grid), atol=1e-5)
    assert second.grid.counts == (4, 3)
    assert second.axis_support["u"]["step_from"] == "previous"
    correct, n, _ = match(cans, second, tol=0.01)
    assert correct == n == 12
    from_json = suggest_grid(
        cans.rgb, cans.depth_m, cans.camera, more, CANS, previous=first.to_dict()["grid"]
    )
    assert_allclose(from_json.grid.positions(), second.grid.positions(), atol=1e-9)


def test_unknown_object_size_still_finds_the_whole_tray(cans):
    seeds = click_seeds(cans, "neighbours_far", None, np.random.default_rng(0))
    res = suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, None)
    assert any("object size unknown" in w for w in res.warnings)
    correct, n, _ = match(cans, res, tol=0.01)
    assert correct == n == 12


def test_result_is_contract_json_and_the_grid_round_trips(cans):
    res, _ = _suggest(cans, "neighbours_far")
    d = json.loads(json.dumps(res.to_dict()))
    assert set(d) >= {"grid", "suggestions", "axis_support", "warnings", "method"}
    assert set(d["grid"]) >= {"origin", "axes", "steps", "counts", "plane"}
    assert set(d["suggestions"][0]) >= {"u", "v", "yaw", "position", "index"}
    assert all(-np.pi < s["yaw"] <= np.pi for s in d["suggestions"])
    grid = Grid.from_dict(d["grid"])
    assert_allclose(grid.positions(), res.grid.positions())
    again = render_grid(d["grid"], cans.rgb, cans.depth_m, cans.camera, snap=True)
    assert_allclose(
        [s["position"] for s in again], [s["position"] for s in res.suggestions], atol=1e-9
    )


def test_render_grid_without_snap_returns_every_cell_of_an_edited_grid(cans):
    res, _ = _suggest(cans, "neighbours_far")
    edited = res.grid.to_dict()
    edited["counts"] = [5, 3]  # the UI added a column that has no products
    raw = render_grid(edited, cans.rgb, cans.depth_m, cans.camera, snap=False)
    assert len(raw) == 15
    snapped = render_grid(edited, cans.rgb, cans.depth_m, cans.camera, snap=True)
    assert len(snapped) == 12


def test_a_saved_grid_finds_a_shifted_tray_on_a_new_scan(render):
    old = render(rows=3, cols=4)
    res, _ = _suggest(old, "neighbours_far")
    new = render(rows=3, cols=4, jitter=0.001, seed=5, offset=(0.025, -0.02))
    assert np.linalg.norm(new.products[0].centre_world - old.products[0].centre_world) > 0.025
    moved = apply_template(res.grid.to_dict(), new.rgb, new.depth_m, new.camera)
    correct, n, _ = match(new, moved, tol=0.01)
    assert correct == n == 12
    anchored = apply_template(
        res.grid.to_dict(),
        new.rgb,
        new.depth_m,
        new.camera,
        anchor_seeds=click_seeds(new, "neighbours_far", None, np.random.default_rng(2)),
    )
    correct, n, _ = match(new, anchored, tol=0.01)
    assert correct == n == 12


HARD = {
    "hex_short_odd_rows": dict(packing="hex", rows=5, cols=6, missing=((1, 5), (3, 5))),
    "five_missing": dict(rows=4, cols=5, missing=((0, 2), (1, 1), (2, 3), (3, 0), (3, 4))),
    "plain_hex_holes": dict(texture="plain", packing="hex", rows=4, cols=5, hole_fraction=0.3),
    "turned_labels_jitter": dict(
        jitter=0.004, yaw_jitter=1.0, rows=4, cols=5, pitch=(0.072, 0.072)
    ),
}


@pytest.mark.parametrize("case", sorted(HARD))
@pytest.mark.parametrize("protocol", ["corners", "random"])
def test_hard_scenes_that_once_broke_the_lattice_choice(case, protocol):
    """Short hex rows (which side the shifted rows stick out), missing cells on the seeded row (a
    period twice too long), hex rows without texture (phase 0.5 read as rectangular), turned prints."""
    scan = render_tray_scan(TraySpec(**HARD[case], width_px=1280, height_px=720))
    res, _ = _suggest(scan, protocol, seed=1)
    correct, n, _ = match(scan, res, tol=0.02)
    assert (correct, n) == (len(scan.products), len(scan.products))


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_width_and_length_are_placed_by_the_scan_when_the_click_yaw_is_turned(render, protocol):
    """The labeller's gripper yaw need not follow the product's width axis."""
    scan = render(**CASES["soap"])
    seeds = click_seeds(scan, protocol, 5, np.random.default_rng(0))
    seeds[:, 2] += np.pi / 2
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec))
    correct, n, _ = match(scan, res, tol=0.02)
    assert (correct, n) == (len(scan.products), len(scan.products))


@pytest.mark.parametrize("case", ["cans", "soap", "poor_depth", "gaps"])
def test_unknown_size_is_measured_on_the_first_seeds_top_face(render, case):
    scan = render(**CASES[case])
    seeds = click_seeds(scan, "corners", None, np.random.default_rng(0))
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, None)
    assert any("measured on the first seed's top face" in w for w in res.warnings)
    w, length, h = size_of(scan.spec)
    assert_allclose(sorted(res.grid.object_size[:2]), sorted([w, length]), atol=0.006)
    assert_allclose(res.grid.object_size[2], h, atol=0.01)
    correct, n, _ = match(scan, res, tol=0.02)
    assert (correct, n) == (len(scan.products), len(scan.products))


@pytest.mark.parametrize("tilt", [0.0, 0.4, 1.45])
def test_plane_window_depth_is_the_ray_intersection_depth(render, tilt):
    """The size measurement's plane depth (closed form) is z of each pixel ray's intersection,
    NaN where the ray meets the plane behind the camera (a steep plane through the view)."""
    from pickgrid.geometry.plane import Plane
    from pickgrid.grid.ours import _plane_z

    camera = render().camera
    T = camera.T_world_camera
    normal = T[:3, :3] @ np.array([0.0, np.sin(tilt), -np.cos(tilt)])
    plane = Plane(T[:3, 3] + 0.8 * T[:3, 2], normal)
    box = (100, 50, 340, 260)
    vv, uu = np.mgrid[box[1] : box[3], box[0] : box[2]]
    origin, dirs = camera.rays_world(np.column_stack([uu.ravel(), vv.ravel()]).astype(float))
    expected = ((plane.intersect(origin, dirs) - T[:3, 3]) @ T[:3, 2]).reshape(vv.shape)
    z = _plane_z(camera, plane, box)
    assert z.shape == (210, 240)
    assert_allclose(z, expected, rtol=1e-12, atol=0.0)  # NaN where expected is NaN
    assert np.isnan(expected).any() == (tilt > 1.0)


def test_a_squarish_box_gives_the_evidence_of_no_box_and_an_elongated_one_does_not(render):
    """suggest_ours builds one evidence for both orders of a squarish product's sides (the box
    in use is None): build_evidence must then not depend on such a box at all."""
    from pickgrid.grid.evidence import build_evidence, footprint_box_in_use
    from pickgrid.grid.ours import ours_plane

    scan = render()
    seeds = click_seeds(scan, "row", 4, np.random.default_rng(0))
    uv = seeds[:, :2]
    plane = ours_plane(scan.depth_m, scan.camera, uv, 6.0)
    fp = 60.0

    def evidence(box):
        return build_evidence(scan.rgb, scan.depth_m, scan.camera, plane, fp, uv[0], 0.01, uv, box)

    assert footprint_box_in_use((fp, 1.25 * fp, 0.3), scan.depth_m.shape) is None
    assert footprint_box_in_use((1.5 * fp, fp, 0.3), scan.depth_m.shape) == (1.5 * fp, fp, 0.3)
    assert footprint_box_in_use((4e4, 1e4, 0.3), (100, 200)) == (200.0, 50.0, 0.3)
    plain = evidence(None)
    for box in ((fp, 1.25 * fp, 0.3), (1.25 * fp, fp, -1.0)):
        ev = evidence(box)
        for name in ("valid", "depth_match", "ncc", "shape_ncc", "nms_kernel", "grey"):
            np.testing.assert_array_equal(getattr(ev, name), getattr(plain, name))
        assert ev.appearance is not None and plain.appearance is not None
        np.testing.assert_array_equal(ev.appearance.z, plain.appearance.z)
    long = evidence((1.5 * fp, fp, 0.3))
    assert long.nms_kernel is not None
    assert not np.array_equal(long.depth_match, plain.depth_match, equal_nan=True)


def test_a_squarish_products_two_orders_build_one_evidence(render, monkeypatch):
    """Both orders of a box 1.2 times longer than wide are tried, on one evidence and one set of
    detections (the same maps would come out twice); a box 1.6 times longer gets two."""
    from pickgrid.grid import ours

    built, detected = [], []
    build, detect = ours.build_evidence, ours._detections
    monkeypatch.setattr(ours, "build_evidence", lambda *a, **k: built.append(1) or build(*a, **k))
    monkeypatch.setattr(ours, "_detections", lambda *a: detected.append(1) or detect(*a))
    for ratio, evidences in ((1.2, 1), (1.6, 2)):
        built.clear()
        detected.clear()
        scan = render(shape="box", texture="label", width=0.06, length=0.06 * ratio, height=0.04)
        res, _ = _suggest(scan, "corners")
        assert (len(built), len(detected)) == (evidences, evidences)
        assert match(scan, res, tol=0.02)[:2] == (len(scan.products), len(scan.products))
