"""Empty cups of a moulded fruit tray: told by looking alike to each other, away from the seeds."""

import numpy as np
import pytest

from pickgrid.grid.empties import colour_outliers, empty_lookalikes, split_empty
from tests.grid.grid_helpers import ours_on_photo


def _tray(rng: np.random.Generator, n_red=12, n_yellow=10, n_empty=8):
    """Descriptors (K, 7) of red and yellow fruit (two seeds each) and a compact group of empty
    cups lying between the two fruit looks on average but off both in chromaticity."""
    red = rng.normal([5.0, 6.0, 6.0, 5.0, 2.0, 2.0, 4.5], 0.25, (n_red, 7))
    yellow = rng.normal([5.3, 3.8, 6.8, 3.5, 1.6, 2.2, 3.4], 0.25, (n_yellow, 7))
    empty = rng.normal([3.6, 4.8, 5.2, 4.4, 1.2, 4.0, 4.0], 0.25, (n_empty, 7))
    z = np.vstack([red, yellow, empty])
    is_seed = np.zeros(len(z), dtype=bool)
    is_seed[[0, 1, n_red, n_red + 1]] = True
    truth_empty = np.zeros(len(z), dtype=bool)
    truth_empty[n_red + n_yellow :] = True
    return z, is_seed, truth_empty


def test_the_empty_cups_form_the_group_away_from_the_seeds():
    z, is_seed, empty = _tray(np.random.default_rng(0))
    assert np.array_equal(split_empty(z, is_seed), empty)


def _scores(centre: np.ndarray) -> np.ndarray:
    return np.where(centre, 1.5, -0.5)


def test_empty_cups_the_learned_look_does_not_call_centres_are_dropped():
    z, is_seed, empty = _tray(np.random.default_rng(1))
    centre = ~empty
    centre[-2:] = True  # two empty cups the learned look calls centres stay
    drop = empty_lookalikes(z, is_seed, centre, _scores(centre))
    assert np.array_equal(drop, empty & ~centre)


def test_empty_cups_called_centres_go_where_the_fruit_look_there_is_the_neighbours():
    """Two empty cups the learned look calls centres stay, unless the fruit's look their windows
    show rises past the window (a neighbour's); a product with a borrowed look stays: it is not in
    the empty cups' group."""
    z, is_seed, empty = _tray(np.random.default_rng(1))
    centre = ~empty
    centre[-2:] = True
    borrowed = np.zeros(len(z), dtype=bool)
    borrowed[-1] = True  # one of the two cups called centres
    borrowed[2] = True  # a red fruit
    drop = empty_lookalikes(z, is_seed, centre, _scores(centre), borrowed)
    expected = empty & ~centre
    expected[-1] = True
    assert np.array_equal(drop, expected)


def test_a_compact_group_scored_below_the_fruit_is_dropped_though_mostly_called_centres():
    """The learned look calls 6 of 8 empty cups centres, but scores every cup below every fruit:
    the two it calls no centre go."""
    z, is_seed, empty = _tray(np.random.default_rng(4))
    centre = np.ones(len(z), dtype=bool)
    centre[-2:] = False
    score = np.where(empty, 1.1, 2.0)
    score[-2:] = 0.2
    drop = empty_lookalikes(z, is_seed, centre, score)
    assert np.array_equal(drop, empty & ~centre)
    # scored like the fruit, the same group says nothing
    assert not empty_lookalikes(z, is_seed, centre, np.where(centre, 2.0, 1.9)).any()


def test_nothing_is_dropped_where_the_learned_look_misses_the_products():
    """Caps of many colours: the learned look calls few products centres, so it cannot speak
    for the products' group, and no group is dropped."""
    z, is_seed, empty = _tray(np.random.default_rng(2))
    centre = np.zeros(len(z), dtype=bool)
    centre[::3] = True
    assert not empty_lookalikes(z, is_seed, centre, _scores(centre)).any()


def test_a_group_larger_than_the_products_is_not_taken_for_empty_cups():
    """One clicked row seen otherwise than the rows beyond it: the rows beyond form the larger
    group, which is the array, not its empty cups."""
    z, is_seed, empty = _tray(np.random.default_rng(3), n_red=4, n_yellow=4, n_empty=14)
    centre = ~empty
    assert not empty_lookalikes(z, is_seed, centre, _scores(centre)).any()


def test_descriptors_of_the_wrong_shape_are_refused():
    with pytest.raises(ValueError, match="expected"):
        split_empty(np.zeros(5), np.zeros(5, dtype=bool))


