"""The ring against ground truth: every click gives the azimuth of the surface actually drawn there.

The truth comes from a second rendering of the very same object scan (same seed, so the same poses,
grasp and noise) with a print that encodes the position along the product's perimeter in its hue.
The model is built from the labelled print; its ring geometry then draws the coded crops, and the hue
under a click says which surface point - hence which canonical face azimuth - the ring shows there.
The simulator renders a pinhole; `distort_scan` resamples a scan as a panned, distorting lens sees it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose

from pickgrid.geometry import CameraModel, make_rigid, wrap_angle, yaw_of
from pickgrid.orient import (
    ObjectModel,
    build_object_model,
    render_ring,
    ring_angle_at,
    ring_point_at,
    segment_held_product,
)
from pickgrid.orient.panorama import model_panorama
from pickgrid.orient.ring import RingView, _render_concatenated, render_panorama_ring
from pickgrid.sim.inhand import ObjectScanViews, make_product, render_object_scan

CORNER_SKIP = (
    0.004  # metres of a box's perimeter either side of a corner left out (blurred, ambiguous)
)
MIN_AMPLITUDE = 25.0  # grey levels of hue modulation below which a pixel is not a coded side


def hue_texture(shape: tuple[int, ...]) -> np.ndarray:
    """(H, W, 3) uint8: column c coded as the phase 2 pi c / W of three cosines 120 degrees apart."""
    h, w = shape[:2]
    a = 2 * np.pi * np.arange(w) / w
    rgb = 128 + 100 * np.stack([np.cos(a), np.cos(a - 2 * np.pi / 3), np.cos(a + 2 * np.pi / 3)], 1)
    return np.repeat(np.round(rgb)[None], h, axis=0).astype(np.uint8)


def decode_perimeter(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Perimeter fraction s in [0, 1) (N,) and modulation amplitude (N,) of coded colours (N, 3);
    shading scales all three channels alike, so the phase survives it."""
    r, g, b = (rgb[:, k].astype(float) for k in range(3))
    c, s = (2 * r - g - b) / 3, (g - b) / np.sqrt(3)
    return np.mod(np.arctan2(s, c), 2 * np.pi) / (2 * np.pi), np.hypot(c, s)


