"""Rows of real photographs: long clicked rows, rows that curve, trays whose pitch changes
(issue 9, the weak development rows of `benchmarks/grid_real.py`). Synthetic RGB-only scans, the
camera straight down as in the benchmark; each test failed before the change it names."""

import numpy as np
import pytest
from benchmarks import grid as grid_bench
from benchmarks import grid_real

from pickgrid.grid import suggest_grid
from pickgrid.sim.tray import render_tray_scan
from tests.grid.test_learned import draw_caps
from tests.grid.test_photo_arrays import camera_for, found, seeds_at

CAP_PX = 16.0
CAP = (0.016, 0.016, 0.02)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_long_clicked_row_sets_the_row_direction_not_its_first_two_clicks(seed):
    """Caps 16 px across, 18 px apart (nearly touching, like markers in a case), 6 rows of 22;
    the whole first row clicked, the second click 1.5 px below its cap's centre (click noise). A
    line through the first two clicks strays by a pitch over the row, so the row's far clicks
    fell outside the row's band, detections of the next row were taken for it, and the lattice
    came out turned, the clicked row on two lattice rows (a row of the case's frame added
    above it). Before: the row direction from the first two clicks and the band's detections."""
    rows, cols = 6, 22
    img, centres = draw_caps(rows, cols, 18.0, seed)
    clicks = centres[:cols].copy()
    clicks[1, 1] += 1.5
    res = suggest_grid(img, np.zeros(img.shape[:2]), camera_for(CAP, CAP_PX), seeds_at(clicks), CAP)
    hit, count = found(res, centres, 0.25 * CAP_PX)
    assert hit >= 0.9 * rows * cols  # 127 and 125 of 132; before: 43 and 46
    assert count <= hit + 2
    assert res.axis_support["v"]["distinct"] == 1  # one clicked row is one lattice row


def test_pots_placed_by_hand_are_followed_site_by_site():
    """The benchmark's `plant_pots` photograph (18 pots under mesh, placed by hand), its first
    row clicked. No template locates a pot (plants differ, the mesh hides the pots' edges), so
    each new site was placed where its neighbours and the lattice step put it, and the error grew
    row by row past the tolerance (row 3: 17 to 21 px off, the tolerance 15.5). Now a site moves
    onto the learned look's centre near it. Before: 13 of 18 pots, 16 suggestions; now 15."""
    photo = grid_real.load_photo("plant_pots")
    cells = grid_real.seed_cells(photo, "row", np.random.default_rng(0))
    score = grid_real.run(photo, grid_real.click_seeds(photo, cells), "ours")
    assert score.error is None
    assert round(score.recall * len(photo.truth)) >= 15
    assert score.precision >= 0.9


def test_a_perspective_refit_that_shrinks_the_pitch_fast_is_not_followed():
    """The same pots, the first row clicked. The warp refitted on the fill's first ring of pots
    shrank the row step 11% from one row to the next (within 1.35x around those cells), and the
    next rows' sites fell between the pots; perspective changes the pitch slowly, so that refit
    is refused. Before: 16 of 18 pots."""
    photo = grid_real.load_photo("plant_pots")
    cells = grid_real.seed_cells(photo, "row", np.random.default_rng(0))
    score = grid_real.run(photo, grid_real.click_seeds(photo, cells), "ours")
    assert score.error is None
    assert round(score.recall * len(photo.truth)) >= 17
    assert score.precision >= 0.95


def test_a_case_located_by_the_fill_keeps_its_place_where_depth_tells():
    """The benchmark's RGB-D frame of six cases on a pallet, the top row clicked. The fill
    located the lower left case on its top face (5 px from its centre); the final snap, searching
    half a footprint around it on a localisation that is half depth's broad top-face peak, moved
    it 22 px onto the print on the case's lid, past the tolerance. Before: 5 of 6 cases."""
    photo = grid_real.load_photo("pallet_cases_rgbd")
    cells = grid_real.seed_cells(photo, "row", np.random.default_rng(0))
    score = grid_real.run(photo, grid_real.click_seeds(photo, cells), "ours")
    assert score.error is None
    assert score.recall == 1.0 and score.precision == 1.0


def test_where_products_are_told_by_their_shape_the_look_alone_does_not_carry_the_fill():
    """The benchmark's case of markers in many colours (the seeds' shape template tells them),
    a corner, its two neighbours and the far corner clicked. The case's clear frame shows
    markers lying behind it, which the learned look (colour and brightness) calls product
    centres, and the fill ran around the array onto the frame. A new site must now match the
    seeds' outline or the first seed's patch. Before: 56 suggestions more than half a pitch from
    every site of the case; now 31."""
    photo = grid_real.load_photo("markers_case")
    cells = grid_real.seed_cells(photo, "neighbours", np.random.default_rng(0))
    seeds = grid_real.click_seeds(photo, cells)
    res = suggest_grid(photo.rgb, photo.depth_m, photo.camera, seeds, photo.object_size)
    uv = np.array([[s["u"], s["v"]] for s in res.suggestions])
    sites = np.array(list(photo.sites.values()))
    off = np.linalg.norm(uv[:, None] - sites[None], axis=2).min(axis=1) > 8.0  # pitch 16 px
    assert int(off.sum()) <= 40
    assert grid_real.score(photo, uv).f1 >= 0.81


def test_the_seeds_box_follows_a_tray_of_unequal_pitch_by_the_learned_look():
    """The benchmark's seedling tray (two trays: the top row's pitch to the next is larger), a
    corner, its two neighbours and the far corner clicked: the seeds' index box is the whole
    array, and its cells sat on the lattice, two of them 15-20 px from their pots' centres
    (tolerance 15.5 px). Now a box cell no template locates moves onto the learned look's
    centre near it, as a new site of the fill does. Before: 18 of 20 pots."""
    photo = grid_real.load_photo("seedling_tray")
    cells = grid_real.seed_cells(photo, "neighbours", np.random.default_rng(0))
    score = grid_real.run(photo, grid_real.click_seeds(photo, cells), "ours")
    assert score.error is None
    assert score.recall == 1.0 and score.precision == 1.0


def test_plain_boxes_told_by_their_outline_alone_are_not_held_to_it():
    """Plain boxes under a lighting gradient, RGB only, five random clicks (the rendered
    benchmark's scene): the first seed's patch has no texture, so the seeds' outline is the only
    template, and it matches the plain boxes weakly (NCC 0.28-0.41). The outline rule is for
    products of many prints (a textured first patch the outline beats); here it refused two
    boxes past the clicks. Before: 10 of 12."""
    spec = grid_bench.scene("RGB only (no depth), lighting gradient", 0)
    scan = render_tray_scan(spec)
    seeds = grid_bench.click_seeds(scan, "random", 5, np.random.default_rng(7))
    res = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, grid_bench.object_size(spec))
    truth = np.array([p.centre_world for p in scan.products])
    pos = np.array([s["position"] for s in res.suggestions]).reshape(-1, 3)
    near = np.linalg.norm(truth[:, None] - pos[None], axis=2).min(axis=1) < 0.02
    assert int(near.sum()) == len(truth) == 12 and len(pos) == 12
