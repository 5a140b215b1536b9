"""Empty sites that look alike: a tray's empty cups, told apart from the products by the array itself.

An empty cell of a moulded tray (a silver or dark lining) is matched by the products' outline and
lies within the clicked products' spread of looks when that spread is wide (red and yellow fruit),
and the learned look is between "a centre" and "not a centre" there. What tells it is that the
empty cells look like *each other*: a compact group of sites away from every seed. `split_empty`
finds that group among the sites of a finished extent with a two-group clustering in which the
seeds are held in the products' group (each site goes to the nearer of its nearest seed and the
other group's mean).

The group is only believed where the learned look speaks for the products' group (most of its
sites past the seeds are centres), and of its sites only those the learned look does not call a
centre are dropped: on an array whose learned look misses many products (caps of many colours)
nothing is dropped.
"""

from __future__ import annotations

import numpy as np

SPLIT_ROUNDS = 10  # reassignment rounds of the two-group clustering at most
PRODUCT_CENTRE_SHARE = 0.65  # share of the products' group (past the seeds) called centres
EMPTY_NOT_CENTRE_SHARE = 0.5  # share of the empty group the learned look must not call centres
MIN_GROUP = 4  # sites in the empty group at least


def _rms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """RMS difference over the last axis of broadcast arrays `a` and `b`."""
    return np.sqrt(np.mean((a - b) ** 2, axis=-1))


def split_empty(z: np.ndarray, is_seed: np.ndarray) -> np.ndarray:
    """(K,) bool: the sites of the group away from the seeds, among sites with descriptors `z`
    (K, F) float (feature spreads), `is_seed` (K,) bool holding the clicked products. The group
    starts at the site farthest from every seed; a site joins it when it is nearer to the group's
    mean than to its nearest seed. Empty when there are fewer than two sites past the seeds."""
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
    group[np.argmax(np.where(free, d_seed, -np.inf))] = True
    for _ in range(SPLIT_ROUNDS):
        nearer = free & (_rms(z, z[group].mean(axis=0)) < d_seed)
        if np.array_equal(nearer, group) or not nearer.any():
            break
        group = nearer
    return group if group.sum() >= MIN_GROUP else np.zeros(len(z), dtype=bool)


def empty_lookalikes(z: np.ndarray, is_seed: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(K,) bool: sites to drop as empty, for sites with descriptors `z` (K, F), `is_seed` (K,)
    bool and `centre` (K,) bool (the learned look calls the site a product's centre). A site of
    `split_empty`'s group that is no centre, where the learned look calls at least
    PRODUCT_CENTRE_SHARE of the other group's sites past the seeds centres."""
    centre = np.asarray(centre, dtype=bool)
    group = split_empty(z, is_seed)
    none = np.zeros(len(centre), dtype=bool)
    rest = ~group & ~np.asarray(is_seed, dtype=bool)
    if group.sum() < MIN_GROUP or not rest.any() or group.sum() >= (~group).sum():
        return none  # the products are the array's larger part
    if float(np.mean(centre[rest])) < PRODUCT_CENTRE_SHARE:
        return none  # the learned look does not speak for the products' group
    if float(np.mean(~centre[group])) < EMPTY_NOT_CENTRE_SHARE:
        return none  # nor against the other group
    return group & ~centre
