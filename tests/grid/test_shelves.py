"""Multipacks on a supermarket shelf and fruit in cup trays, real photographs
(benchmarks/data/real/shelf_* and *_tray), RGB only.

These arrays were held out once and scored (SOURCES.md, "Held out"); each test failed before the
change it names.
"""

import numpy as np
from benchmarks import grid, grid_real

from pickgrid.sim.tray import click_seeds, render_tray_scan
from tests.grid.grid_helpers import ours_on_photo


def run(name: str, protocol: str) -> grid_real.Score:
    return ours_on_photo(name, protocol)


def test_the_fill_past_the_clicks_over_printed_packs_needs_their_print_or_a_learned_centre():
    """Light-blue multipacks, 2 x 4 on a shelf, their four corners clicked. The first pack's
    patch matches every clicked pack, but the seeds' outline does not beat it, and the rule that
    a site past the clicks must match a template held only where the outline tells: the nearest
    seed's look (light blue, light grey: a material cue) carried the fill over the shelf's
    edges, bottles and other packs, 58 suggestions for 8 packs (precision 0.14). Such a site
    must now be a centre of the learned look (first committed as: or match the first pack's
    patch; see the test below for why the patch is no way through)."""
    out = run("shelf_cyan_packs", "corners")
    assert out.recall == 1.0
    assert out.count <= 40  # 8 packs; before, 58 suggestions over the whole shelf


def test_cans_turned_past_the_clicks_are_kept_by_the_learned_look():
    """A rendered RGB-only tray of 12 cans whose print turns with each can; five random clicks
    on cans turned alike, so the first can's patch matches every click but not the cans turned
    otherwise past them. The learned look's centres keep those (all 12 found), where a rule of
    the patch alone would refuse three."""
    spec = grid.scene("RGB only (no depth), lighting gradient", 2)
    _finds_all_twelve(spec)


def test_past_the_clicks_a_weak_match_of_the_first_packs_patch_is_no_pack_by_itself():
    """The same packs, corners clicked. The first pack's patch matches the shelf's edge, bottle
    shoulders and other packs just above its threshold (NCC 0.55-0.60), where the learned look
    says they are no pack's centre (0.2-1.0); with the patch as a way through, the fill still
    gave 31 suggestions for 8 packs. Past the clicks, where the first patch leads, a site must
    now be a centre of the learned look (or show depth, or run off the image)."""
    out = run("shelf_cyan_packs", "corners")
    assert out.recall == 1.0
    assert out.count <= 20


def test_cases_in_two_liveries_give_the_steps_a_learned_centre_for_each_livery():
    """12-can cases in two liveries (red, white) stacked 3 x 4 on a shelf, a corner, its column
    neighbour and the far corner clicked (two red, one white). No one discriminant tells both
    liveries' centres from their surroundings, so the learned look said nothing, the steps
    rested on the clicks alone and came out oblique: 9 suggestions, 3 on cases (F1 0.30). One
    discriminant per group of alike clicks now places the red cases (F1 0.53)."""
    out = run("shelf_can_cases", "neighbours")
    assert out.f1 >= 0.45


def test_one_clicked_row_of_cases_in_two_liveries_finds_the_rows_below_the_red_one():
    """The same cases, the top row clicked (one red, two white; one slot empty). Before, the
    look said nothing and the fill stopped at the clicked row (recall 0.36); the lone red
    click's own discriminant, beside the white pair's, carries the fill down the red cases
    (recall 0.64)."""
    out = run("shelf_can_cases", "row")
    assert out.recall >= 0.5


def test_the_learned_look_calls_no_centre_beyond_the_seeds_reach():
    """The same packs, corners clicked. The learned look is a linear discriminant: on the
    shelf's light edge and the bottles above it, whose brightness features lie far from every
    clicked pack's, it extrapolated to scores above the packs' own (L 40-56 against 1.2-30) and
    carried the fill there (16 suggestions for 8 packs). A centre must now lie within the
    seeds' reach in the look's brightness features (`LearnedLook.within_reach`)."""
    out = run("shelf_cyan_packs", "corners")
    assert out.recall == 1.0
    assert out.count <= 12  # 8 packs; before, 16


def test_a_footprint_cut_by_the_image_past_the_clicks_needs_the_learned_look_there():
    """The same packs, five random clicks (draw 8). Past the clicks a site whose footprint runs
    off the image has no template window, and it was let through on that alone, so presence
    (the nearest seed's look, a material cue) carried the fill onto the edges: 11 suggestions
    for 8 packs. Such a site must now show the learned look's score at its half-way mark
    within the seeds' reach (`Evidence.cut_unseen`)."""
    out = ours_on_photo("shelf_cyan_packs", "random", rng_seed=8)
    assert out.recall == 1.0
    assert out.count <= 10


