"""Rendered object scans and their models, built once per test session (a few seconds each)."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass

import numpy as np
import pytest

from pickgrid.orient import ObjectModel, build_object_model
from pickgrid.sim.inhand import (
    ObjectScanViews,
    make_product,
    render_inhand_view,
    render_object_scan,
)


@dataclass
class Scanned:
    scan: ObjectScanViews
    model: ObjectModel

    @property
    def views_m(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        cam = self.scan.camera
        return [(rgb, cam.depth_metres(d), T) for rgb, d, T in self.scan.views]

    def inhand(self, yaw: float, seed: int, **kwargs):
        view = render_inhand_view(
            self.scan.product,
            yaw,
            seed=seed,
            T_gripper_body_scan=self.scan.T_gripper_body,
            **kwargs,
        )
        return view, view.camera.depth_metres(view.depth_raw)


def _scanned(kind: str, print_kind: str, seed: int) -> Scanned:
    product = make_product(kind, print_kind, seed=seed)
    scan = render_object_scan(product, 12, seed=seed)
    views = [(rgb, scan.camera.depth_metres(d), T) for rgb, d, T in scan.views]
    return Scanned(scan, build_object_model(views, scan.camera, product.size))


@pytest.fixture(scope="session")
def labelled_can() -> Scanned:
    return _scanned("cylinder", "label", 11)


@pytest.fixture(scope="session")
def plain_can() -> Scanned:
    return _scanned("cylinder", "plain", 12)


@pytest.fixture(scope="session")
def half_turn_can() -> Scanned:
    return _scanned("cylinder", "half_turn", 13)


def format1_bytes(model: ObjectModel, version: int = 1) -> bytes:
    """The blob `ObjectModel.to_bytes` wrote before the model kept its scan camera and poses (format
    1, as deployed databases hold it): written here field by field, not through the current code."""
    meta = {
        "version": version,
        "stated_size": list(model.stated_size),
        "measured_size": list(model.measured_size),
        "keypoints_per_view": list(model.keypoints_per_view),
    }
    buf = io.BytesIO()
    np.savez(
        buf,
        meta=np.frombuffer(json.dumps(meta).encode(), np.uint8),
        points=model.points,
        descriptors=model.descriptors,
        view_of=model.view_of,
        crops=model.crops,
        face_azimuths=model.face_azimuths,
        centre_xy=model.centre_xy,
    )
    return buf.getvalue()
