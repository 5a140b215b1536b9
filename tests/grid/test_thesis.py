"""The thesis method behaves as chapter 4.1 describes, weaknesses included."""

import numpy as np
from numpy.testing import assert_allclose

from pickgrid.grid import suggest_grid
from pickgrid.grid.thesis import DX, fft_step, thesis_basis
from pickgrid.sim.tray import click_seeds
from tests.grid.grid_helpers import CANS, match


def test_neighbours_and_far_corner_give_the_whole_tray(cans):
    seeds = click_seeds(cans, "neighbours_far", None, np.random.default_rng(0), noise_px=1.0)
    res = suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, CANS, method="thesis")
    assert res.grid.counts == (4, 3)
    correct, n, _ = match(cans, res, tol=0.02)
    assert correct == n == 12
    assert res.method == "thesis" and all(s["yaw"] == seeds[0, 2] for s in res.suggestions)


def test_v_is_always_made_perpendicular_to_u():
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.05, 0.08, 0]], dtype=float)  # an oblique third seed
    u, v, p = thesis_basis(pts, np.array([0, 0, 1.0]))
    assert_allclose(u, [1, 0, 0])
    assert_allclose(v, [0, 1, 0], atol=1e-12)
    assert_allclose(p, pts[0])


def test_corner_is_the_seed_with_the_most_negative_dot_product_sum():
    pts = np.array([[0.1, 0.1, 0], [0.2, 0.1, 0], [0.0, 0.2, 0], [-0.05, 0.3, 0]], dtype=float)
    _, v, p = thesis_basis(pts, np.array([0, 0, 1.0]))
    assert_allclose(v, [0, 1, 0])
    assert_allclose(p, pts[0])  # x + y smallest, though seed 2 and 3 lie further along -u


def test_fft_step_of_evenly_spaced_seeds_is_the_pitch_to_the_bin_width():
    d = np.arange(5) * 0.066
    assert abs(fft_step(d, 1 / (1.25 * 0.066)) - 0.066) < 2 * DX


def test_two_seeds_per_axis_alias_to_the_shortest_step():
    """Recorded weakness: two spikes N - 2 bins apart make a spectrum that rises to Nyquist."""
    step = fft_step(np.array([0.0, 0.198]), 1 / (1.25 * 0.066))
    assert step < 3 * DX


def test_corners_only_overfills_and_a_row_only_gives_one_row(cans):
    corners = click_seeds(cans, "corners", None, np.random.default_rng(0))
    res = suggest_grid(cans.rgb, cans.depth_m, cans.camera, corners, CANS, method="thesis")
    assert res.grid.counts[0] > 12 and res.grid.counts[1] > 12
    row = click_seeds(cans, "row", None, np.random.default_rng(0))
    res = suggest_grid(cans.rgb, cans.depth_m, cans.camera, row, CANS, method="thesis")
    assert res.grid.counts == (4, 1)
    assert any("one row" in w for w in res.warnings)


def test_missing_depth_at_the_first_two_seeds_leaves_no_grid(render):
    scan = render(hole_fraction=0.0)
    seeds = click_seeds(scan, "neighbours_far", None, np.random.default_rng(0))
    depth = scan.depth_m.copy()
    for u, v in np.round(seeds[:2, :2]).astype(int):
        depth[v - 1 : v + 2, u - 1 : u + 2] = np.nan
    res = suggest_grid(scan.rgb, depth, scan.camera, seeds, CANS, method="thesis")
    assert res.suggestions == [] and "no depth" in res.warnings[0]
