"""Empty sites that look alike: a tray's empty cups, told apart from the products by the array itself.

An empty cell of a moulded tray (a silver or dark lining) is matched by the products' outline and
lies within the clicked products' spread of looks when that spread is wide (red and yellow fruit),
and the learned look is between "a centre" and "not a centre" there. What tells it is that the
empty cells look like *each other*: a compact group of sites away from every seed. `split_empty`
finds that group among the sites of a finished extent with a two-group clustering in which the
seeds are held in the products' group (each site goes to the nearer of its nearest seed and the
other group's mean).

The group is only believed where the learned look speaks for the products' group (most of its
sites past the seeds are centres) and against the group (many of its sites are no centre, or a
compact group scores below the products nearly always or is mostly no centre or a centre whose
products' look is borrowed), and of its sites only those the learned
look does not call a centre are dropped, or that it calls one while the products' look there is
only the neighbours' (it rises past the site's window): on an array whose learned look misses
many products (caps of many colours) nothing is dropped.

An empty cup or two among the fruit are too few for that group; `colour_outliers` takes them
where their colour is unlike the whole array's: beyond the clicked products' colour reach, and
well beyond that of every other site (fruit of mixed colours or seen in another light spread
towards it, and then the colour does not tell).
"""

from __future__ import annotations

import numpy as np

SPLIT_ROUNDS = 10  # reassignment rounds of the two-group clustering at most
SPLIT_STARTS = 3  # starts tried: a start whose group stays below MIN_GROUP was an outlier
PRODUCT_CENTRE_SHARE = 0.65  # share of the products' group (past the seeds) called centres
EMPTY_NOT_CENTRE_SHARE = 0.5  # share of the empty group the learned look must not call centres
SCORE_ORDER = 0.8  # share of (empty, product) site pairs the learned look scores in that order
GROUP_SPREAD = 0.9  # feature spreads: RMS distance of the group's sites to its mean, below
MIN_GROUP = 4  # sites in the empty group at least
COLOUR_GAP = 2.0  # a colour outlier lies this many times farther than every other site, at least


def _rms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """RMS difference over the last axis of broadcast arrays `a` and `b`."""
    return np.sqrt(np.mean((a - b) ** 2, axis=-1))


def split_empty(z: np.ndarray, is_seed: np.ndarray) -> np.ndarray:
    """(K,) bool: the sites of the group away from the seeds, among sites with descriptors `z`
    (K, F) float (feature spreads), `is_seed` (K,) bool holding the clicked products. The group
    starts at the site farthest from every seed; a site joins it when it is nearer to the group's
    mean than to its nearest seed. A start whose group stays below MIN_GROUP sites is an outlier
    (the box's cardboard past a tray): its sites are set aside and the farthest site left starts
    again, SPLIT_STARTS times at most. Empty when no group of MIN_GROUP sites forms."""
    z = np.asarray(z, dtype=float)
    is_seed = np.asarray(is_seed, dtype=bool)
    if z.ndim != 2 or is_seed.shape != (len(z),):
        raise ValueError(
            f"expected (K, F) descriptors and (K,) seeds, got {z.shape}, {is_seed.shape}"
        )
    group = np.zeros(len(z), dtype=bool)
    free = ~is_seed
    if free.sum() < MIN_GROUP or not is_seed.any():
        return group
    d_seed = _rms(z[:, None], z[is_seed][None]).min(axis=1)
    tried = np.zeros(len(z), dtype=bool)
    for _ in range(SPLIT_STARTS):
        if not (free & ~tried).any():
            break
        group = np.zeros(len(z), dtype=bool)
        group[np.argmax(np.where(free & ~tried, d_seed, -np.inf))] = True
        for _ in range(SPLIT_ROUNDS):
            nearer = free & ~tried & (_rms(z, z[group].mean(axis=0)) < d_seed)
            if np.array_equal(nearer, group) or not nearer.any():
                break
            group = nearer
        if group.sum() >= MIN_GROUP:
            return group
        tried |= group
    return np.zeros(len(z), dtype=bool)


