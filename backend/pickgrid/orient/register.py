"""In-hand registration: the yaw psi of the held product, p_gripper = Rz(psi) p_canonical + t.

Two methods on the same segmentation and SIFT features:

- ``"thesis"`` (section 4.2.4, the baseline): BFMatcher (L1, cross-check), the best 50 matches, 3D
  points with z zeroed, RANSAC (500 iterations, threshold 0.001 m) over Kabsch-Umeyama, yaw from the
  rotation plus pi when |abs(roll) - pi| <= 0.2. It has no confidence of its own; we report its RANSAC
  inlier share of the 50 matches, which is what a caller of it would have used.
- ``"ours"`` (default): features only inside the segmented box; a FLANN index kept with the model; Lowe's ratio test against the nearest neighbour at a different 3D place (the same spot seen
  in neighbouring scan views is not a rival); a 2D rigid RANSAC about the gripper z axis with a
  threshold in millimetres; a least-squares refinement on the inliers that also absorbs the xy shear
  of a small tilt; a confidence from the inlier count and the margin to the best hypothesis at a
  clearly different yaw; half-turn repeats reported with both yaws.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from pickgrid.geometry import CameraModel, wrap_angle
from pickgrid.orient.errors import OrientError
from pickgrid.orient.features import Features, extract_features
from pickgrid.orient.fit import (
    fit_rigid_2d,
    fit_tilted_2d,
    ransac_kabsch,
    ransac_rigid_2d,
    residuals_2d,
)
from pickgrid.orient.model import ObjectModel, require_model
from pickgrid.orient.segment import segment_held_product
from pickgrid.orient.validate import check_view

logger = logging.getLogger(__name__)

METHODS = ("ours", "thesis")

# ours
RATIO = 0.8  # Lowe's ratio test
KNN = 4  # neighbours looked at to find the nearest rival at a different place
SAME_PLACE = 0.006  # metres: model keypoints closer than this are the same spot seen twice
RANSAC_THRESHOLD = (
    0.006  # metres, 2D, covers depth noise of 1-2 mm and the shear of a few degrees tilt
)
REFINE_THRESHOLD = 0.004  # metres, after the tilt-aware refinement
MIN_INLIERS = 6  # fewer inliers: no answer (object_yaw None)
DIFFERENT_YAW = np.deg2rad(20.0)  # a rival hypothesis must differ from the best by more than this
HALF_TURN_TOLERANCE = np.deg2rad(20.0)  # a rival within this of best + pi is a half-turn repeat
HALF_TURN_SHARE = 0.4  # ... when it has at least this share of the best's inliers
SUPPORT_SCALE = 8.0  # inliers: support = 1 - exp(-(n - MIN_INLIERS + 2) / SUPPORT_SCALE)
SYMMETRIC_CONFIDENCE_CAP = 0.4  # a half-turn-symmetric answer is never confident

# thesis
THESIS_MATCHES = 50
THESIS_ITERATIONS = 500
THESIS_THRESHOLD = 0.001  # metres
THESIS_ROLL_EPS = 0.2  # radians


@dataclass
class OrientationResult:
    """The answer of one in-hand registration; `to_dict` is the API response body."""

    object_yaw: float | None
    confidence: float
    inliers: int
    symmetric: bool
    alternatives: list[float]
    method: str
    matches: int
    keypoints: int
    latency_s: float
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "object_yaw": None if self.object_yaw is None else float(wrap_angle(self.object_yaw)),
            "confidence": round(float(self.confidence), 4),
            "inliers": int(self.inliers),
            "symmetric": bool(self.symmetric),
            "alternatives": [float(wrap_angle(a)) for a in self.alternatives],
            "method": self.method,
            "matches": int(self.matches),
            "keypoints": int(self.keypoints),
            "latency_ms": round(1000.0 * self.latency_s, 2),
            **self.details,
        }


def estimate_orientation(
    model: ObjectModel,
    rgb: np.ndarray,
    depth_m: np.ndarray,
    camera: CameraModel,
    T_world_gripper: np.ndarray,
    method: str = "ours",
) -> OrientationResult:
    """The held product's yaw about the gripper z axis relative to the object scan.

    rgb : (H, W, 3) uint8. depth_m : (H, W) float metres, NaN = none. T_world_gripper : (4, 4).
    """
    start = time.perf_counter()
    model = require_model(model)
    if method not in METHODS:
        raise OrientError(f"method: expected one of {METHODS}, got {method!r}")
    rgb, depth_m, T_world_gripper = check_view(rgb, depth_m, T_world_gripper)
    size = model.stated_size
    seg = segment_held_product(
        depth_m, camera, T_world_gripper, size, method="ours" if method == "ours" else "thesis"
    )
    feats = extract_features(
        rgb, depth_m, seg.mask, seg.box, camera, T_world_gripper, crop=method == "ours"
    )
    result = _register_ours(model, feats) if method == "ours" else _register_thesis(model, feats)
    result.latency_s = time.perf_counter() - start
    logger.debug(
        "orient %s: yaw %s conf %.2f inliers %d",
        method,
        result.object_yaw,
        result.confidence,
        result.inliers,
    )
    return result


# -- ours ----------------------------------------------------------------------------------------


def _flann(descriptors: np.ndarray) -> tuple[cv2.FlannBasedMatcher, threading.Lock]:
    matcher = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 64})
    matcher.add([descriptors])
    matcher.train()
    return matcher, threading.Lock()


def _brute_force(descriptors: np.ndarray):
    return cv2.BFMatcher(cv2.NORM_L2, crossCheck=False)


def match_ratio(
    model: ObjectModel, feats: Features, matcher: str = "flann", with_rivals: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Query / model index pairs (K,), (K,) passing the place-aware ratio test.

    matcher : "flann" (default; its KD-tree index is built once per model and kept, measured about
    twice as fast as brute force on 3000-keypoint models) or "bf" (exact brute force, L2).
    with_rivals : also return, for a keypoint failing the test, both its nearest match and its rival
    elsewhere (two pairs with the same query index).
    """
    if len(feats) == 0 or len(model.points) < 2:
        return np.zeros(0, int), np.zeros(0, int)
    k = min(KNN, len(model.points))
    if matcher == "flann":
        index, lock = model.matcher("flann", _flann)
        with lock:  # one search at a time per index: OpenCV does not promise a thread-safe knnMatch
            knn = index.knnMatch(feats.descriptors, k=k)
    else:
        knn = model.matcher("bf", _brute_force).knnMatch(feats.descriptors, model.descriptors, k=k)
    full = [c for c in knn if len(c) == k]
    q_ids = np.array([qi for qi, c in enumerate(knn) if len(c) == k], int)
    if not full:
        return np.zeros(0, int), np.zeros(0, int)
    train = np.array([[m.trainIdx for m in c] for c in full], int)  # (Q, k)
    dist = np.array([[m.distance for m in c] for c in full], float)
    gap = np.linalg.norm(
        model.points[train[:, 1:]] - model.points[train[:, :1]], axis=2
    )  # (Q, k-1)
    elsewhere = gap > SAME_PLACE
    has_rival = elsewhere.any(axis=1)
    first = np.argmax(elsewhere, axis=1)
    rival_dist = dist[np.arange(len(full)), 1 + first]
    keep = ~has_rival | (dist[:, 0] < RATIO * rival_dist)
    if not with_rivals:
        return q_ids[keep], train[keep, 0]
    # a keypoint whose look-alike sits elsewhere on the product votes for both places: a print that
    # repeats every half turn then shows up as two equally supported yaws instead of being filtered out
    twin = ~keep & (rival_dist < dist[:, 0] / RATIO)
    rival_idx = train[np.arange(len(full)), 1 + first]
    q_out = np.concatenate([q_ids[keep | twin], q_ids[twin]])
    m_out = np.concatenate([train[keep | twin, 0], rival_idx[twin]])
    return q_out, m_out


