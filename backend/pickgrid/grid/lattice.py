"""One- and two-dimensional lattice estimates from incomplete, noisy positions.

The period of points x_k = a + s * n_k + noise (n_k unknown integers, most cells unobserved) is
estimated as in quasi-ML period estimation from incomplete data (Sidiropoulos, Swami and Sadler 2005):
the Rayleigh periodogram R(f) = |sum_k w_k exp(2 pi i f x_k)| / sum_k w_k over a continuous range of
frequencies picks the candidates, then a least-squares fit x = a + s k over the rounded integer indices
k refines the step, so that the error shrinks as cells are added instead of being fixed by a bin width.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

PHASE_RESOLUTION = 0.01  # cycles of phase error at the farthest point between frequency samples


def rayleigh(x: np.ndarray, freqs: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """R(f) (F,) in [0, 1] for positions `x` (N,) metres at frequencies `freqs` (F,) cycles per metre."""
    x = np.asarray(x, dtype=float).reshape(-1)
    w = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    phase = 2.0 * np.pi * np.asarray(freqs, dtype=float)[:, None] * x[None, :]
    re = (np.cos(phase) * w).sum(axis=1)  # elementwise: a BLAS matvec is slower at this size
    im = (np.sin(phase) * w).sum(axis=1)
    return np.hypot(re, im) / max(float(w.sum()), 1e-12)


def period_candidates(
    x: np.ndarray,
    period_range: tuple[float, float],
    weights: np.ndarray | None = None,
    keep: float = 0.8,
) -> list[tuple[float, float]]:
    """Candidate periods (metres) of positions `x` (N,) within `period_range` (min, max), best-first pairs
    (period, R). Local maxima of the Rayleigh periodogram with R >= keep * max R, sorted by period,
    largest first. With two points every D / k is a candidate: the caller breaks the tie with evidence.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    lo, hi = period_range
    extent = float(np.ptp(x)) if len(x) else 0.0
    if extent <= 0.5 * lo:
        return []
    df = PHASE_RESOLUTION / extent
    freqs = np.arange(1.0 / hi, 1.0 / lo + df, df)
    if len(freqs) < 3:
        freqs = np.linspace(1.0 / hi, 1.0 / lo, 3)
    R = rayleigh(x - x.mean(), freqs, weights)
    padded = np.concatenate([[-1.0], R, [-1.0]])
    peaks, _ = find_peaks(padded)
    peaks = peaks - 1
    if peaks.size == 0:
        return []
    best = R[peaks].max()
    out = [(1.0 / freqs[p], float(R[p])) for p in peaks if R[p] >= keep * best]
    return sorted(out, key=lambda c: -c[0])


def integer_indices(x: np.ndarray, period: float, anchor: float) -> np.ndarray:
    """Nearest integer index (N,) of each position `x` (N,) on the lattice anchor + period * k."""
    return np.round((np.asarray(x, dtype=float) - anchor) / period).astype(int)


def fit_step(
    x: np.ndarray, k: np.ndarray, weights: np.ndarray | None = None
) -> tuple[float, float]:
    """Weighted least-squares (offset a, step s) of x = a + s k over integer indices `k` (N,), >= 2 distinct."""
    x = np.asarray(x, dtype=float).reshape(-1)
    k = np.asarray(k, dtype=float).reshape(-1)
    w = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    A = np.column_stack([np.ones(len(x)), k]) * np.sqrt(w)[:, None]
    (a, s), *_ = np.linalg.lstsq(A, x * np.sqrt(w), rcond=None)
    return float(a), float(s)


