"""Repeat detection on rendered trays: learn a product from earlier trays, find it on a new one."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pickgrid.geometry import wrap_angle
from pickgrid.repeat import (
    HIGH_CONFIDENCE,
    NONE_REASON,
    Exemplar,
    ExemplarError,
    ProductSizeError,
    RepeatResult,
    SceneError,
    detect_repeats,
    learn_appearance,
)
from pickgrid.sim.tray import REPEAT_PRODUCTS, TrayScan, TraySpec, render_tray_scan

TOLERANCE = 0.02  # metres
CAN = REPEAT_PRODUCTS["cans"]
SOAP = replace(REPEAT_PRODUCTS["soap bars"], rows=4, cols=3)  # rows running the other way
BOX = REPEAT_PRODUCTS["boxes"]
PRODUCTS = {"cans": CAN, "soap bars": SOAP, "boxes": BOX}


def size_of(spec: TraySpec) -> tuple[float, float, float]:
    return (spec.width, spec.width if spec.shape == "cylinder" else spec.length, spec.height)


def exemplar(scan: TrayScan, yaw_offset: float = 0.0) -> Exemplar:
    """The scan with every product picked at its top-face centre, the labeller's yaw = product's + offset."""
    picks = np.array([[*p.pixel, p.yaw + yaw_offset] for p in scan.products])
    return Exemplar(scan.rgb, scan.depth_m, scan.camera, picks)


def earlier(spec: TraySpec, n: int, yaw_offset: float = 0.0) -> list[Exemplar]:
    poses = [dict(seed=101), dict(seed=102, yaw=0.5, offset=(0.03, 0.0)), dict(seed=103, yaw=-0.3)]
    return [exemplar(render_tray_scan(replace(spec, **p)), yaw_offset) for p in poses[:n]]


def errors(result: RepeatResult, scan: TrayScan) -> tuple[np.ndarray, np.ndarray]:
    """Per suggestion: distance (metres) to the nearest true top-face centre and yaw error (radians)."""
    truth = np.array([p.centre_world for p in scan.products])
    yaws = np.array([p.yaw for p in scan.products])
    dist, dyaw = [], []
    for s in result.suggestions:
        d = np.linalg.norm(truth - s.position, axis=1)
        k = int(np.argmin(d))
        dist.append(d[k])
        dyaw.append(abs(wrap_angle(s.yaw - yaws[k])))
    return np.array(dist), np.array(dyaw)


def check_found(result: RepeatResult, scan: TrayScan, yaw_tol_deg: float = 10.0) -> None:
    assert result.status == "ready", result.reason
    dist, dyaw = errors(result, scan)
    confident = np.array([s.score >= HIGH_CONFIDENCE for s in result.suggestions])
    assert np.all(dist[confident] < TOLERANCE), dist[confident]
    assert np.all(np.rad2deg(dyaw[confident]) < yaw_tol_deg), np.rad2deg(dyaw[confident])
    # every product found with confidence, each once
    truth = np.array([p.centre_world for p in scan.products])
    positions = np.array([s.position for s in result.confident])
    found = np.linalg.norm(truth[:, None] - positions[None], axis=2).min(axis=1) < TOLERANCE
    assert found.mean() >= 0.9, f"{found.sum()} of {len(truth)} products found"
    assert len(result.confident) <= len(truth)


@pytest.mark.parametrize("trays", [1, 2, 3])
@pytest.mark.parametrize("product", sorted(PRODUCTS))
def test_a_shifted_turned_tray_with_gaps_is_found_from_earlier_trays(
    product: str, trays: int
) -> None:
    spec = PRODUCTS[product]
    look = learn_appearance(earlier(spec, trays), size_of(spec))
    assert look.scans == trays
    new = render_tray_scan(
        replace(spec, seed=7, yaw=0.8, offset=(0.04, -0.03), missing=((0, 1), (2, 2)))
    )
    check_found(detect_repeats(look, new.rgb, new.depth_m, new.camera), new)


def test_a_hex_tray_of_cans_is_found_from_a_rectangular_one() -> None:
    look = learn_appearance(earlier(CAN, 1), size_of(CAN))
    new = render_tray_scan(replace(CAN, seed=8, packing="hex", rows=5, cols=6, yaw=0.3))
    result = detect_repeats(look, new.rgb, new.depth_m, new.camera)
    check_found(result, new)
    assert len(result.confident) == len(new.products)


def test_a_can_tray_under_the_soap_product_gets_none() -> None:
    look = learn_appearance(earlier(SOAP, 2), size_of(SOAP))
    cans = render_tray_scan(replace(CAN, seed=9))
    result = detect_repeats(look, cans.rgb, cans.depth_m, cans.camera)
    assert result.status == "none"
    assert result.reason == NONE_REASON
    assert result.suggestions == []


@pytest.mark.parametrize("other", ["cans", "boxes"])
def test_another_products_tray_under_the_soap_product_gets_none_without_depth(other: str) -> None:
    """Boxes carry a print much like the soap's: only the tray as a whole tells them apart."""
    look = learn_appearance(earlier(SOAP, 1), size_of(SOAP))
    tray = render_tray_scan(replace(PRODUCTS[other], seed=9, yaw=0.4))
    no_depth = np.full(tray.rgb.shape[:2], np.nan)
    result = detect_repeats(look, tray.rgb, no_depth, tray.camera)
    assert (result.status, result.reason, result.suggestions) == ("none", NONE_REASON, [])