def _register_ours(model: ObjectModel, feats: Features) -> OrientationResult:
    q_idx, m_idx = match_ratio(model, feats, with_rivals=True)
    base: dict[str, Any] = dict(
        method="ours", matches=len(np.unique(q_idx)), keypoints=len(feats), latency_s=0.0
    )
    if len(q_idx) < MIN_INLIERS:
        return OrientationResult(
            None, 0.0, 0, False, [], **base, details={"reason": "too few matches"}
        )
    src3 = model.points[m_idx]
    dst3 = feats.points_gripper[q_idx]
    hyp = ransac_rigid_2d(src3[:, :2], dst3[:, :2], RANSAC_THRESHOLD)
    if len(hyp.yaws) == 0:
        return OrientationResult(
            None, 0.0, 0, False, [], **base, details={"reason": "matches too close together"}
        )
    counts = hyp.counts
    best = int(np.argmax(counts))
    if counts[best] < MIN_INLIERS:
        return OrientationResult(
            None, 0.0, int(counts[best]), False, [], **base, details={"reason": "too few inliers"}
        )
    yaw, inliers = _refine(src3, dst3, hyp.inliers[best])
    n1 = int(inliers.sum())
    explained = inliers | hyp.inliers[best]
    rival_yaw, n2 = _rival(hyp.yaws, (hyp.inliers & ~explained).sum(axis=1), yaw)
    if n1 < MIN_INLIERS:
        return OrientationResult(
            None, 0.0, n1, False, [], **base, details={"reason": "too few inliers"}
        )
    margin = max(0.0, 1.0 - n2 / n1)
    support = 1.0 - np.exp(-(n1 - MIN_INLIERS + 2) / SUPPORT_SCALE)
    confidence = float(support * margin)
    half_turn = (
        rival_yaw is not None and abs(wrap_angle(rival_yaw - yaw - np.pi)) <= HALF_TURN_TOLERANCE
    )
    symmetric = bool(half_turn and n2 >= HALF_TURN_SHARE * n1 and n2 >= MIN_INLIERS)
    alternatives = [yaw, float(wrap_angle(yaw + np.pi))] if symmetric else []
    if symmetric:
        confidence = min(confidence, SYMMETRIC_CONFIDENCE_CAP)
    details = {
        "rival_inliers": int(n2),
        "rival_yaw": None if rival_yaw is None else float(wrap_angle(rival_yaw)),
    }
    return OrientationResult(
        float(wrap_angle(yaw)), confidence, n1, symmetric, alternatives, **base, details=details
    )