@dataclass
class Truth:
    scan: ObjectScanViews
    model: ObjectModel
    ring: RingView  # the labelled ring, what the labeller sees
    coded: RingView  # the same geometry drawing the coded print
    coded_crops: np.ndarray  # (n, hc, wc, 3) the coded views cropped like the model's, strip order

    def face_azimuth(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """True canonical azimuth (N,) of the face at perimeter fraction s (N,), and whether it is
        far enough from a box corner to count (N,)."""
        beta = yaw_of(self.scan.T_gripper_body[:3, :3])
        kind, (w, length, _) = self.scan.product.kind, self.scan.product.size
        if kind == "cylinder":  # the simulator wraps the print as column = (1 - angle / 2 pi) W
            return np.asarray(wrap_angle(2 * np.pi * (1 - s) + beta)), np.ones(len(s), bool)
        arc = (1 - s) * 2 * (w + length)  # column = (1 - arc / perimeter) W, arc counter-clockwise
        # from the +x face's -y edge
        edges = np.cumsum([0.0, length, w, length, w])
        face = np.clip(np.searchsorted(edges, arc, side="right") - 1, 0, 3)
        normal = np.array([0.0, 0.5, 1.0, -0.5])[face] * np.pi
        clear = np.min(np.abs(arc[:, None] - edges[None, :]), axis=1) > CORNER_SKIP
        return np.asarray(wrap_angle(normal + beta)), clear


def distort_scan(scan: ObjectScanViews, distortion: np.ndarray, pan_deg: float) -> ObjectScanViews:
    """The same scan seen through a lens with OpenCV `distortion`, panned by `pan_deg` about its
    image's vertical axis so that the product sits off-axis, where distortion is strong (the
    simulator renders a pinhole looking straight at it). Each lens pixel takes the pinhole pixel on
    its ray: colour bilinear, depth nearest and rescaled from the pinhole's z to the lens's z."""
    pinhole = scan.camera
    R = rot_y(np.deg2rad(pan_deg))  # lens ray directions -> pinhole camera frame
    lens = CameraModel(
        pinhole.K,
        pinhole.depth_scale,
        pinhole.T_world_camera @ make_rigid(R, np.zeros(3)),
        distortion,
    )
    h, w = scan.views[0][0].shape[:2]
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    rays = np.column_stack(
        [lens.normalized(np.column_stack([u.ravel(), v.ravel()])), np.ones(h * w)]
    )
    rays = rays @ R.T
    src = rays @ pinhole.K.T
    mx, my = ((src[:, k] / src[:, 2]).reshape(h, w).astype(np.float32) for k in (0, 1))
    z_ratio = rays[:, 2].reshape(h, w)  # pinhole z = lens z * z_ratio
    views = []
    for rgb, d, T in scan.views:
        depth = cv2.remap(
            d, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        depth = np.round(depth / z_ratio).astype(np.uint16)
        views.append(
            (cv2.remap(rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE), depth, T)
        )
    return replace(scan, camera=lens, views=views)


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _truth(
    kind: str,
    seed: int,
    model: ObjectModel | None = None,
    distortion: np.ndarray | None = None,
    pan_deg: float = 0.0,
) -> Truth:
    product = make_product(kind, "label", seed=seed)
    scan = render_object_scan(product, 12, seed=seed)
    coded = render_object_scan(
        replace(product, texture=hue_texture(product.texture.shape)), 12, seed=seed
    )
    if distortion is not None:
        scan, coded = (
            distort_scan(scan, distortion, pan_deg),
            distort_scan(coded, distortion, pan_deg),
        )
    views = [(rgb, scan.camera.depth_metres(d), T) for rgb, d, T in scan.views]
    if model is None:
        model = build_object_model(views, scan.camera, product.size)
    boxes = [segment_held_product(d, scan.camera, T, product.size, "ours").box for _, d, T in views]
    x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
    x1, y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)
    label_crops = np.stack([rgb[y0:y1, x0:x1] for rgb, _, _ in scan.views])
    coded_crops = np.stack([rgb[y0:y1, x0:x1] for rgb, _, _ in coded.views])
    order = np.arange(len(views))
    if not np.array_equal(label_crops, model.crops):  # the model keeps its crops in strip order
        order = order[::-1]
    assert np.array_equal(label_crops[order], model.crops)
    ring = render_ring(model)
    panorama = model.matcher("ring_panorama", lambda _: None)
    assert panorama is not None, "a labelled product must get a panorama ring"
    coded_ring = render_panorama_ring(panorama, coded_crops[order], 1000)
    return Truth(scan, model, ring, coded_ring, coded_crops[order])


@pytest.fixture(scope="module")
def can_truth(labelled_can) -> Truth:
    return _truth("cylinder", 11, labelled_can.model)  # conftest's labelled can: seed 11


@pytest.fixture(scope="module")
def box_truth() -> Truth:
    return _truth("box", 21)


def _clicks(ring: RingView, step_deg: float = 1.0, shares=(0.12, 0.5, 0.88)) -> np.ndarray:
    """Integer pixels (N, 2) all the way round the ring (every `step_deg`) at several radii."""
    angles = np.deg2rad(np.arange(0.0, 360.0, step_deg))
    pts = [ring_point_at(ring, a, share) for a in angles for share in shares]
    return np.round(np.array(pts)).astype(int)


def _truth_at(truth: Truth, ring: RingView, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """True face azimuth (N,) under integer pixels xy (N, 2) of `ring`'s coded twin, and a validity mask."""
    img = ring.image.astype(float)
    patch = np.mean(
        [img[xy[:, 1] + dy, xy[:, 0] + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0
    )
    s, amplitude = decode_perimeter(patch)
    azimuth, clear = truth.face_azimuth(s)
    return azimuth, clear & (amplitude > MIN_AMPLITUDE)


def _errors_deg(truth: Truth) -> np.ndarray:
    xy = _clicks(truth.ring)
    azimuth, valid = _truth_at(truth, truth.coded, xy)
    assert valid.mean() > (0.97 if truth.scan.product.kind == "cylinder" else 0.85)
    clicked = np.array([ring_angle_at(truth.ring, x, y) for x, y in xy[valid]])
    return np.rad2deg(np.abs(wrap_angle(clicked - azimuth[valid])))


def test_every_click_on_the_can_ring_gives_the_azimuth_of_the_surface_drawn_there(can_truth):
    err = _errors_deg(can_truth)
    assert len(err) > 900
    assert np.median(err) < 0.6
    assert err.max() < 2.5


def test_every_click_on_the_box_ring_gives_the_normal_of_the_face_drawn_there(box_truth):
    err = _errors_deg(box_truth)
    assert len(err) > 800
    assert np.median(err) < 0.3
    assert err.max() < 0.6


def test_clicks_near_the_former_segment_edges_are_right_too(can_truth):
    # the thesis map was worst half-way between two views' facing directions
    phi = can_truth.model.face_azimuths
    angles = np.concatenate([phi + d for d in np.deg2rad([-14.0, -10.0, 10.0, 14.0])])
    xy = np.round([ring_point_at(can_truth.ring, a, 0.5) for a in angles]).astype(int)
    azimuth, valid = _truth_at(can_truth, can_truth.coded, xy)
    assert valid.all()
    clicked = np.array([ring_angle_at(can_truth.ring, x, y) for x, y in xy])
    assert np.rad2deg(np.abs(wrap_angle(clicked - azimuth))).max() < 2.5


def test_the_thesis_concatenated_map_was_off_by_tens_of_degrees(can_truth):
    # the same check on the concatenated crops (the ring this replaces) fails: the test can tell
    coded_model = replace(can_truth.model, crops=can_truth.coded_crops)
    old = _render_concatenated(coded_model, 1000)
    xy = _clicks(old, 2.0, (0.5,))
    azimuth, valid = _truth_at(can_truth, old, xy)
    clicked = np.array([ring_angle_at(old, x, y) for x, y in xy[valid]])
    assert np.rad2deg(np.abs(wrap_angle(clicked - azimuth[valid]))).max() > 20.0


def test_box_face_normals_round_trip_to_their_face_centres(box_truth):
    ring = box_truth.ring
    beta = yaw_of(box_truth.scan.T_gripper_body[:3, :3])
    for normal in wrap_angle(beta + np.pi / 2 * np.arange(4)):
        for share in (0.2, 0.5, 0.8):
            x, y = ring_point_at(ring, normal, share)
            assert abs(wrap_angle(ring_angle_at(ring, x, y) - normal)) < np.deg2rad(0.5)


def test_the_fitted_box_has_the_product_size_and_orientation(box_truth):
    surface = box_truth.ring.surface
    assert surface is not None and surface.kind == "box"
    w, length, _ = box_truth.scan.product.size
    assert_allclose(sorted(surface.half), sorted((w / 2, length / 2)), atol=0.0015)
    beta = yaw_of(box_truth.scan.T_gripper_body[:3, :3])
    long_axis = surface.angle if surface.half[1] > surface.half[0] else surface.angle + np.pi / 2
    # the box's length runs along its body y axis
    assert abs(wrap_angle(2 * (long_axis - (beta + np.pi / 2)))) / 2 < np.deg2rad(0.5)


LENS = np.array([-0.4, 0.2, 0.002, -0.001, 0.0])  # k1, k2, p1, p2, k3: a wide-angle lens
LENS_PAN_DEG = 15.0  # the product sits this far off the lens axis (about 160 px)


@pytest.fixture(scope="module")
def distorted_can_truth() -> Truth:
    return _truth("cylinder", 11, distortion=LENS, pan_deg=LENS_PAN_DEG)


def test_a_distorting_lens_is_honoured_every_click_still_gives_the_surface_drawn_there(
    distorted_can_truth,
):
    assert distorted_can_truth.model.camera.has_distortion
    err = _errors_deg(distorted_can_truth)
    assert len(err) > 900
    assert np.median(err) < 0.6
    assert err.max() < 2.5


def test_the_same_ring_drawn_ignoring_the_lens_distortion_is_off_by_degrees(distorted_can_truth):
    # the check can tell: a pinhole projection through the same poses draws the wrong surface
    t = distorted_can_truth
    cam = t.model.camera
    pinhole = replace(t.model, camera=CameraModel(cam.K, cam.depth_scale, cam.T_world_camera))
    panorama = model_panorama(pinhole)
    assert panorama is not None
    ring = render_panorama_ring(panorama, pinhole.crops, 1000)
    coded = render_panorama_ring(panorama, t.coded_crops, 1000)
    err = _errors_deg(Truth(t.scan, pinhole, ring, coded, t.coded_crops))
    assert np.median(err) > 2.0