def fit_lattice_2d(
    points: np.ndarray,
    ij: np.ndarray,
    stagger: float,
    weights: np.ndarray | None = None,
    directions: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares origin (2,), A1 (2,), A2 (2,) of points (N, 2) = o + (i + stagger (j mod 2)) A1 + j A2.

    With `directions` (2, 2) unit vectors the lattice directions stay fixed and only the origin and the
    two step lengths are fitted (the online update once the basis is set).
    """
    pts = np.asarray(points, dtype=float)
    i = ij[:, 0] + stagger * np.mod(ij[:, 1], 2)
    j = ij[:, 1].astype(float)
    w = np.sqrt(np.ones(len(pts)) if weights is None else np.asarray(weights, dtype=float))
    n = len(pts)
    if directions is None:
        A = np.zeros((2 * n, 6))
        A[0::2, 0] = A[1::2, 1] = 1.0
        A[0::2, 2] = A[1::2, 3] = i
        A[0::2, 4] = A[1::2, 5] = j
    else:
        A = np.zeros((2 * n, 4))
        A[0::2, 0] = A[1::2, 1] = 1.0
        A[:, 2] = np.repeat(i, 2) * np.tile(directions[0], n)
        A[:, 3] = np.repeat(j, 2) * np.tile(directions[1], n)
    ww = np.repeat(w, 2)
    sol, *_ = np.linalg.lstsq(A * ww[:, None], pts.reshape(-1) * ww, rcond=None)
    if directions is None:
        return sol[0:2], sol[2:4], sol[4:6]
    return sol[0:2], sol[2] * directions[0], sol[3] * directions[1]


@dataclass
class PlaneLattice:
    """A 2D lattice in a plane's own frame (metres): cell (i, j) at o + (i + stagger (j mod 2)) A1 + j A2.

    o, A1, A2 : (2,) float. stagger : 0 for a rectangular or oblique lattice, 0.5 for hex packing.
    """

    o: np.ndarray
    A1: np.ndarray
    A2: np.ndarray
    stagger: float = 0.0

    def at(self, ij: np.ndarray) -> np.ndarray:
        """(N, 2) cell indices -> (N, 2) points."""
        ij = np.asarray(ij, dtype=float).reshape(-1, 2)
        i = ij[:, 0] + self.stagger * np.mod(ij[:, 1], 2)
        return self.o + np.outer(i, self.A1) + np.outer(ij[:, 1], self.A2)

    def cells(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) points -> (N, 2) int indices of the nearest cells."""
        M = np.column_stack([self.A1, self.A2])
        c = np.linalg.solve(M, (np.asarray(xy, dtype=float).reshape(-1, 2) - self.o).T).T
        j = np.round(c[:, 1])
        i = np.round(c[:, 0] - self.stagger * np.mod(j, 2))
        return np.column_stack([i, j]).astype(int)

    def coords(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) points -> (N, 2) real-valued (i, j), the row shift of the nearest row removed."""
        M = np.column_stack([self.A1, self.A2])
        c = np.linalg.solve(M, (np.asarray(xy, dtype=float).reshape(-1, 2) - self.o).T).T
        c[:, 0] -= self.stagger * np.mod(np.round(c[:, 1]), 2)
        return c

    @property
    def min_step(self) -> float:
        """The shorter of the two lattice vectors, metres."""
        return float(min(np.linalg.norm(self.A1), np.linalg.norm(self.A2)))


@dataclass
class PlaneWarp:
    """A projective correction of a lattice's points in its plane: p' = H (p, 1), dehomogenised.

    H : (3, 3) float. The identity leaves the lattice as it is. It takes up what one affine lattice
    cannot: an array seen through a camera whose pose is only assumed (an RGB-only photograph taken
    obliquely), where the pitch shrinks with the distance from the camera.
    """

    H: np.ndarray

    @classmethod
    def identity(cls) -> PlaneWarp:
        return cls(np.eye(3))

    @property
    def is_identity(self) -> bool:
        return bool(np.allclose(self.H, np.eye(3)))

    def apply(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) points -> (N, 2) warped points (NaN where a point maps to infinity)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        h = np.column_stack([xy, np.ones(len(xy))]) @ self.H.T
        with np.errstate(divide="ignore", invalid="ignore"):
            out = h[:, :2] / h[:, 2:3]
        return np.where(np.abs(h[:, 2:3]) > 1e-9, out, np.nan)

    def inverse(self) -> PlaneWarp:
        return PlaneWarp(np.linalg.inv(self.H))


def fit_homography(
    nominal: np.ndarray, observed: np.ndarray, weights: np.ndarray | None = None
) -> PlaneWarp | None:
    """The homography taking points `nominal` (N, 2) to `observed` (N, 2): weighted DLT on
    normalised points (Hartley), exact for 4 points. None for fewer than 4 or a degenerate set."""
    p = np.asarray(nominal, dtype=float).reshape(-1, 2)
    q = np.asarray(observed, dtype=float).reshape(-1, 2)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    if len(p) < 4:
        return None
    Tp, Tq = _normaliser(p), _normaliser(q)
    ph = np.column_stack([p, np.ones(len(p))]) @ Tp.T
    qh = np.column_stack([q, np.ones(len(q))]) @ Tq.T
    x, y, u, v, sw = ph[:, 0], ph[:, 1], qh[:, 0], qh[:, 1], np.sqrt(w)
    zero, one = np.zeros(len(p)), np.ones(len(p))
    A = np.empty((2 * len(p), 9))
    A[0::2] = np.column_stack([-x, -y, -one, zero, zero, zero, u * x, u * y, u]) * sw[:, None]
    A[1::2] = np.column_stack([zero, zero, zero, -x, -y, -one, v * x, v * y, v]) * sw[:, None]
    if len(A) < 9:  # four points: pad so that the last right singular vector is the null space
        A = np.vstack([A, np.zeros((9 - len(A), 9))])
    _, sv, vt = np.linalg.svd(A, full_matrices=False)
    if len(sv) >= 8 and sv[7] < 1e-9 * max(sv[0], 1e-12):
        return None  # no unique solution: three of the points on one line
    H = np.linalg.inv(Tq) @ vt[-1].reshape(3, 3) @ Tp
    if abs(H[2, 2]) < 1e-12 or abs(np.linalg.det(H)) < 1e-12:
        return None
    warp = PlaneWarp(H / H[2, 2])
    return warp if np.all(np.isfinite(warp.apply(p))) else None


def fit_warp(
    lattice: PlaneLattice,
    points: np.ndarray,
    weights: np.ndarray | None = None,
    starts: list[PlaneWarp] | None = None,
    tol: float = 0.2,
    rounds: int = 3,
) -> tuple[PlaneWarp, int]:
    """(warp, inliers): the perspective correction of `lattice` that puts the most of `points`
    (N, 2) within `tol` x its shorter step of a warped cell, and that count; the identity unless
    a homography puts more there. Each round assigns every point to its nearest warped cell and
    refits on those within `tol`, from each of `starts` (else the identity) in turn; an inlier
    set that lies on one line, or fewer than 6 inliers, cannot fix a homography."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    w = np.ones(len(pts)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    best = PlaneWarp.identity()
    best_n, _, _ = _warp_inliers(lattice, best, pts, tol)
    for start in starts or [best]:
        warp, n = _refine_warp(lattice, start, pts, w, tol, rounds)
        if n > best_n:
            best, best_n = warp, n
    return best, best_n


def _refine_warp(
    lattice: PlaneLattice, warp: PlaneWarp, pts: np.ndarray, w: np.ndarray, tol: float, rounds: int
) -> tuple[PlaneWarp, int]:
    """The best of `warp` and its refits on its inliers, and its inlier count."""
    step = lattice.min_step
    best, best_n = warp, _warp_inliers(lattice, warp, pts, tol)[0]
    for _ in range(rounds):
        n, cells, ok = _warp_inliers(lattice, warp, pts, tol)
        if n > best_n:
            best, best_n = warp, n
        nominal = lattice.at(cells[ok])
        if int(ok.sum()) < 6 or _collinear(nominal, 0.25 * step):
            break
        refit = fit_homography(nominal, pts[ok], w[ok])
        if refit is None:
            break
        warp = refit
    n, _, _ = _warp_inliers(lattice, warp, pts, tol)
    if n > best_n:
        best, best_n = warp, n
    return best, best_n


def _warp_inliers(lattice: PlaneLattice, warp: PlaneWarp, pts: np.ndarray, tol: float):
    """(count, cells (N, 2), within tol (N,)) of points `pts` (N, 2) against the warped lattice."""
    back = warp.inverse().apply(pts)
    fine = np.all(np.isfinite(back), axis=1)
    cells = np.zeros((len(pts), 2), dtype=int)
    cells[fine] = lattice.cells(back[fine])
    err = np.full(len(pts), np.inf)
    err[fine] = np.linalg.norm(warp.apply(lattice.at(cells[fine])) - pts[fine], axis=1)
    ok = err < tol * lattice.min_step
    return int(ok.sum()), cells, ok


def _collinear(p: np.ndarray, tol: float) -> bool:
    """Whether points (N, 2) all lie within `tol` of one line."""
    c = p - p.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return bool(len(s) < 2 or s[1] / np.sqrt(len(p)) < tol)


def _normaliser(p: np.ndarray) -> np.ndarray:
    """(3, 3) similarity taking points (N, 2) to zero mean and mean distance sqrt(2)."""
    m = p.mean(axis=0)
    d = float(np.mean(np.linalg.norm(p - m, axis=1))) or 1.0
    s = np.sqrt(2.0) / d
    return np.array([[s, 0, -s * m[0]], [0, s, -s * m[1]], [0, 0, 1.0]])