def _refine(src3: np.ndarray, dst3: np.ndarray, inliers: np.ndarray) -> tuple[float, np.ndarray]:
    """Least-squares yaw on the inliers, then the tilt-aware fit, re-selecting inliers each round."""
    yaw, t = fit_rigid_2d(src3[inliers, :2], dst3[inliers, :2])
    inliers = residuals_2d(src3[:, :2], dst3[:, :2], yaw, t) <= REFINE_THRESHOLD * 1.5
    for _ in range(2):
        if inliers.sum() < 4 or np.ptp(src3[inliers, 2]) < 0.01:
            if inliers.sum() >= 2:
                yaw, t = fit_rigid_2d(src3[inliers, :2], dst3[inliers, :2])
                inliers = residuals_2d(src3[:, :2], dst3[:, :2], yaw, t) <= REFINE_THRESHOLD * 1.5
            break
        yaw, t, s = fit_tilted_2d(src3[inliers], dst3[inliers, :2])
        pred = (
            src3[:, :2] @ np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
            + t
            + src3[:, 2:3] * s
        )
        inliers = np.linalg.norm(dst3[:, :2] - pred, axis=1) <= REFINE_THRESHOLD
    return float(yaw), inliers


def _rival(yaws: np.ndarray, counts: np.ndarray, best_yaw: float) -> tuple[float | None, int]:
    """The best-supported hypothesis at a yaw more than DIFFERENT_YAW from `best_yaw`.

    counts (K,) are each hypothesis's inliers that the best answer does not already explain.
    """
    far = np.abs(wrap_angle(yaws - best_yaw)) > DIFFERENT_YAW
    if not np.any(far):
        return None, 0
    i = int(np.flatnonzero(far)[np.argmax(counts[far])])
    return float(yaws[i]), int(counts[i])


# -- thesis --------------------------------------------------------------------------------------


def _register_thesis(model: ObjectModel, feats: Features) -> OrientationResult:
    base: dict[str, Any] = dict(method="thesis", keypoints=len(feats), latency_s=0.0)
    if len(feats) == 0:
        return OrientationResult(None, 0.0, 0, False, [], matches=0, **base)
    bf = cv2.BFMatcher(cv2.NORM_L1, crossCheck=True)
    matches = sorted(bf.match(feats.descriptors, model.descriptors), key=lambda m: m.distance)[
        :THESIS_MATCHES
    ]
    if len(matches) < 3:
        return OrientationResult(None, 0.0, 0, False, [], matches=len(matches), **base)
    src = model.points[[m.trainIdx for m in matches]].copy()
    dst = feats.points_gripper[[m.queryIdx for m in matches]].copy()
    src[:, 2] = 0.0
    dst[:, 2] = 0.0
    R, _, inliers = ransac_kabsch(src, dst, THESIS_ITERATIONS, THESIS_THRESHOLD)
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    if abs(abs(roll) - np.pi) <= THESIS_ROLL_EPS:
        yaw += np.pi
    n = int(inliers.sum())
    return OrientationResult(
        float(wrap_angle(yaw)),
        n / len(matches),
        n,
        False,
        [],
        matches=len(matches),
        **base,
        details={"roll": roll},
    )