@pytest.mark.parametrize(("name", "before"), [("nectarine_tray", 0.64), ("nectarine_tray_2", 0.53)])
def test_empty_cups_of_a_fruit_tray_get_no_suggestions(name, before):
    """Corners clicked. Before: precision 0.64 and 0.53, a suggestion on most empty cups."""
    out = ours_on_photo(name, "corners")
    assert out.precision >= before + 0.15
    assert out.recall >= 0.9


def test_empty_cups_are_dropped_where_the_learned_look_calls_fewer_fruit_centres():
    """A corner's neighbours clicked: the learned look calls 73 % of the fruit past the seeds
    centres (not 80 %). Before: precision 0.56, F1 0.71. Recall 0.875 since the oblique index
    box's cells past the seeds' hull where presence cannot tell are dropped (F1 0.80 -> 0.84)."""
    out = ours_on_photo("nectarine_tray_2", "neighbours")
    assert out.precision >= 0.68
    assert out.recall >= 0.85


def test_empty_cups_are_dropped_where_the_learned_look_calls_most_of_them_centres():
    """Random clicks (the second draw): the learned look calls more than half of the empty cups
    centres, but scores the cups below the fruit in 87 % of pairs. Before: precision 0.30,
    recall 0.29 on this draw."""
    out = ours_on_photo("nectarine_tray", "random", rng_seed=8)
    assert out.precision >= 0.55
    assert out.recall >= 0.45


@pytest.mark.parametrize(
    ("name", "protocol", "before", "after", "kept"),
    [
        ("nectarine_tray", "row", 0.50, 0.55, 0.75),
        # recall 0.79 with this rule alone; the fill's located pitch (test_fruit_trays) costs
        # this row 0.08 of it beside the rule (F1 0.64 before both, 0.69 alone, 0.63 with both)
        ("nectarine_tray_2", "row", 0.54, 0.56, 0.70),
        ("peach_tray", "corners", 0.79, 0.88, 0.75),
    ],
)
def test_a_window_that_reaches_the_fruit_beside_an_empty_cup_does_not_make_it_a_product(
    name, protocol, before, after, kept
):
    """Where the learned look cannot tell, the nearest seed's look decides alone, at its best in
    the site's window; at an empty cup that window reaches the fruit beside it, whose look goes
    on rising past the window's edge. The look counts only where it peaks within the window.
    Before: precision `before` (a suggestion on most empty cups the fill reached); the fruit is
    kept (recall `kept`; 0.74 on the nectarines' row before)."""
    out = ours_on_photo(name, protocol)
    assert out.precision >= after
    assert out.recall >= kept


@pytest.mark.parametrize(
    ("protocol", "rng_seed", "before"), [("corners", 7, 0.81), ("random", 9, 0.71)]
)
def test_empty_cups_the_learned_look_calls_centres_go_where_their_fruit_look_is_borrowed(
    protocol, rng_seed, before
):
    """Nectarines: the empty cups' group is told, but the learned look calls some cups centres
    (their lining curves like a fruit), and those stayed. At such a cup the fruit's look is at its
    best on the window's edge, and rises past it (the neighbouring fruit's). Before: precision
    `before`."""
    out = ours_on_photo("nectarine_tray", protocol, rng_seed=rng_seed)
    assert out.precision >= before + 0.08
    assert out.recall >= 0.9


def test_an_outlier_past_the_array_does_not_take_the_empty_cups_group_start():
    """Two sites on the box's green cardboard past the tray lie farther from every seed than the
    empty cups: the group started there held those two only (below MIN_GROUP), and the cups were
    never grouped. A start whose group stays too small is set aside and the next farthest tried."""
    rng = np.random.default_rng(5)
    z, is_seed, empty = _tray(rng)
    cardboard = rng.normal([2.7, 8.5, 4.2, 9.0, 3.2, 2.2, 10.0], 0.2, (2, 7))
    z = np.vstack([z, cardboard])
    is_seed = np.concatenate([is_seed, [False, False]])
    empty = np.concatenate([empty, [False, False]])
    assert np.array_equal(split_empty(z, is_seed), empty)
    centre = ~empty
    drop = empty_lookalikes(z, is_seed, centre, _scores(centre))
    assert np.array_equal(drop, empty)


