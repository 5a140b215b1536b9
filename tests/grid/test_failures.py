"""The five failures of issue 9, each on a rendered tray the benchmark did not have before.

Each test failed on the method before appearance evidence, evidence-chosen steps, capped snapping
and the site-by-site extent; the comment says what it gave then.
"""

import numpy as np
import pytest

from pickgrid.grid import GridBudgetError, ObjectSizeError, suggest_grid
from pickgrid.sim.tray import TraySpec, click_seeds, render_tray_scan
from tests.grid.grid_helpers import SMALL, match, size_of

LOOSE_BARS = dict(
    shape="box", width=0.03, length=0.12, height=0.02, rows=3, cols=6, pitch=(0.07, 0.16), yaw=0.3
)


def _all_found(scan, res) -> bool:
    correct, n, _ = match(scan, res, tol=0.02)
    return (correct, n) == (len(scan.products), len(scan.products))


@pytest.mark.parametrize("depth_mode", ["flat", "none"])
@pytest.mark.parametrize("protocol", ["corners", "row"])
def test_depth_without_contrast_stops_the_lattice_at_the_products(render, depth_mode, protocol):
    """Before: 84-98 suggestions for 12 cans on a flat depth image (top face everywhere)."""
    scan = render(depth_mode=depth_mode, flavours=True, light_gradient=0.3)
    seeds = click_seeds(scan, protocol, 5, np.random.default_rng(0))
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec))
    assert _all_found(scan, res)
    if depth_mode == "none":
        assert res.notice == "no depth: suggestions from the image alone"
        assert res.to_dict()["evidence"]["depth"] == "none"


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("protocol", ["corners", "neighbours_far"])
def test_a_fraction_of_the_clicked_spacing_needs_products_in_between(render, seed, protocol):
    """Loose bars, pitch well above the footprint and different per axis. Before: 4 of 18 and 5 of
    12 found, suggestions along the bars between the products."""
    scan = render(**LOOSE_BARS)
    seeds = click_seeds(scan, protocol, 5, np.random.default_rng(seed))
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec))
    assert _all_found(scan, res)
    np.testing.assert_allclose(sorted(res.grid.steps), sorted(scan.spec.spacing), atol=0.003)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_long_rows_of_bars_with_the_first_row_clicked_find_every_row(render, seed):
    """A 4 x 14 tray of bars. Before: 28 of 56 (every other row), 8 of 29."""
    scan = render(
        shape="box", width=0.025, length=0.12, height=0.02, rows=4, cols=14,
        pitch=(0.035, 0.13), camera_height=0.9,
    )  # fmt: skip
    seeds = click_seeds(scan, "random", 4, np.random.default_rng(seed))
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec))
    assert _all_found(scan, res)


def test_snapping_keeps_each_click_where_the_labeller_put_it(render):
    """Large printed boxes, every one clicked 2 cm off its centre. Before: each click was moved about
    2 cm onto the centre the print suggested."""
    scan = render(
        shape="box", texture="photo", width=0.15, length=0.2, height=0.08, rows=2, cols=3,
        camera_height=1.1, flavours=True, light_gradient=0.2,
    )  # fmt: skip
    seeds = click_seeds(scan, "all", None, np.random.default_rng(0), noise_px=0.0)
    offsets = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [0.7, 0.7], [-0.7, 0.7]])
    px_per_m = scan.camera.K[0, 0] / (scan.spec.camera_height - scan.spec.height)
    seeds[:, :2] += 0.02 * px_per_m * offsets[: len(seeds)]
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec))
    truth = np.array([p.centre_world for p in scan.products])
    origin, dirs = scan.camera.rays_world(seeds[:, :2])
    clicked = res.grid.plane.intersect(origin, dirs)
    found = np.array([s["position"] for s in res.suggestions])
    for click in clicked:
        nearest = found[np.argmin(np.linalg.norm(found - click, axis=1))]
        assert np.linalg.norm(nearest - click) <= 0.0061  # SEED_SNAP
        own = np.argmin(np.linalg.norm(truth[:, :2] - click[:2], axis=1))
        assert np.argmin(np.linalg.norm(truth[:, :2] - nearest[:2], axis=1)) == own
    assert len(found) == len(truth)


def test_the_outline_follows_the_products_not_the_lattice_axes():
    """A hex array clicked first along its 60 degree rows: the index box in those axes is a
    parallelogram. Before: 68 and 74 of 80 (a corner triangle left out)."""
    spec = TraySpec(
        packing="hex", rows=8, cols=10, width=0.04, length=0.04, height=0.05, camera_height=0.8,
        **SMALL,
    )  # fmt: skip
    scan = render_tray_scan(spec)
    by_cell = {p.index: p for p in scan.products}
    for cells in ([(0, 0), (2, 1), (7, 9), (7, 0)], [(0, 0), (2, 1), (4, 2), (6, 3)]):
        seeds = np.array([[*by_cell[c].pixel, 0.0] for c in cells])
        res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(spec))
        assert _all_found(scan, res), cells


@pytest.mark.parametrize("size", [(0.001, 0.001, 0.001), (1e-6, 1e-6, 1e-6)])
def test_objects_too_small_to_see_on_the_scan_are_refused(cans, size):
    seeds = click_seeds(cans, "corners", None, np.random.default_rng(0))
    with pytest.raises(ObjectSizeError, match="px on this scan"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, size)


def test_objects_larger_than_the_scan_are_refused(cans):
    seeds = click_seeds(cans, "corners", None, np.random.default_rng(0))
    with pytest.raises(ObjectSizeError, match="more than twice"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, (5.0, 5.0, 0.1))


def test_a_request_over_its_time_budget_stops_with_a_grid_error(cans):
    seeds = click_seeds(cans, "corners", None, np.random.default_rng(0))
    with pytest.raises(GridBudgetError, match="budget"):
        suggest_grid(
            cans.rgb, cans.depth_m, cans.camera, seeds, size_of(cans.spec), time_budget=0.0
        )


def test_where_nothing_tells_the_lattice_stops_at_the_seeds_and_says_why(render):
    """A featureless image on a flat depth image: neither cue can tell where the array ends."""
    scan = render(depth_mode="flat")
    rgb = np.full_like(scan.rgb, 128)
    seeds = click_seeds(scan, "neighbours_far", None, np.random.default_rng(0))
    res = suggest_grid(rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec))
    assert any("stop at the seeds' extent" in w for w in res.warnings)
    assert res.evidence["extent_from_scan"] is False
    assert res.grid.counts == (4, 3)  # the seeds' extent: corner (0, 0) to the far corner


@pytest.mark.parametrize("depth_mode", ["normal", "flat", "none"])
def test_products_laid_far_apart_get_the_clicked_spacing_as_step(render, depth_mode):
    """Small cans 2.8 footprints apart in both axes, the first row clicked (like peas laid out on a
    table in a real photograph). Before: steps were capped at 2.5 footprints, so the other rows
    were never found (5 of 15)."""
    spec = dict(width=0.03, height=0.03, rows=3, cols=5, pitch=(0.085, 0.085))
    scan = render(depth_mode=depth_mode, **spec)
    seeds = click_seeds(scan, "row", 5, np.random.default_rng(0))
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size_of(scan.spec))
    assert _all_found(scan, res)
