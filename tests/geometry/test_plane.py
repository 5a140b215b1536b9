"""Plane fits (PCA, RANSAC), ray intersection and the in-plane basis."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from pickgrid.geometry import GeometryError
from pickgrid.geometry.plane import Plane, fit_plane_pca, fit_plane_ransac

unit = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.2, 1)).map(np.array)
point = st.tuples(*[st.floats(-1, 1)] * 3).map(np.array)


def _points_on(plane: Plane, n: int, rng, noise: float = 0.0) -> np.ndarray:
    e = plane.basis(
        np.array([1.0, 0.3, 0.1]) if abs(plane.normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    )
    ab = rng.uniform(-0.2, 0.2, (n, 2))
    return plane.point + ab @ e + rng.normal(0, noise, (n, 1)) * plane.normal


def _same_plane(a: Plane, b: Plane, atol: float) -> None:
    assert_allclose(abs(float(a.normal @ b.normal)), 1.0, atol=atol)
    assert abs(float(b.distance(a.point[None])[0])) < 10 * atol + 1e-9


@settings(max_examples=50, deadline=None)
@given(normal=unit, origin=point, seed=st.integers(0, 1000))
def test_pca_recovers_any_plane_from_noise_free_points(normal, origin, seed):
    truth = Plane(origin, normal)
    fitted = fit_plane_pca(_points_on(truth, 50, np.random.default_rng(seed)))
    _same_plane(fitted, truth, 1e-9)


@settings(max_examples=30, deadline=None)
@given(normal=unit, origin=point, seed=st.integers(0, 1000))
def test_ransac_ignores_40_percent_outliers_that_tilt_pca(normal, origin, seed):
    rng = np.random.default_rng(seed)
    truth = Plane(origin, normal)
    good = _points_on(truth, 300, rng, noise=0.0005)
    junk = origin + rng.uniform(-0.3, 0.3, (200, 3))  # like depth from the floor, sides and holes
    pts = np.vstack([good, junk])
    plane, inliers = fit_plane_ransac(pts, threshold=0.003, iterations=64, rng=rng)
    _same_plane(plane, truth, 2e-3)
    assert inliers[:300].mean() > 0.95
    assert inliers[300:].mean() < 0.2


def test_ransac_skips_non_finite_rows_and_never_calls_them_inliers():
    rng = np.random.default_rng(0)
    pts = _points_on(Plane(np.zeros(3), np.array([0, 0, 1.0])), 100, rng)
    pts[::10] = np.nan
    plane, inliers = fit_plane_ransac(pts)
    assert_allclose(abs(plane.normal[2]), 1.0, atol=1e-9)
    assert not inliers[::10].any() and inliers[1::10].all()


def test_fits_reject_too_few_or_collinear_points():
    with pytest.raises(GeometryError, match="at least 3"):
        fit_plane_pca(np.zeros((2, 3)))
    with pytest.raises(GeometryError, match="collinear"):
        fit_plane_pca(np.outer(np.arange(5.0), [1.0, 2.0, 3.0]))
    with pytest.raises(GeometryError, match=r"\(N, 3\)"):
        fit_plane_ransac(np.zeros((5, 2)))


@settings(max_examples=50, deadline=None)
@given(normal=unit, origin=point, seed=st.integers(0, 1000))
def test_ray_intersections_lie_on_the_plane_and_on_their_rays(normal, origin, seed):
    rng = np.random.default_rng(seed)
    plane = Plane(origin, normal)
    eye = origin + 2.0 * plane.normal
    targets = _points_on(plane, 20, rng)
    dirs = targets - eye
    hits = plane.intersect(eye, dirs)
    assert_allclose(hits, targets, atol=1e-9)
    away = plane.intersect(eye, -dirs)  # rays pointing away never meet it
    assert np.all(np.isnan(away))


def test_basis_is_orthonormal_in_the_plane_and_follows_the_hint():
    plane = Plane(np.zeros(3), np.array([0.1, -0.2, 1.0]))
    e = plane.basis(np.array([1.0, 1.0, 0.0]))
    assert_allclose(e @ e.T, np.eye(2), atol=1e-12)
    assert_allclose(e @ plane.normal, 0.0, atol=1e-12)
    assert_allclose(np.cross(e[0], e[1]), plane.normal, atol=1e-12)
    assert e[0] @ np.array([1.0, 1.0, 0.0]) > 0.9 * np.sqrt(2)
    with pytest.raises(GeometryError, match="parallel"):
        plane.basis(plane.normal)


def test_facing_turns_the_normal_towards_a_viewpoint():
    plane = Plane(np.zeros(3), np.array([0.0, 0.0, -1.0]))
    assert plane.facing(np.array([0.0, 0.0, 1.0])).normal[2] == 1.0
    assert plane.facing(np.array([0.0, 0.0, -1.0])).normal[2] == -1.0
