"""The rigid fits: the 2D fit about the gripper z axis (ours) and Kabsch-Umeyama (thesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from pickgrid.geometry import rot_z, wrap_angle
from pickgrid.orient.fit import (
    fit_rigid_2d,
    fit_tilted_2d,
    kabsch_umeyama,
    ransac_kabsch,
    ransac_rigid_2d,
    rot2,
)

angles = st.floats(-np.pi, np.pi, allow_nan=False)
offsets = st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05))
seeds = st.integers(0, 2**31 - 1)


def _points(seed: int, n: int, spread: float = 0.04) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-spread, spread, size=(n, 2))


@given(yaw=angles, t=offsets, seed=seeds, n=st.integers(2, 40))
def test_fit_rigid_2d_recovers_any_rotation_and_translation(yaw, t, seed, n):
    src = _points(seed, n)
    if np.ptp(src, axis=0).max() < 0.005:
        return
    dst = src @ rot2(yaw).T + np.asarray(t)
    got_yaw, got_t = fit_rigid_2d(src, dst)
    assert abs(wrap_angle(got_yaw - yaw)) < 1e-6
    assert_allclose(got_t, t, atol=1e-7)


@given(yaw=angles, seed=seeds)
def test_fit_rigid_2d_never_returns_a_reflection_for_collinear_points(yaw, seed):
    # a box face seen edge-on gives nearly collinear points; a 2D rotation still has a unique answer
    x = np.sort(np.random.default_rng(seed).uniform(-0.04, 0.04, 12))
    src = np.column_stack([x, 1e-4 * np.sin(40 * x)])
    dst = src @ rot2(yaw).T + [0.01, -0.02]
    got_yaw, _ = fit_rigid_2d(src, dst)
    assert abs(wrap_angle(got_yaw - yaw)) < 1e-3


@settings(max_examples=40, deadline=None)
@given(yaw=angles, t=offsets, seed=seeds)
def test_ransac_rigid_2d_best_hypothesis_holds_the_inliers_among_half_outliers(yaw, t, seed):
    rng = np.random.default_rng(seed)
    src = _points(seed, 40)
    dst = src @ rot2(yaw).T + np.asarray(t) + rng.normal(0, 0.0005, (40, 2))
    dst[20:] = rng.uniform(-0.08, 0.08, (20, 2))  # half the matches wrong
    hyp = ransac_rigid_2d(src, dst, threshold=0.003)
    best = int(np.argmax(hyp.counts))
    assert abs(wrap_angle(hyp.yaws[best] - yaw)) < np.deg2rad(5)
    assert hyp.inliers[best, :20].sum() >= 17


@given(yaw=angles, seed=seeds, tilt=st.tuples(st.floats(-0.09, 0.09), st.floats(-0.09, 0.09)))
def test_fit_tilted_2d_recovers_yaw_despite_the_shear_of_a_tilt(yaw, seed, tilt):
    rng = np.random.default_rng(seed)
    src3 = np.column_stack([rng.uniform(-0.03, 0.03, (30, 2)), rng.uniform(0.0, 0.11, 30)])
    dst2 = src3[:, :2] @ rot2(yaw).T + [0.003, -0.002] + src3[:, 2:3] * np.asarray(tilt)
    got_yaw, t, s = fit_tilted_2d(src3, dst2)
    assert abs(wrap_angle(got_yaw - yaw)) < 1e-6
    assert_allclose(s, tilt, atol=1e-7)
    assert_allclose(t, [0.003, -0.002], atol=1e-7)


def _random_rotation(seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@given(seed=seeds)
def test_kabsch_umeyama_recovers_a_3d_rotation(seed):
    rng = np.random.default_rng(seed)
    R = _random_rotation(seed)
    src = rng.uniform(-0.05, 0.05, (10, 3))
    dst = src @ R.T + [0.1, 0.0, -0.2]
    got_R, got_t = kabsch_umeyama(src, dst)
    assert_allclose(got_R, R, atol=1e-8)
    assert_allclose(got_t, [0.1, 0.0, -0.2], atol=1e-8)


def test_kabsch_on_z_zeroed_mirror_image_returns_roll_pi_the_thesis_edge_case():
    # z zeroed and the matches mirrored about x: the best proper rotation flips the plane over (roll pi)
    src = np.column_stack([np.linspace(-0.04, 0.04, 9), 0.01 * np.sin(np.arange(9)), np.zeros(9)])
    dst = src * [1.0, -1.0, 1.0]
    R, _ = kabsch_umeyama(src, dst)
    assert abs(abs(np.arctan2(R[2, 1], R[2, 2])) - np.pi) < 1e-6
    assert np.linalg.det(R) > 0


def test_ransac_kabsch_finds_the_yaw_of_z_zeroed_points_with_outliers():
    rng = np.random.default_rng(3)
    src = np.column_stack([rng.uniform(-0.03, 0.03, (50, 2)), np.zeros(50)])
    dst = src @ rot_z(0.8).T + [0.004, 0.001, 0.0]
    dst[35:, :2] = rng.uniform(-0.05, 0.05, (15, 2))
    R, _, inliers = ransac_kabsch(src, dst, iterations=500, threshold=0.001)
    assert abs(wrap_angle(np.arctan2(R[1, 0], R[0, 0]) - 0.8)) < 1e-6
    assert inliers[:35].all() and not inliers[35:].any()
