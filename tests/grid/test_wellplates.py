"""Well plates seen obliquely in real photographs (benchmarks/data/real/wellplate_*), RGB only.

Plain wells give no template peak to locate them, so the learned look and the row phases carry
the lattice. Each test failed before the change it names (issue 9, the well-plate rows).
"""

import numpy as np
from benchmarks import grid_real

from tests.grid.grid_helpers import ours_on_photo


def run(name: str, protocol: str) -> grid_real.Score:
    return ours_on_photo(name, protocol)


def test_white_wells_the_row_step_is_not_taken_from_the_plastic_between_them():
    """A white 96-well plate on its white frame, its four corners clicked. The nearest seed's
    look calls the white plastic between two wells a product, so before, every candidate step
    along the first row scored one point per node and the smallest won: A1 to A12 as 18 steps,
    not 11 (F1 0.20). A site where no template or depth peak tells must now be a centre of the
    learned look to count: the first row comes out as its 12 wells and nothing between them."""
    photo = grid_real.load_photo("wellplate_white")
    out = run("wellplate_white", "corners")
    row_a = np.array([photo.sites[(0, j)] for j in range(12)])
    pitch = np.linalg.norm(row_a[1:] - row_a[:-1], axis=1).mean()
    d = np.linalg.norm(row_a[:, None] - out.uv[None], axis=2)
    assert np.all(d.min(axis=1) < photo.tolerance_px)  # every well of row A
    # and nothing half a pitch along the row, between two of its wells
    mids = 0.5 * (row_a[1:] + row_a[:-1])
    assert np.all(np.linalg.norm(mids[:, None] - out.uv[None], axis=2).min(axis=1) > 0.3 * pitch)


def test_white_wells_with_a_corners_neighbours_clicked():
    """The same plate, A1, A2, B1 and H12 clicked. Before: F1 0.30 (the row spacing, too, was
    chosen on sites that the nearest seed's look calls white plastic)."""
    assert run("wellplate_white", "neighbours").f1 >= 0.7


def test_a_rectangular_plate_is_not_taken_for_hexagonal_from_peaks_between_its_wells():
    """A clear 12-well plate (3 x 4) on blue cloth, its four corners clicked. The first well's
    patch also matches the rims between wells, half a pitch along the row, and those detections'
    phases made the packing hexagonal: before, the middle row's suggestions sat between wells
    and two more ran off the plate (F1 0.64). The rectangular packing is now also asked of the
    scan."""
    assert run("wellplate_12", "corners").f1 >= 0.9


def test_plain_wells_are_detected_by_the_learned_look_across_an_oblique_plate():
    """A black 96-well plate seen obliquely, A1, A2, B1 and H12 clicked. Plain wells give no
    template and the photograph no depth, so nothing was detected and the steps came from the
    four clicks alone: H12, 11.99 near pitches along its row, was put in column 12 and the
    lattice drifted half a pitch in mid-plate (F1 0.50). The learned look's centres are now the
    detections."""
    assert run("wellplate_black", "neighbours").f1 >= 0.9


def test_one_clicked_row_of_plain_wells_finds_the_row_spacing_on_the_scan():
    """The white plate with its first row clicked: before, the row spacing was a guess from the
    product size (the rows below half a pitch off, F1 0.22); the detected wells give it."""
    assert run("wellplate_white", "row").f1 >= 0.8


def test_the_fill_over_plain_wells_stops_at_the_plate_margin():
    """The white plate with a corner's neighbours clicked: the fill added a column of sites on
    the plate's left margin (white plastic with the row letters) and a few beyond its right edge,
    where presence, from the nearest seed's look, said "white like a well" (precision 0.84). A
    new site on plain products must now be a centre of the learned look."""
    out = run("wellplate_white", "neighbours")
    assert out.precision >= 0.95 and out.recall >= 0.9


def test_clear_wells_past_the_clicks_are_centres_of_the_learned_look():
    """A clear 12-well plate (3 x 4) on blue cloth, its four corners clicked. The first well's
    patch does not match every clicked well (their walls turn with the view), so nothing but
    presence stood past the clicks, and the fill added a site off the plate: 13 suggestions.
    Where the learned look is fitted beside the first patch, such a site must be its centre."""
    out = run("wellplate_12", "corners")
    assert out.recall == 1.0
    assert out.count == 12
