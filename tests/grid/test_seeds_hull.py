"""The seeds' index box on an oblique lattice: its acute corners run past a tray's edges."""

import numpy as np

from pickgrid.grid.lattice import PlaneLattice
from pickgrid.grid.ours import _outside_seeds_hull
from tests.grid.grid_helpers import ours_on_photo


def _box(ij: np.ndarray) -> np.ndarray:
    (i0, j0), (i1, j1) = ij.min(axis=0), ij.max(axis=0)
    return np.array([(i, j) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)])


def _oblique() -> PlaneLattice:
    """Axes 120 degrees apart: a hexagonal packing read along two of its directions."""
    return PlaneLattice(np.zeros(2), np.array([1.0, 0.0]), np.array([-0.5, 0.866]))


def test_the_acute_corners_of_an_oblique_box_lie_outside_the_seeds_hull():
    # seeds at the four corners of a rectangular patch of hexagonal packing (rows along A1)
    seeds = np.array([(0, 0), (3, 0), (2, 4), (5, 4)])
    box = _box(seeds)
    out = _outside_seeds_hull(_oblique(), seeds, box)
    # the parallelogram's acute corners: far from every row's span
    assert out[(box == (0, 4)).all(axis=1)].all() and out[(box == (5, 0)).all(axis=1)].all()
    # the seeds' own cells and the rows between them are inside
    assert not out[(box[:, None] == seeds[None]).all(axis=2).any(axis=1)].any()
    assert not out[(box == (2, 2)).all(axis=1)].any()


def test_a_rectangular_lattice_or_a_triangle_of_seeds_keeps_the_whole_box():
    seeds = np.array([(0, 0), (3, 0), (2, 4), (5, 4)])
    rect = PlaneLattice(np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    assert not _outside_seeds_hull(rect, seeds, _box(seeds)).any()
    three = seeds[:3]  # a triangle says nothing of the array's fourth corner
    assert not _outside_seeds_hull(_oblique(), three, _box(three)).any()


def test_pink_lady_tray_corners_keeps_off_the_wrap_and_the_box_wall():
    # Pink Lady apples in a white hexagonal tray, bubble wrap over its lower left, the box's pink
    # wall on its right: the index box of the clicked corners ran under the wrap and up the wall
    # (precision 0.46), where presence cannot tell
    out = ours_on_photo("pink_lady_tray", "corners")
    assert out.precision >= 0.55
    assert out.recall >= 0.9
