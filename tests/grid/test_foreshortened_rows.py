"""Rows foreshortened by an oblique view on a plane whose pose is assumed (no depth).

nectarine_tray_3 is a tray of nectarines photographed at an angle: on the assumed plane its rows
stand 0.63 footprints apart, below the row spacing floor of 0.8 footprints, so the only spacing
offered was a multiple of it, and the fill stopped after a few sites (issue 9, recall 0.28).
"""

import numpy as np
import pytest

from pickgrid.grid.ours import _fills_rows
from tests.grid.grid_helpers import ours_on_photo


@pytest.mark.parametrize("protocol", ["corners", "neighbours"])
def test_an_obliquely_seen_tray_is_filled_past_its_first_rows(protocol):
    out = ours_on_photo("nectarine_tray_3", protocol)
    assert out.recall >= 0.75
    assert out.precision >= 0.7


def test_a_fraction_of_the_row_spacing_is_refused_where_every_seed_sits_in_every_other_row():
    spacing = 0.04
    seeds = (
        np.array([0.0, 2.0, 4.0, 6.0]) * spacing
    )  # the true spacing is 2 * spacing + np.array([0.0, 0.001, -0.001, 0.002])
    detections = np.arange(-5, 6) * spacing / 2  # rims between rows, half a spacing apart
    y = np.concatenate([seeds, detections])
    is_seed = np.arange(len(y)) < len(seeds)
    assert not _fills_rows(y, is_seed, spacing)  # seeds only in even rows: the alias of 2x
    assert _fills_rows(y, is_seed, 2 * spacing)  # the true spacing: seeds in rows 0, 1, 2, 3
    odd = np.array([0.0, 1.0, 5.0, 6.0]) * spacing
    assert _fills_rows(odd, np.ones(4, dtype=bool), spacing)
    assert not _fills_rows(odd + np.array([0, 0, 0.015, 0]), np.ones(4, dtype=bool), spacing)


def test_one_clicked_row_of_an_obliquely_seen_tray_takes_its_row_spacing_from_the_next_rows():
    # the first row of nectarine_tray_3 clicked (three nectarines): no seed shows the spacing
    # across the rows, the foreshortened spacings (below the floor) were offered only where the
    # seeds fill rows, and the floor's spacing put the lattice's next row between the tray's
    # second and third: the fill stopped after a few sites (recall 0.15, precision 0.75)
    out = ours_on_photo("nectarine_tray_3", "row")
    assert out.recall >= 0.3
    assert out.precision >= 0.75
