"""Rigid fits for registration: the 2D fit about the gripper z axis (ours) and Kabsch-Umeyama (thesis).

All functions take correspondences src[i] <-> dst[i] and return the transform mapping src to dst:
``dst ~= R(yaw) src + t``. Coordinates are metres; thresholds too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pickgrid.orient.errors import OrientError

MIN_PAIR_SPAN = 0.008  # metres: a RANSAC pair closer than this gives no usable rotation


def _check_pairs(src: np.ndarray, dst: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if src.ndim != 2 or src.shape[1] != dim or src.shape != dst.shape:
        raise OrientError(
            f"expected two (N, {dim}) arrays of the same shape, got {src.shape} and {dst.shape}"
        )
    return src, dst


def fit_rigid_2d(
    src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """Least-squares rotation angle (radians) and translation (2,) with dst ~= R(yaw) src + t; N >= 2."""
    src, dst = _check_pairs(src, dst, 2)
    if len(src) < 2:
        raise OrientError(f"a 2D rigid fit needs at least 2 correspondences, got {len(src)}")
    w = np.ones(len(src)) if weights is None else np.asarray(weights, float)
    w = w / w.sum()
    cs, cd = w @ src, w @ dst
    a, b = src - cs, dst - cd
    dot = np.sum(w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    cross = np.sum(w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    yaw = float(np.arctan2(cross, dot))
    return yaw, cd - rot2(yaw) @ cs


def rot2(yaw: float) -> np.ndarray:
    """(2, 2) rotation by `yaw` radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def residuals_2d(src: np.ndarray, dst: np.ndarray, yaw: float, t: np.ndarray) -> np.ndarray:
    """|dst - (R(yaw) src + t)| (N,) metres."""
    return np.linalg.norm(dst - src @ rot2(yaw).T - t, axis=1)


@dataclass(frozen=True)
class RansacHypotheses:
    """Every 2-point hypothesis tried: yaws (K,) radians, translations (K, 2), inlier masks (K, N)."""

    yaws: np.ndarray
    translations: np.ndarray
    inliers: np.ndarray

    @property
    def counts(self) -> np.ndarray:
        return self.inliers.sum(axis=1)


def pair_samples(n: int, max_pairs: int, rng: np.random.Generator) -> np.ndarray:
    """(K, 2) distinct index pairs: all of them when there are at most `max_pairs`, else a random draw."""
    if n < 2:
        return np.zeros((0, 2), int)
    if n * (n - 1) // 2 <= max_pairs:
        i, j = np.triu_indices(n, k=1)
        return np.column_stack([i, j])
    i = rng.integers(0, n, size=max_pairs)
    j = (i + rng.integers(1, n, size=max_pairs)) % n
    return np.column_stack([i, j])


def ransac_rigid_2d(
    src: np.ndarray, dst: np.ndarray, threshold: float, max_pairs: int = 600, seed: int = 0
) -> RansacHypotheses:
    """All 2-point rigid hypotheses (vectorised) with their inliers at `threshold` metres."""
    src, dst = _check_pairs(src, dst, 2)
    pairs = pair_samples(len(src), max_pairs, np.random.default_rng(seed))
    ds = src[pairs[:, 1]] - src[pairs[:, 0]]
    dd = dst[pairs[:, 1]] - dst[pairs[:, 0]]
    span = np.minimum(np.linalg.norm(ds, axis=1), np.linalg.norm(dd, axis=1))
    pairs, ds, dd = (
        pairs[span >= MIN_PAIR_SPAN],
        ds[span >= MIN_PAIR_SPAN],
        dd[span >= MIN_PAIR_SPAN],
    )
    yaws = np.arctan2(ds[:, 0] * dd[:, 1] - ds[:, 1] * dd[:, 0], (ds * dd).sum(axis=1))
    c, s = np.cos(yaws), np.sin(yaws)
    mid_s = 0.5 * (src[pairs[:, 0]] + src[pairs[:, 1]])
    mid_d = 0.5 * (dst[pairs[:, 0]] + dst[pairs[:, 1]])
    t = mid_d - np.column_stack(
        [c * mid_s[:, 0] - s * mid_s[:, 1], s * mid_s[:, 0] + c * mid_s[:, 1]]
    )
    px = c[:, None] * src[None, :, 0] - s[:, None] * src[None, :, 1] + t[:, 0:1]
    py = s[:, None] * src[None, :, 0] + c[:, None] * src[None, :, 1] + t[:, 1:2]
    err2 = (px - dst[None, :, 0]) ** 2 + (py - dst[None, :, 1]) ** 2
    return RansacHypotheses(yaws, t, err2 <= threshold * threshold)


