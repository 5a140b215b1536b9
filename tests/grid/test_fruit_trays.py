"""Fruit in the cups of a moulded tray, photographed close and obliquely (issue 9, real photographs).

The fruit sits off its cup's lattice point and the view's perspective changes the pitch across
the tray, so a product is found where it is seen, not where one lattice puts it.
"""

import numpy as np
import pytest
from benchmarks import grid_real

from pickgrid.grid import suggest_grid
from tests.grid.grid_helpers import ours_on_photo


def test_two_clicks_in_a_row_do_not_make_the_first_peach_the_judge_of_every_peach():
    # two peaches of the first row clicked: the first one's patch matches the second, one match
    # of one, which made it the rule for every site of the fill ("it locates every product"),
    # though it locates 7 of the 28 peaches; the fill stopped after one peach (recall 0.07)
    out = ours_on_photo("peach_tray_3", "row")
    assert out.recall >= 0.25
    assert out.precision >= 0.5


@pytest.mark.parametrize(
    ("name", "recall", "precision"), [("peach_tray_3", 0.35, 0.65), ("plant_pots", 0.87, 0.97)]
)
def test_a_site_the_fill_placed_on_the_learned_centre_keeps_its_place(name, recall, precision):
    # a site no template located in the fill is placed on the learned look's centre; the final
    # snap's wider search then took it to a peak of the first seed's patch on a part of the
    # product that resembles the first one's print, or onto its neighbour (one row clicked:
    # peaches recall 0.32 / precision 0.56, plant pots 0.83 / 0.94 before)
    out = ours_on_photo(name, "row")
    assert out.recall >= recall
    assert out.precision >= precision


def test_the_fill_steps_on_by_the_pitch_of_the_products_it_located():
    # one row of nectarines clicked: the fill stepped on from each located nectarine by the
    # lattice's step, which the far end of the tray outgrows (perspective), so the sites there
    # drifted off the fruit; the step between the two located products behind a site follows
    # the pitch where the fill is (recall 0.74 before; 0.81 alone, 0.77 beside the empty cups'
    # window rule, which drops a few fruit whose window holds a cup's lining too)
    out = ours_on_photo("nectarine_tray", "row")
    assert out.recall >= 0.77


def test_two_cells_snapped_onto_one_peach_give_one_suggestion():
    # the lattice does not fit the tray (perspective), so two cells of the fill ended on one
    # peach, 0.1 and 0.15 footprints apart
    photo = grid_real.load_photo("peach_tray_3")
    cells = grid_real.seed_cells(photo, "neighbours", np.random.default_rng(7))
    seeds = grid_real.click_seeds(photo, cells)
    result = suggest_grid(photo.rgb, photo.depth_m, photo.camera, seeds, photo.object_size)
    pos = np.array([s["position"] for s in result.suggestions])
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2) + np.eye(len(pos))
    assert d.min() >= 0.3 * min(photo.object_size[:2])