def empty_lookalikes(
    z: np.ndarray,
    is_seed: np.ndarray,
    centre: np.ndarray,
    score: np.ndarray,
    borrowed: np.ndarray | None = None,
) -> np.ndarray:
    """(K,) bool: sites to drop as empty, for sites with descriptors `z` (K, F), `is_seed` (K,)
    bool, `centre` (K,) bool (the learned look calls the site a product's centre), `score`
    (K,) float (its calibrated score there, NaN unknown) and `borrowed` (K,) bool (the products'
    look the site's window shows is a neighbour's: it rises past the window; default none): the
    sites of `split_empty`'s group that are no centre, or a centre whose products' look is
    borrowed, where the group has at least MIN_GROUP sites and is the array's smaller part,
    the learned look calls at least PRODUCT_CENTRE_SHARE of the other group's sites past the
    seeds centres, and it speaks against the group: it calls at least EMPTY_NOT_CENTRE_SHARE of
    the group no centre, or the group is compact (spread below GROUP_SPREAD) and either scored
    below the other group in at least SCORE_ORDER of the (group, other) pairs or at least
    EMPTY_NOT_CENTRE_SHARE of it would be dropped (no centre, or a borrowed centre)."""
    centre = np.asarray(centre, dtype=bool)
    score = np.nan_to_num(np.asarray(score, dtype=float), nan=-np.inf)
    group = split_empty(z, is_seed)
    none = np.zeros(len(centre), dtype=bool)
    rest = ~group & ~np.asarray(is_seed, dtype=bool)
    if group.sum() < MIN_GROUP or not rest.any() or group.sum() >= (~group).sum():
        return none  # the products are the array's larger part
    if float(np.mean(centre[rest])) < PRODUCT_CENTRE_SHARE:
        return none  # the learned look does not speak for the products' group
    # a centre of the learned look stays, unless the products' look at it is a neighbour's: an
    # empty cup shaped like the fruit, the fruit's colour only at its window's edge
    kept = centre if borrowed is None else centre & ~np.asarray(borrowed, dtype=bool)
    if float(np.mean(~centre[group])) < EMPTY_NOT_CENTRE_SHARE:
        order = float(np.mean(score[group][:, None] < score[rest][None]))
        spread = float(np.sqrt(np.mean(_rms(z[group], z[group].mean(axis=0)) ** 2)))
        # a compact group is also believed where most of it would be dropped: no centre, or a
        # centre with a borrowed look (an empty cup's lining curves like a fruit)
        against = order >= SCORE_ORDER or float(np.mean(~kept[group])) >= EMPTY_NOT_CENTRE_SHARE
        if not against or spread >= GROUP_SPREAD:
            return none  # nor against the other group
    return group & ~kept


def colour_outliers(ratio: np.ndarray, is_seed: np.ndarray, borrowed: np.ndarray) -> np.ndarray:
    """(K,) bool: the sites whose colour is unlike the whole array's, too few (under MIN_GROUP)
    for `empty_lookalikes`' group, and whose products' look is a neighbour's: an empty cup or two
    among fruit of one colour that the learned look calls centres (the fruit's rim beside them).
    ratio (K,) float is each site's colour distance from the clicked products' over their colour
    reach (`Evidence.colour_ratio`; NaN unknown), `is_seed` (K,) bool, `borrowed` (K,) bool the
    sites the learned look calls centres whose products' look rises past their window
    (`Evidence.look_borrowed`). A site is an outlier when its ratio is above 1 (a colour none of
    the seeds has) and above COLOUR_GAP times that of every other site past the seeds that is
    not one: the rest of the array has the seeds' colour, so the colour tells there (fruit seen
    in another light, or of mixed colours, spread up to the outlier, and nothing is dropped). A
    product of a flavour no seed has is kept: its look is its own (it peaks in its window), and
    the learned look need not call it a centre."""
    ratio = np.nan_to_num(np.asarray(ratio, dtype=float), nan=0.0)
    free = ~np.asarray(is_seed, dtype=bool)
    off = free & (ratio > 1.0)
    none = np.zeros(len(ratio), dtype=bool)
    if not off.any() or off.sum() >= MIN_GROUP:
        return none
    rest = ratio[free & ~off]
    inner = float(rest.max()) if len(rest) else 0.0
    return off & (ratio > COLOUR_GAP * inner) & np.asarray(borrowed, dtype=bool)
