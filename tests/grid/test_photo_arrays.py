"""Arrays seen the way real photographs show them: obliquely (perspective), beside lookalikes.

A real photograph of the benchmark, and synthetic RGB-only photographs (no depth, the camera
assumed straight down as in `benchmarks/grid_real.py`) of green peas laid in a grid on a white
table. Each scan test failed before the perspective correction, the gap rule, the located-site
rule and the click-anchored template (issue 9, real photographs).
"""

import numpy as np
import pytest
from benchmarks import grid_real

from pickgrid.geometry import CameraModel
from pickgrid.grid import suggest_grid
from pickgrid.grid.evidence import _template_ncc
from pickgrid.grid.lattice import PlaneLattice, PlaneWarp, fit_homography, fit_warp
from pickgrid.grid.ours import initial_warp

W, H = 480, 400
FOOTPRINT_PX = 14.0
SIZE = (0.009, 0.009, 0.008)  # a pea: 9 mm across


def camera_for(size=SIZE, footprint_px=FOOTPRINT_PX) -> CameraModel:
    """Straight down, 60 degrees across, at the distance that makes the product `footprint_px`."""
    f = 0.5 * W / np.tan(np.radians(30.0))
    distance = f * size[0] / footprint_px
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.0, 0.0, size[2] + distance]
    K = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1.0]])
    return CameraModel(K=K, depth_scale=0.001, T_world_camera=T)


