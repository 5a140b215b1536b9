"""`Evidence.banded`: a straight band along a lattice axis (a shelf's edge) is no product's centre."""

import numpy as np

from tests.grid.grid_helpers import grey_evidence


def _shelf(rng: np.random.Generator) -> np.ndarray:
    """A row of four printed 18 px packs (random blocks of 3 px) under a plain light band whose
    edges run along the row, on a dark back."""
    img = np.full((60, 100), 40.0)
    for k in range(4):
        blocks = rng.uniform(30, 220, size=(6, 6))
        img[30:48, 5 + 22 * k : 23 + 22 * k] = np.kron(blocks, np.ones((3, 3)))
    img[10:24, :] = 210.0  # the shelf's edge
    img[10:12, :] = 150.0  # its rounded lip
    return img


def test_a_plain_band_along_the_row_is_banded_and_the_packs_are_not():
    img = _shelf(np.random.default_rng(3))
    ev = grey_evidence(img, 18.0)
    seeds = np.array([[14.0, 39.0], [36.0, 39.0]])
    dirs = np.array([[1.0, 0.0], [0.0, 1.0]])
    packs = np.array([[58.0, 39.0], [80.0, 39.0]])
    band = np.array([[30.0, 13.0], [70.0, 14.0]])
    assert not np.any(ev.banded(packs, dirs, seeds))
    assert np.all(ev.banded(band, dirs, seeds))


def test_plain_products_make_no_band_of_a_plain_site():
    """Where the clicked products are plain themselves, the seeds' own least gradient is low and
    a plain site is not told from them."""
    img = np.full((40, 100), 40.0)
    for k in range(4):
        img[10:28, 5 + 22 * k : 23 + 22 * k] = 200.0
    ev = grey_evidence(img, 18.0)
    seeds = np.array([[14.0, 19.0], [36.0, 19.0]])
    dirs = np.array([[1.0, 0.0], [0.0, 1.0]])
    assert not np.any(ev.banded(np.array([[58.0, 19.0], [80.0, 19.0]]), dirs, seeds))


def test_a_hole_is_plain_along_every_axis_a_band_along_one():
    """`every`: the shelf's back through an empty slot is plain both ways; a shelf's edge only
    along the row (its lip changes the grey level across it)."""
    img = _shelf(np.random.default_rng(5))
    img[30:48, 49:67] = 40.0  # the third pack taken away: the dark back shows
    ev = grey_evidence(img, 18.0)
    seeds = np.array([[14.0, 39.0], [36.0, 39.0]])
    dirs = np.array([[1.0, 0.0], [0.0, 1.0]])
    assert np.all(ev.banded(np.array([[58.0, 39.0]]), dirs, seeds, every=True))
    assert not np.any(ev.banded(np.array([[30.0, 12.0]]), dirs, seeds, every=True))
    assert np.all(ev.banded(np.array([[30.0, 12.0]]), dirs, seeds))