def fit_tilted_2d(src3: np.ndarray, dst2: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least squares dst ~= R(yaw) src_xy + t + src_z * s: a yaw about z plus the xy shear of a small tilt.

    src3 : (N, 3) canonical points, dst2 : (N, 2) gripper xy. Returns yaw, t (2,), s (2,). N >= 4.
    The rotation is fitted linearly as [[a, -b], [b, a]] and then projected: yaw = atan2(b, a).
    """
    src3, dst2 = np.asarray(src3, float), np.asarray(dst2, float)
    n = len(src3)
    x, y, z = src3[:, 0], src3[:, 1], src3[:, 2]
    one, zero = np.ones(n), np.zeros(n)
    A = np.zeros((2 * n, 6))
    A[0::2] = np.column_stack([x, -y, one, zero, z, zero])
    A[1::2] = np.column_stack([y, x, zero, one, zero, z])
    sol, *_ = np.linalg.lstsq(A, dst2.reshape(-1), rcond=None)
    a, b = sol[0], sol[1]
    return float(np.arctan2(b, a)), sol[2:4], sol[4:6]


def kabsch_umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) and translation (3,) minimising |dst - (R src + t)|^2 (no scale), N >= 3."""
    src, dst = _check_pairs(src, dst, 3)
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    H = (src - cs).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, cd - R @ cs


def kabsch_umeyama_batch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kabsch-Umeyama for K samples at once: src, dst (K, n, 3) -> R (K, 3, 3), t (K, 3)."""
    cs, cd = src.mean(axis=1, keepdims=True), dst.mean(axis=1, keepdims=True)
    H = np.einsum("kni,knj->kij", src - cs, dst - cd)
    U, _, Vt = np.linalg.svd(H)
    V = np.transpose(Vt, (0, 2, 1))
    d = np.sign(np.linalg.det(V @ np.transpose(U, (0, 2, 1))))
    d[d == 0] = 1.0
    D = np.tile(np.eye(3), (len(src), 1, 1))
    D[:, 2, 2] = d
    R = V @ D @ np.transpose(U, (0, 2, 1))
    t = cd[:, 0] - np.einsum("kij,kj->ki", R, cs[:, 0])
    return R, t


def ransac_kabsch(
    src: np.ndarray, dst: np.ndarray, iterations: int = 500, threshold: float = 0.001, seed: int = 0
):
    """The thesis RANSAC: best 3-point Kabsch-Umeyama hypothesis by inlier count, no final refit.

    The `iterations` random triples are evaluated at once (vectorised); the first hypothesis with the
    most inliers wins, as in a sequential loop. Returns R (3, 3), t (3,), inlier mask (N,), or None
    when fewer than 3 correspondences exist.
    """
    src, dst = _check_pairs(src, dst, 3)
    n = len(src)
    if n < 3:
        return None
    rng = np.random.default_rng(seed)
    idx = np.argsort(rng.random((iterations, n)), axis=1)[:, :3]
    R, t = kabsch_umeyama_batch(src[idx], dst[idx])
    pred = np.einsum("kij,nj->kni", R, src) + t[:, None, :]
    inliers = np.linalg.norm(pred - dst[None], axis=2) <= threshold
    best = int(np.argmax(inliers.sum(axis=1)))
    return R[best], t[best], inliers[best]