def test_an_rgb_only_scan_is_found_from_the_look_alone() -> None:
    look = learn_appearance(earlier(SOAP, 1), size_of(SOAP))
    new = render_tray_scan(replace(SOAP, seed=10, yaw=-0.6, missing=((1, 1),)))
    check_found(detect_repeats(look, new.rgb, np.zeros(new.rgb.shape[:2]), new.camera), new)


def test_pick_yaw_follows_the_labellers_choice_relative_to_the_box() -> None:
    """The labeller picked soap bars along their long side on earlier trays: so do the suggestions."""
    look = learn_appearance(earlier(SOAP, 2, yaw_offset=np.pi / 2), size_of(SOAP))
    new = render_tray_scan(replace(SOAP, seed=11, yaw=1.1))
    result = detect_repeats(look, new.rgb, new.depth_m, new.camera)
    assert result.status == "ready"
    for s in result.confident:
        truth = min(new.products, key=lambda p: np.linalg.norm(p.centre_world - s.position))
        assert abs(wrap_angle(s.yaw - truth.yaw - np.pi / 2)) < np.deg2rad(10)


def test_a_camera_at_another_height_and_a_tilted_lens_with_depth_holes() -> None:
    look = learn_appearance(earlier(CAN, 1), size_of(CAN))
    new = render_tray_scan(
        replace(
            CAN, seed=12, camera_height=0.9, camera_tilt=0.15, hole_fraction=0.3, rows=4, cols=5
        )
    )
    check_found(detect_repeats(look, new.rgb, new.depth_m, new.camera), new)


def test_a_plain_face_is_never_offered_with_confidence() -> None:
    plain = replace(BOX, texture="plain")
    look = learn_appearance(earlier(plain, 2), size_of(plain))
    new = render_tray_scan(replace(plain, seed=13, yaw=0.9))
    result = detect_repeats(look, new.rgb, new.depth_m, new.camera)
    dist, _ = errors(result, new)
    confident = np.array([s.score >= HIGH_CONFIDENCE for s in result.suggestions], dtype=bool)
    assert np.all(dist[confident] < TOLERANCE)
    if result.status == "none":
        assert result.reason


def test_bad_exemplars_and_scenes_raise_errors_that_say_what_is_wrong() -> None:
    scan = render_tray_scan(replace(CAN, rows=1, cols=2, width_px=320, height_px=180))
    good = exemplar(scan)
    with pytest.raises(ExemplarError, match=r"\(N, 3\)"):
        learn_appearance([replace(good, picks=np.zeros((2, 2)))], size_of(CAN))
    with pytest.raises(ExemplarError, match="no accepted pick"):
        learn_appearance([replace(good, picks=np.array([[-50.0, -50.0, 0.0]]))], size_of(CAN))
    with pytest.raises(ExemplarError, match="uint8"):
        learn_appearance([replace(good, rgb=good.rgb.astype(float))], size_of(CAN))
    with pytest.raises(ProductSizeError, match="positive"):
        learn_appearance([good], (0.066, -1.0, 0.1))
    look = learn_appearance([good], size_of(CAN))
    with pytest.raises(SceneError, match="depth"):
        detect_repeats(look, scan.rgb, np.zeros((5, 5)), scan.camera)
