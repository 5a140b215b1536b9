"""Property tests: CameraModel projection and deprojection invert each other, with and without distortion."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from pickgrid.geometry import CameraModel, make_rigid

W, H = 1280, 720
# CameraModel.normalized iterates the undistortion to convergence (OpenCV's default 5 iterations
# left up to 0.23 px within 0.7 normalised units for |k1| = 0.15, |k2| = 0.05).
UNDISTORT_PX = 1e-6
intrinsics = st.tuples(
    st.floats(400, 1500), st.floats(400, 1500), st.floats(560, 720), st.floats(300, 420)
)
distortion = st.one_of(
    st.just(()),
    st.tuples(
        st.floats(-0.15, 0.15),
        st.floats(-0.05, 0.05),
        st.floats(-0.002, 0.002),
        st.floats(-0.002, 0.002),
    ),
)
pose = st.tuples(st.floats(-np.pi, np.pi), st.floats(-0.5, 0.5), st.tuples(*[st.floats(-1, 1)] * 3))


def _camera(k, dist, T=np.eye(4)) -> CameraModel:
    fx, fy, cx, cy = k
    return CameraModel(
        K=[[fx, 0, cx], [0, fy, cy], [0, 0, 1]], distortion=np.array(dist), T_world_camera=T
    )


def _pose(p) -> np.ndarray:
    yaw, tilt, t = p
    cz, sz, cx, sx = np.cos(yaw), np.sin(yaw), np.cos(tilt), np.sin(tilt)
    R = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array(
        [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]
    )
    return make_rigid(R, np.array(t))


def _pixels(seed: int, cam: CameraModel, n: int = 25) -> np.ndarray:
    """Pixels in the image; with distortion only within 0.7 normalised units of the principal point,
    where OpenCV's 5-iteration undistortion converges (at the corners of a wide lens it is ~0.2 px off)."""
    rng = np.random.default_rng(seed)
    uv = np.column_stack([rng.uniform(100, W - 100, n), rng.uniform(60, H - 60, n)])
    if cam.has_distortion:
        centre, f = cam.K[:2, 2], np.diag(cam.K)[:2]
        r = np.linalg.norm((uv - centre) / f, axis=1)
        uv = centre + (uv - centre) * np.minimum(1.0, 0.7 / np.maximum(r, 1e-9))[:, None]
    return uv


@settings(max_examples=60, deadline=None)
@given(k=intrinsics, dist=distortion, seed=st.integers(0, 10_000))
def test_project_of_deproject_returns_the_pixel(k, dist, seed):
    cam = _camera(k, dist)
    uv = _pixels(seed, cam)
    z = np.random.default_rng(seed).uniform(0.3, 2.0, len(uv))
    atol = 1e-6 if not dist else UNDISTORT_PX
    assert_allclose(cam.project(cam.deproject(uv, z)), uv, atol=atol)


@settings(max_examples=60, deadline=None)
@given(k=intrinsics, dist=distortion, p=pose, seed=st.integers(0, 10_000))
def test_world_round_trip_through_any_pose(k, dist, p, seed):
    cam = _camera(k, dist, _pose(p))
    uv = _pixels(seed, cam)
    z = np.random.default_rng(seed + 1).uniform(0.3, 2.0, len(uv))
    pts = cam.deproject_world(uv, z)
    atol = 1e-6 if not dist else UNDISTORT_PX
    assert_allclose(cam.project_world(pts), uv, atol=atol)
    back = cam.T_camera_world[:3, :3] @ pts.T + cam.T_camera_world[:3, 3:4]
    assert_allclose(back[2], z, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(k=intrinsics, dist=distortion, p=pose, seed=st.integers(0, 10_000))
def test_world_rays_pass_through_the_deprojected_points(k, dist, p, seed):
    cam = _camera(k, dist, _pose(p))
    uv = _pixels(seed, cam)
    pts = cam.deproject_world(uv, np.full(len(uv), 1.2))
    origin, dirs = cam.rays_world(uv)
    assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    to_pts = (pts - origin) / np.linalg.norm(pts - origin, axis=1, keepdims=True)
    assert_allclose(to_pts, dirs, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(k=intrinsics, seed=st.integers(0, 10_000))
def test_points_behind_the_camera_project_to_nan(k, seed):
    cam = _camera(k, ())
    pts = np.random.default_rng(seed).uniform(-1, 1, (10, 3))
    pts[:, 2] = -np.abs(pts[:, 2]) - 0.1
    assert np.all(np.isnan(cam.project(pts)))
