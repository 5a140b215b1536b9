"""The step along the first row, checked by two seeds that share another row.

pink_lady_tray (issue 9), random clicks (the benchmark's third draw): the first two clicks lie
two cups apart in one row, with an empty white cup between them. Their distance and its half are
both candidates of the step; the scan saw no apple at the midpoint and took the double step, and
the lattice held every other apple (recall 0.38), although two other clicks stand one cup apart
in a row of their own.
"""

import numpy as np

from pickgrid.grid.ours import _pairs_fit, _pairs_in_rows
from tests.grid.grid_helpers import ours_on_photo


def test_two_seeds_of_another_row_refuse_a_step_that_puts_them_between_two_cells():
    s = 0.075
    # the first row's two clicks two steps apart, one click a row up, two a row down one step
    # apart (3 % longer there: perspective) and one more four steps along that row
    xy = np.array(
        [[0, 0], [2 * s, 0], [0.5 * s, 0.062], [-s, -0.124], [0.03 * s, -0.126], [3 * s, -0.12]]
    )
    pairs = _pairs_in_rows(xy, 0.35 * s, 2.5 * s)  # the far one is past the reach
    np.testing.assert_allclose(pairs, [1.03 * s])
    assert _pairs_fit(pairs, s)
    assert not _pairs_fit(pairs, 2 * s)  # half a step: between two cells
    assert not _pairs_fit(np.array([0.3 * s]), s)  # no whole step at all


def test_the_pink_tray_with_an_empty_cup_between_the_first_two_clicks_keeps_its_pitch():
    out = ours_on_photo("pink_lady_tray", "random", rng_seed=9)
    assert out.recall >= 0.85  # 0.38 with the double step
