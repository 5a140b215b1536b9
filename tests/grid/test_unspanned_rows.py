"""Rows past one clicked row: the first seed's patch is cut in the clicked row's light only.

A clear 12-well plate photographed obliquely, one row of four wells clicked: the first well's
patch does not locate the wells of the rows below (their rims and reflections look otherwise),
so the "sharp" rule of `extent` stopped the fill at the clicked row and one column. A site past
the clicks along the axis they do not span is now also located by an accepted neighbour's own
patch (`Evidence.patch_match`), and looked at again once more of its neighbours are accepted
(issue 9, real photographs).
"""

import numpy as np

from tests.grid.grid_helpers import grey_evidence, ours_on_photo


def _ring(img: np.ndarray, u: float, v: float, gain: float, offset: float) -> None:
    """Draw a well's bright rim and dark centre at (u, v), its contrast scaled by `gain`."""
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    r = np.hypot(xx - u, yy - v)
    img[(r > 6) & (r < 9)] = offset + gain * 100.0
    img[r <= 3] = offset + gain * 10.0


def test_a_neighbours_patch_locates_a_product_seen_in_other_light():
    img = np.full((80, 120), 60.0)
    _ring(img, 30.0, 40.0, 1.0, 60.0)
    _ring(img, 83.0, 42.0, 0.5, 90.0)  # the next well, dimmer, 3 px off the lattice
    ev = grey_evidence(img, 18.0)
    at, ncc = ev.patch_match(np.array([[30.0, 40.0]]), np.array([[80.0, 40.0]]), 0.35)
    assert ncc[0] > 0.9
    np.testing.assert_allclose(at[0], [83.0, 42.0], atol=1.0)
    # a plain patch (the table) tells nothing
    _, plain = ev.patch_match(np.array([[100.0, 12.0]]), np.array([[30.0, 40.0]]), 0.35)
    assert np.isnan(plain[0])


def test_one_clicked_row_of_a_clear_plate_reaches_the_rows_beyond():
    out = ours_on_photo("wellplate_12", "row")
    assert out.recall >= 0.9  # 6 of 12 wells before
    assert out.precision >= 0.8
