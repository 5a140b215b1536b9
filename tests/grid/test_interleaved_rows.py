"""Rows closer than a product's side interleave: a hexagonal tray is not read as an oblique one.

pink_lady_tray (issue 9) clicked at a corner, its row and column neighbours and the far corner:
the step comes from the first two clicks, where perspective makes the pitch 7-10 % shorter than
across the tray, and that error grows along the row. The row phases then fit a shear of 0.15
steps per row better than the half-pitch shift, an oblique lattice whose next row lies 0.81
product sides away (products cannot overlap so), and the least-squares refit shrank the step
to 48 px for the apples' 52-58 px pitch: the sites fell between apples (F1 0.67).
"""

import numpy as np

from pickgrid.grid.ours import _shift_model
from tests.grid.grid_helpers import ours_on_photo

# the clicks and detections of that request on the assumed plane (metres, e1 along the first
# row, rows downwards at negative e2), weights 2 for a click and 1 for a detection
PINK_XY = np.array(
    [
        [0.0, 0.0],
        [0.0742, 0.0],
        [-0.1233, -0.0624],
        [0.1287, -0.2979],
        [-0.0004, -0.0014],
        [0.1112, -0.1853],
    ]
)
PINK_W = np.array([2.0, 2.0, 2.0, 2.0, 1.0, 1.0])
STEP, ROWS, SIDE = 0.0743, 0.0599, 0.0743


def test_a_shear_that_overlaps_the_products_is_read_as_hexagonal_packing():
    assert _shift_model(PINK_XY, PINK_W, STEP, 0.0, ROWS)[0] == 0.0  # the phases alone: oblique
    assert _shift_model(PINK_XY, PINK_W, STEP, 0.0, ROWS, SIDE) == (0.5, 0.0)


def test_an_oblique_lattice_whose_rows_clear_the_products_stays_oblique():
    q = 0.08  # rows a pitch apart, each shifted 0.3 pitches along: the products do not overlap
    xy = np.array([[0, 0], [q, 0], [-1.3 * q, -q], [0.5 * q, -5 * q], [0.9 * q, -3 * q]])
    w = np.array([2.0, 2.0, 2.0, 2.0, 1.0])
    stagger, sigma = _shift_model(xy, w, q, 0.0, q, 0.075)
    assert stagger == 0.0 and abs(sigma - 0.3) < 0.02


def test_the_pink_tray_clicked_at_a_corners_neighbours_is_filled_on_its_apples():
    out = ours_on_photo("pink_lady_tray", "neighbours")
    assert out.recall >= 0.9  # 0.69 with the oblique lattice
    assert out.f1 >= 0.8
