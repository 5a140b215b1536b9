"""The pieces of repeat detection on their own: the lattice through detections, the look's symmetry."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pickgrid.repeat import learn_appearance
from pickgrid.repeat.detect import estimate_lattice, refine_lattice
from pickgrid.sim.tray import TraySpec, render_tray_scan
from tests.repeat.test_repeat import BOX, CAN, exemplar, size_of


def lattice_points(
    a1: np.ndarray, a2: np.ndarray, rows: int, cols: int, stagger: float
) -> np.ndarray:
    return np.array(
        [(i + stagger * (j % 2)) * a1 + j * a2 for i in range(cols) for j in range(rows)]
    )


@settings(max_examples=40, deadline=None)
@given(
    angle=st.floats(-np.pi, np.pi),
    step=st.floats(0.06, 0.12),
    ratio=st.floats(1.0, 2.2),
    packing=st.sampled_from(["rect", "hex", "oblique"]),
    seed=st.integers(0, 1000),
)
def test_the_lattice_through_detections_puts_every_product_on_a_site(
    angle: float, step: float, ratio: float, packing: str, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    c, s = np.cos(angle), np.sin(angle)
    d1, d2 = np.array([c, s]), np.array([-s, c])
    a2 = d2 * step * ratio + (0.3 * step * d1 if packing == "oblique" else 0.0)
    stagger = 0.5 if packing == "hex" else 0.0
    pts = lattice_points(step * d1, a2, 4, 5, stagger)
    keep = rng.random(len(pts)) > 0.2  # a fifth of the products missing
    keep[:3] = True
    xy = pts[keep] + rng.normal(0, 0.002, (int(keep.sum()), 2))
    lat = estimate_lattice(xy, np.ones(len(xy)), 0.9 * step)
    assert lat is not None
    lat, on = refine_lattice(lat, xy, np.ones(len(xy)))
    assert on.mean() >= 0.9
    cells = lat.cells(xy)
    assert len({tuple(c) for c in cells[on]}) == int(on.sum())  # one product per site


def test_too_few_detections_give_no_lattice() -> None:
    assert estimate_lattice(np.zeros((2, 2)), np.ones(2), 0.05) is None


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        (CAN, "none"),
        (replace(CAN, texture="plain"), "full"),
        (replace(BOX, texture="plain"), "half"),
        (BOX, "none"),
    ],
)
def test_the_look_knows_which_turns_look_alike(spec: TraySpec, expected: str) -> None:
    look = learn_appearance([exemplar(render_tray_scan(replace(spec, seed=21)))], size_of(spec))
    assert look.symmetry == expected
