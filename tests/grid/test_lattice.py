"""Period and lattice estimates from incomplete, noisy positions."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from pickgrid.grid.lattice import (
    PlaneLattice,
    PlaneWarp,
    fit_lattice_2d,
    fit_step,
    integer_indices,
    period_candidates,
    rayleigh,
)
from pickgrid.grid.ours import _warp_smooth


def test_rayleigh_of_two_points_is_the_cosine_comb():
    f = np.linspace(1, 30, 200)
    assert_allclose(rayleigh(np.array([0.0, 0.2]), f), np.abs(np.cos(np.pi * f * 0.2)), atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    step=st.floats(0.05, 0.15),
    n=st.integers(4, 20),
    keep=st.floats(0.4, 1.0),
    offset=st.floats(-1, 1),
    seed=st.integers(0, 10_000),
)
def test_period_of_an_incomplete_noisy_lattice_is_found_within_its_statistical_error(
    step, n, keep, offset, seed
):
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    k = np.unique(
        np.concatenate([[0, 1, n - 1], rng.choice(k, max(3, int(keep * n)), replace=False)])
    )
    x = offset + step * k + rng.normal(0, 0.0015, len(k))
    cands = period_candidates(x, (0.92 * step, 2.5 * step))
    assert cands, "no candidate"
    best = min(cands, key=lambda c: abs(c[0] - step))
    assert cands[-1][0] == min(c[0] for c in cands)  # sorted largest period first
    idx = integer_indices(x, best[0], x[0])
    _, s = fit_step(x, idx)
    sigma_step = 0.0015 / np.sqrt(np.sum((k - k.mean()) ** 2))  # least-squares slope error
    assert abs(s - step) < 4 * sigma_step


def test_least_squares_step_error_shrinks_as_cells_are_added():
    """Unlike a 2 mm binned spectrum, the integer-index fit does not keep a fixed resolution error."""
    rng = np.random.default_rng(0)
    step = 0.0663
    errors = {}
    for n in (5, 40):
        errs = []
        for _ in range(200):
            k = np.arange(n)
            x = step * k + rng.normal(0, 0.002, n)
            errs.append(abs(fit_step(x, k)[1] - step))
        errors[n] = np.mean(errs)
    assert errors[40] < errors[5] / 5


def test_two_points_give_every_subdivision_as_a_candidate():
    cands = period_candidates(np.array([0.0, 0.3]), (0.05, 0.35))
    periods = sorted(c[0] for c in cands)
    assert_allclose(periods, [0.3 / k for k in range(6, 0, -1)], rtol=0.02)


def test_integer_fit_recovers_offset_and_step_exactly_without_noise():
    k = np.array([0, 3, 4, 9])
    a, s = fit_step(1.5 + 0.07 * k, k)
    assert_allclose([a, s], [1.5, 0.07], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    a1=st.tuples(st.floats(0.05, 0.1), st.floats(-0.01, 0.01)),
    a2=st.tuples(st.floats(-0.04, 0.04), st.floats(0.05, 0.14)),
    stagger=st.sampled_from([0.0, 0.5, -0.5]),
)
def test_2d_fit_recovers_oblique_and_staggered_lattices(a1, a2, stagger):
    A1, A2, o = np.array(a1), np.array(a2), np.array([0.3, -0.2])
    ij = np.array([(i, j) for i in range(4) for j in range(3)])
    pts = o + np.outer(ij[:, 0] + stagger * (ij[:, 1] % 2), A1) + np.outer(ij[:, 1], A2)
    fo, f1, f2 = fit_lattice_2d(pts, ij, stagger)
    assert_allclose(np.concatenate([fo, f1, f2]), np.concatenate([o, A1, A2]), atol=1e-10)


def test_2d_fit_with_fixed_directions_keeps_them_and_fits_the_lengths():
    dirs = np.array([[1.0, 0.0], [0.0, 1.0]])
    ij = np.array([(i, j) for i in range(3) for j in range(3)])
    pts = np.array([0.01, 0.02]) + ij * [0.08, 0.1] + np.array([0.0005, -0.0005]) * (ij[:, :1] % 2)
    o, A1, A2 = fit_lattice_2d(pts, ij, 0.0, directions=dirs)
    assert A1[1] == 0.0 and A2[0] == 0.0
    assert_allclose([A1[0], A2[1]], [0.08, 0.1], atol=1e-3)


def _tilt(g: float) -> PlaneWarp:
    """A plane seen tilted about the u axis: v' = v / (1 + g v), the pitch along v changing by
    about (1 - g)^2 from one cell to the next."""
    return PlaneWarp(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, g, 1.0]]))


def test_a_perspective_correction_that_changes_the_pitch_fast_is_refused():
    # the pitch shrinks 11% from one row to the next, though within 1.35x of the lattice's
    # around the cell: a homography refitted on one ring of located sites (one row clicked)
    # that extrapolates them; the strongest perspective of the photographs changes it 7% a row
    lat = PlaneLattice(np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    cells = np.array([[0, 0]])
    assert not _warp_smooth(lat, _tilt(0.06), cells)
    assert _warp_smooth(lat, _tilt(0.03), cells)
    assert _warp_smooth(lat, PlaneWarp.identity(), cells)