def test_past_the_clicks_the_learned_look_decides_where_the_first_patch_misses_a_clicked_pack():
    """The same packs, five random clicks (draw 9). The first pack's patch misses two of the
    clicked packs (their print seen otherwise), so the rule of the fill past the clicks did not
    hold and presence alone (the nearest seed's look, a material cue: the shelf is as light as
    the packs) carried the fill over the whole shelf, 59 suggestions for 8 packs. Where the
    learned look is fitted beside the first patch, a site past the clicks must be its centre."""
    out = ours_on_photo("shelf_cyan_packs", "random", rng_seed=9)
    assert out.recall == 1.0
    assert out.count <= 20


def test_the_nearest_packs_look_reached_from_the_shelf_edge_is_no_pack_there():
    """Light-blue multipacks, five random clicks (the third draw). Where the learned look cannot
    tell, the nearest seed's look decided at its best within the site's window: a window on the
    shelf's light edge below the packs reaches their look, and the fill ran along the edge and
    on (15 suggestions for 8 packs, precision 0.53). The look must now peak within the window."""
    out = ours_on_photo("shelf_cyan_packs", "random", rng_seed=9)
    assert out.recall == 1.0
    assert out.count <= 10


def test_a_shelfs_edge_past_the_clicks_is_no_pack():
    """Light-blue multipacks, 2 x 4 under a shelf's white edge, one row clicked. The learned look
    scores the edge alike all along it (a ridge at 1.0-1.3, the packs 0.4-2.5), and a bump on
    the ridge passed as an isolated centre: the fill ran one row up onto the edge (13
    suggestions for 8 packs, precision 0.62). The edge's grey level hardly changes along the
    row (mean derivative 9-15 against the packs' 77-98): a site that is such a straight band
    along a lattice axis is no product's centre."""
    out = run("shelf_cyan_packs", "row")
    assert out.recall == 1.0
    assert out.precision >= 0.85  # 8 of 9 (the ninth, a blue pack of another kind)


def test_a_shelfs_edge_past_the_clicked_corners_is_no_pack():
    """The same packs, their corners clicked: two suggestions stood on the shelf's edge above
    the packs (11 for 8, precision 0.73); a straight band along the rows is no pack's centre."""
    out = run("shelf_cyan_packs", "corners")
    assert out.recall == 1.0
    assert out.count <= 9


def test_an_empty_slot_between_the_clicked_cases_where_the_shelfs_back_shows_is_not_suggested():
    """12-can cases in two liveries, the top row clicked (red, empty slot, white, white). The
    empty slot lies between the clicks, a cell of their index box, and was kept where presence
    cannot tell (neither livery's look speaks for the dark back of the shelf). Its image is
    plain along both rows and columns (mean derivative 11 and 4 against the cases' prints'
    41-106): a cell of the box that plain holds no product."""
    photo = grid_real.load_photo("shelf_can_cases")
    out = run("shelf_can_cases", "row")
    empty = np.array([photo.sites[c] for c in photo.sites if c not in photo.present])
    d = np.linalg.norm(out.uv[:, None] - empty[None], axis=2)
    assert len(empty) == 1 and d.min() > photo.tolerance_px
    assert out.recall >= 0.6


def test_a_pack_of_another_kind_beside_the_clicked_packs_is_not_suggested():
    """Light-blue multipacks, their corners clicked; right of them stands a dark-blue pack of
    another brand, of the same size and within the learned look's reach (whose features leave
    chromaticity out, for mixed flavours), and the fill took it (9 suggestions for 8 packs).
    The four cells between the clicks are all of the clicked packs' colour, so a site beyond
    the clicks of another colour (chromaticity 1.56 spreads from the nearest seed's, the packs
    0.00-0.11) is a product of another kind."""
    out = run("shelf_cyan_packs", "corners")
    assert out.recall == 1.0
    assert out.count == 8


def test_a_pack_of_another_colour_beside_the_clicked_orange_packs_is_not_suggested():
    """Orange multipacks, a corner's neighbours and the far corner clicked; a red pack of
    another kind beside them was suggested (precision 0.89)."""
    out = run("shelf_orange_packs", "neighbours")
    assert out.recall == 1.0
    assert out.precision == 1.0


def test_a_flavour_the_few_clicks_left_out_is_still_found_beyond_them():
    """A rendered tray of mixed flavours on flat depth, five random clicks: one cell between
    them, of the clicks' colours, says nothing of the flavours the clicks left out, and a rule
    resting on it refused a can of another flavour beyond the clicks (11 of 12). The colours
    between the clicks count from COLOUR_CELLS cells on."""
    spec = grid.scene("flat depth (no contrast), mixed flavours", 2)
    _finds_all_twelve(spec)


def _finds_all_twelve(spec) -> None:
    """Five random clicks (seed 7) on the rendered tray of 12 products `spec`: every product has
    a suggestion within the rendered benchmark's tolerance."""
    scan = render_tray_scan(spec)
    truth = np.array([p.centre_world for p in scan.products])
    seeds = click_seeds(scan, "random", 5, np.random.default_rng(7))
    positions, _, _ = grid.run_method(scan, seeds, grid.object_size(spec), "ours")
    d = np.linalg.norm(truth[:, None] - positions[None], axis=2)
    assert len(truth) == 12 and np.all(d.min(axis=1) < grid.TOLERANCE)