def test_a_compact_group_mostly_of_borrowed_centres_is_dropped_though_scored_like_the_fruit():
    """One row of nectarines clicked: the learned look calls 7 of 10 empty cups centres and scores
    them below the fruit in only 76 % of pairs, so the group was not believed; but at 5 of those
    7 the fruit's look is borrowed (it rises past the window). A compact group most of whose
    sites would be dropped (no centre, or a centre with a borrowed look) is believed too."""
    rng = np.random.default_rng(6)
    z, is_seed, empty = _tray(rng)
    centre = np.ones(len(z), dtype=bool)
    centre[-2:] = False
    score = rng.uniform(0.0, 2.0, len(z))  # cups and fruit scored alike
    borrowed = np.zeros(len(z), dtype=bool)
    borrowed[-7:-2] = True  # 5 of the 6 empty cups called centres
    borrowed[3] = True  # a fruit: not in the group, it stays
    assert float(np.mean(score[empty][:, None] < score[~empty & ~is_seed][None])) < 0.8
    drop = empty_lookalikes(z, is_seed, centre, score, borrowed)
    assert np.array_equal(drop, empty & (~centre | borrowed))
    # without the borrowed looks the look does not speak against the group: nothing is dropped
    assert not empty_lookalikes(z, is_seed, centre, score).any()


@pytest.mark.parametrize(("name", "before"), [("nectarine_tray", 0.62), ("nectarine_tray_2", 0.60)])
def test_empty_cups_beyond_one_clicked_row_get_no_suggestions(name, before):
    """One row clicked. Before: precision 0.62 and 0.60, the empty cups' group either never
    formed (the box's cardboard past the tray took its start) or was not believed (the look
    calls most cups centres and scores them like the fruit, but their fruit look is borrowed)."""
    out = ours_on_photo(name, "row")
    assert out.precision >= before + 0.12
    assert out.recall >= 0.74


def _colour_ratios() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Colour ratios (K,) of a tray of red apples (seeds 0-2, the rest within a tenth of the
    seeds' colour reach) with one empty cup (its silver lining 1.2 reaches off) that the learned
    look calls a centre with the apples' look borrowed from its neighbour, `is_seed`, and
    `borrowed` (every apple and the cup: the rule must ask the colour too)."""
    ratio = np.array([0.0, 0.0, 0.0, 0.05, 0.08, 0.02, 1.2, 0.06])
    is_seed = np.zeros(len(ratio), dtype=bool)
    is_seed[:3] = True
    return ratio, is_seed, np.ones(len(ratio), dtype=bool)


def test_a_lone_cup_of_a_colour_no_fruit_has_is_an_outlier():
    ratio, is_seed, borrowed = _colour_ratios()
    assert np.array_equal(colour_outliers(ratio, is_seed, borrowed), ratio > 1.0)


def test_a_product_of_a_flavour_no_seed_has_keeps_its_own_look():
    """A pack of another flavour looks like itself in its window (its look is not borrowed)."""
    ratio, is_seed, borrowed = _colour_ratios()
    borrowed[6] = False
    assert not colour_outliers(ratio, is_seed, borrowed).any()


def test_fruit_whose_colours_spread_up_to_the_odd_one_keep_it():
    """Fruit seen in another light (or of mixed colours) spread towards the site off the seeds'
    colour: no gap, so the colour does not tell there."""
    ratio, is_seed, borrowed = _colour_ratios()
    ratio[3:6] = [0.4, 0.7, 0.9]
    assert not colour_outliers(ratio, is_seed, borrowed).any()


def test_four_cups_or_more_are_left_to_the_empty_group_and_seeds_never_drop():
    ratio, is_seed, borrowed = _colour_ratios()
    ratio[3:6] = 1.5
    assert not colour_outliers(ratio, is_seed, borrowed).any()  # `empty_lookalikes`' job
    ratio, is_seed, borrowed = _colour_ratios()
    ratio[0] = 3.0  # a clicked apple in a light of its own
    assert np.array_equal(colour_outliers(ratio, is_seed, borrowed), (ratio > 1.0) & ~is_seed)
    nothing = np.full(3, np.nan)
    assert not colour_outliers(nothing, np.zeros(3, dtype=bool), np.ones(3, dtype=bool)).any()


@pytest.mark.parametrize("protocol", ["neighbours", "row"])
def test_a_lone_empty_cup_among_red_apples_gets_no_suggestion(protocol):
    """Red apples in a black tray, large cups: the fill reaches one empty cup (its silver lining),
    too few for the empty cups' group; the learned look calls it a centre (the apple's rim beside
    it, a quarter footprint off). Before: precision 0.71 (5 of 7), F1 0.77."""
    out = ours_on_photo("red_apple_tray", protocol)
    assert out.precision >= 0.8
    assert out.recall >= 0.8
