"""Fruit in the cups of a moulded tray, photographed close and obliquely (issue 9, real photographs).

The fruit sits off its cup's lattice point and the view's perspective changes the pitch across
the tray, so a product is found where it is seen, not where one lattice puts it.
"""

from tests.grid.grid_helpers import ours_on_photo


def test_two_clicks_in_a_row_do_not_make_the_first_peach_the_judge_of_every_peach():
    # two peaches of the first row clicked: the first one's patch matches the second, one match
    # of one, which made it the rule for every site of the fill ("it locates every product"),
    # though it locates 7 of the 28 peaches; the fill stopped after one peach (recall 0.07)
    out = ours_on_photo("peach_tray_3", "row")
    assert out.recall >= 0.25
    assert out.precision >= 0.5