def draw_peas(centres: np.ndarray, seed: int = 0) -> np.ndarray:
    """(H, W, 3) uint8: a white table with a little noise and a shaded green pea at each centre."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), 235.0) + rng.normal(0, 2.0, (H, W, 3))
    yy, xx = np.mgrid[0:H, 0:W]
    r = FOOTPRINT_PX / 2
    for u, v in centres:
        d = np.hypot(xx - u, yy - v)
        on = d <= r
        shade = 1.0 - 0.35 * (d / r) ** 2  # lighter at the top of the pea
        img[on] = np.array([90.0, 170.0, 60.0]) * shade[on, None]
    return np.clip(img, 0, 255).astype(np.uint8)


def found(result, truth: np.ndarray, tol: float = 0.25 * FOOTPRINT_PX) -> tuple[int, int]:
    """(products with a suggestion within tol px, suggestions)."""
    uv = np.array([[s["u"], s["v"]] for s in result.suggestions]).reshape(-1, 2)
    d = np.linalg.norm(truth[:, None] - uv[None], axis=2)
    return int(np.sum(d.min(axis=1) < tol)), len(uv)


def seeds_at(points: np.ndarray) -> np.ndarray:
    return np.column_stack([points, np.zeros(len(points))])


@pytest.mark.parametrize("protocol", ["corners", "neighbours", "random"])
def test_peas_laid_out_beside_a_cup_of_peas_are_found_and_the_cup_left_out(protocol):
    """A real photograph (benchmarks/data/real/peas_grid): 63 peas in an 8 x 8 grid seen
    obliquely, a cup of loose peas just behind it. Before: F1 0.61, 0.58 and 0.64 (the near rows
    half a pitch off one affine lattice, the fill running on over the table and into the cup)."""
    photo = grid_real.load_photo("peas_grid")
    scores = []
    for trial in range(3 if protocol == "random" else 1):
        cells = grid_real.seed_cells(photo, protocol, np.random.default_rng(7 + trial))
        scores.append(grid_real.run(photo, grid_real.click_seeds(photo, cells), "ours"))
    assert all(s.error is None for s in scores)
    recall = np.mean([s.recall for s in scores])
    precision = np.mean([s.precision for s in scores])
    assert recall >= 0.9
    assert 2 * recall * precision / (recall + precision) >= 0.8


def test_suggestions_sit_where_the_labeller_clicks_not_where_the_first_click_was_off():
    """The first click 3 px right of its pea's centre, every other click on the centre. Before:
    every suggestion beyond the seeds sat 3 px right of its pea (the template's own offset)."""
    rows, cols, pitch = 4, 6, 36.0
    grid = np.array([[120 + j * pitch, 150 + i * pitch] for i in range(rows) for j in range(cols)])
    rgb = draw_peas(grid)
    picks = grid[[0, 1, 7, 14, 23]].copy()
    picks[0, 0] += 3.0
    res = suggest_grid(rgb, np.zeros((H, W)), camera_for(), seeds_at(picks), SIZE)
    uv = np.array([[s["u"], s["v"]] for s in res.suggestions])
    others = [k for k in range(len(grid)) if k not in (0, 1, 7, 14, 23)]
    d = np.array([np.linalg.norm(uv - grid[k], axis=1).min() for k in others])
    assert d.max() < 1.5, f"suggestions up to {d.max():.1f} px off their peas"


def test_template_matching_ignores_plain_windows():
    """NCC normalises contrast away: a window of table with noise matched a pea's patch."""
    rgb = draw_peas(np.array([[100.0, 100.0]])).astype(np.float32)
    ncc = _template_ncc(rgb, np.array([100.0, 100.0]), FOOTPRINT_PX)
    assert ncc is not None
    assert ncc[100, 100] > 0.99
    assert np.all(ncc[250:, 250:] == -1.0)


def test_homography_is_exact_on_four_points_and_recovers_a_perspective_lattice():
    lat = PlaneLattice(np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    Hm = np.array([[1.1, 0.05, 0.3], [0.02, 0.9, -0.2], [0.03, 0.05, 1.0]])
    true = PlaneWarp(Hm)
    cells = np.array([(i, j) for i in range(6) for j in range(5)])
    seen = true.apply(lat.at(cells))
    four = fit_homography(lat.at(cells[[0, 5, 24, 29]]), seen[[0, 5, 24, 29]])
    assert four is not None
    np.testing.assert_allclose(four.apply(lat.at(cells)), seen, atol=1e-9)
    rng = np.random.default_rng(1)
    outliers = rng.uniform(-2, 8, (10, 2))  # products off the array
    warp, inliers = fit_warp(lat, np.vstack([seen, outliers]), starts=[PlaneWarp.identity(), four])
    assert inliers >= len(cells)
    np.testing.assert_allclose(warp.apply(lat.at(cells)), seen, atol=1e-6)
    np.testing.assert_allclose(warp.inverse().apply(seen), lat.at(cells), atol=1e-6)


@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_an_affine_lattice_keeps_the_identity(noise):
    lat = PlaneLattice(np.zeros(2), np.array([1.0, 0.0]), np.array([0.3, 1.0]))
    cells = np.array([(i, j) for i in range(6) for j in range(5)])
    pts = lat.at(cells) + np.random.default_rng(2).normal(0, noise, (len(cells), 2))
    warp, inliers = fit_warp(lat, pts)
    assert inliers == len(cells)
    assert warp.is_identity or np.allclose(warp.apply(lat.at(cells)), lat.at(cells), atol=0.1)


def test_fewer_than_four_points_or_three_on_a_line_give_no_homography():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    assert fit_homography(p[:3], p[:3]) is None
    assert fit_homography(p, p + 0.1) is None


def test_four_corner_clicks_under_perspective_get_their_warp_from_the_scan():
    """An 8 x 12 array seen obliquely (the far rows narrower), its four corners clicked and
    nothing else located (plain wells, no depth): the affine lattice from the first row puts the
    far corners 0.2-0.8 of a step between two cells, and each assignment's homography fits the
    four clicks exactly, so the clicks cannot choose. The scan's evidence does (`judge`, here the
    share of warped cells on a true centre, as the learned look's centres score them); without
    it the first assignment tried is kept, the nearest one, which is a column off."""
    lat = PlaneLattice(np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    true = PlaneWarp(np.array([[1.0, 0.0, 5.0], [0.0, 1.0, 0.0], [0.0, 0.007, 1.0]]))
    cells = np.array([(i, j) for i in range(12) for j in range(8)])
    seen = true.apply(lat.at(cells))
    corners = seen[[0, 88, 95, 7]]  # (0, 0), (11, 0), (11, 7), (0, 7)
    first = corners[:2]
    row_lat = PlaneLattice(first[0], (first[1] - first[0]) / 11, np.array([0.0, 1.0]))
    frac = row_lat.coords(corners)[2:, 0] % 1.0
    assert np.all((frac >= 0.2) & (frac <= 0.8))  # the far corners lie between two cells

    def judge(warp: PlaneWarp) -> float:
        box = warp.apply(row_lat.at(cells))
        return float(np.sum(np.linalg.norm(box[:, None] - seen[None], axis=2).min(axis=1) < 0.1))

    w = np.ones(4)
    chosen = initial_warp(row_lat, corners, w, 4, judge)
    np.testing.assert_allclose(chosen.apply(row_lat.at(cells)), seen, atol=1e-6)
    assert judge(initial_warp(row_lat, corners, w, 4)) < len(cells)
