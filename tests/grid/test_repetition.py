"""A tray whose whole scan looks like the products: only the image's repetition tells the pitch.

A synthetic RGB-only photograph (no depth, the camera assumed straight down) of a seedling tray
that fills the scan: dark soil with grit in every cell, plants of every size (some cells bare),
thin black walls between the cells. The seeds' look is "too common" and the first cell's patch
matches no other cell, so neither tells a site with a product from one between two. Before the
repetition evidence the step choice fell back to the largest step compatible with the corners
(a third of the row, 17 of 48 cells) and one clicked row stayed one row (8 of 48).

Two later cues tell this tray too: the look learned on the scan (a cell's centre against its
walls, `pickgrid.grid.learned`) and the seeds' shape template (the walls around every cell). The
repetition speaks only where presence cannot tell at most seeds, so its own test leaves those two
out (as on a photograph where neither fits), and a second test checks that it stays silent where
the learned look tells.
"""

import numpy as np
import pytest

from pickgrid.grid import evidence as evidence_module
from pickgrid.grid import suggest_grid
from pickgrid.grid.evidence import REPEAT_NCC, Evidence

from .test_photo_arrays import H, W, camera_for, seeds_at

PITCH = 60.0  # px between cell centres
FOOTPRINT_PX = 52.0  # a pot's top face, inside its walls
SIZE = (0.05, 0.05, 0.05)
ROWS, COLS = 6, 8


def draw_tray(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 tray filling the scan and its cell centres (ROWS * COLS, 2), row by row."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), (70.0, 55.0, 40.0)) + rng.normal(0, 6, (H, W, 3))
    img[rng.random((H, W)) < 0.06] = (200, 190, 170)  # grit
    yy, xx = np.mgrid[0:H, 0:W]
    centres = []
    for i in range(ROWS):
        for j in range(COLS):
            u, v = 30 + j * PITCH, 30 + i * PITCH
            centres.append((u, v))
            for _ in range(int(rng.integers(0, 13))):  # leaves: none to a dozen
                a, r = rng.uniform(0, 2 * np.pi), rng.uniform(2, 16)
                cu, cv = u + r * np.cos(a), v + r * np.sin(a)
                img[np.hypot(xx - cu, yy - cv) < rng.uniform(4, 9)] = (90, 170, 60)
    for i in range(ROWS + 1):
        v = int(30 + (i - 0.5) * PITCH)
        img[max(v - 2, 0) : v + 3, :] = (20, 20, 22)
    for j in range(COLS + 1):
        u = int(30 + (j - 0.5) * PITCH)
        img[:, max(u - 2, 0) : u + 3] = (20, 20, 22)
    return np.clip(img, 0, 255).astype(np.uint8), np.array(centres, float)


def _found(result, truth: np.ndarray) -> tuple[int, int]:
    uv = np.array([[s["u"], s["v"]] for s in result.suggestions]).reshape(-1, 2)
    d = np.linalg.norm(truth[:, None] - uv[None], axis=2)
    return int(np.sum(d.min(axis=1) < 0.25 * FOOTPRINT_PX)), len(uv)


CELLS = {
    "corners": [(0, 0), (0, COLS - 1), (ROWS - 1, COLS - 1), (ROWS - 1, 0)],  # the step
    "row": [(0, j) for j in range(COLS)],  # one row: the row spacing and the extent
}


@pytest.mark.parametrize("cells", list(CELLS.values()), ids=list(CELLS))
def test_a_tray_that_looks_alike_everywhere_is_found_by_its_repetition(cells, monkeypatch):
    # the learned look and the seeds' shape left out: neither then tells, only the repetition
    monkeypatch.setattr(evidence_module, "_learned", lambda *args: None)
    monkeypatch.setattr(evidence_module, "shape_template", lambda *args, **kwargs: None)
    rgb, truth = draw_tray()
    seeds = seeds_at(truth[[i * COLS + j for i, j in cells]])
    result = suggest_grid(
        rgb, np.zeros((H, W)), camera_for(SIZE, FOOTPRINT_PX), seeds, SIZE, method="ours"
    )
    assert result.evidence["appearance"] is False  # the look cannot tell here
    hit, count = _found(result, truth)
    assert hit >= 44, (hit, count)  # was 17 (corners) and 8 (row) of 48
    assert count <= 50, (hit, count)


@pytest.mark.parametrize("cells", list(CELLS.values()), ids=list(CELLS))
def test_the_repetition_stays_silent_where_the_learned_look_tells(cells, monkeypatch):
    blind = []
    spoke = evidence_module._blind_at_seeds
    monkeypatch.setattr(
        evidence_module, "_blind_at_seeds", lambda ev, uv: blind.append(spoke(ev, uv)) or blind[-1]
    )
    rgb, truth = draw_tray()
    seeds = seeds_at(truth[[i * COLS + j for i, j in cells]])
    result = suggest_grid(
        rgb, np.zeros((H, W)), camera_for(SIZE, FOOTPRINT_PX), seeds, SIZE, method="ours"
    )
    assert result.evidence["appearance"] is True  # the learned look tells a centre from a wall
    assert blind and not any(blind)  # so the image's repetition is not asked
    hit, count = _found(result, truth)
    assert hit >= 44, (hit, count)
    assert count <= 50, (hit, count)


def _evidence(grey: np.ndarray, footprint_px: float) -> Evidence:
    """Evidence over a grey image at full resolution (factor 1) with only the grey map set."""
    h, w = grey.shape
    empty = np.full((h, w), np.nan, np.float32)
    return Evidence(
        factor=1,
        footprint_px=footprint_px,
        valid=np.zeros((h, w), np.float32),
        depth_match=empty,
        ncc=None,
        grey=grey.astype(np.float32),
    )


def _cells(pitch: float, wall: int = 3) -> np.ndarray:
    """(200, 300) grey: noise-free columns of `pitch` px between dark walls, mid-grey inside (the
    scale of the downscaled evidence maps: a product about 18 px across)."""
    img = np.full((200, 300), 120.0)
    x = np.arange(300)
    img[:, (x % pitch) < wall] = 20.0
    return img


def test_repetition_holds_at_the_pitch_and_breaks_a_third_of_a_pitch_off():
    ev = _evidence(_cells(20.0), 18.0)
    a = np.array([[90.0, 100.0]])
    assert ev.repetition(a, a + [20.0, 0.0])[0] >= 1.0  # one pitch on: the same cell
    assert np.isnan(ev.repetition(a, a + [0.0, 20.0])[0])  # along the walls: a plain profile
    # a pitch and a third on: a wall where the cell's middle was
    assert ev.repetition(a, a + [26.7, 0.0])[0] < 1.0


def test_repetition_cannot_tell_on_plain_table_nor_at_twice_the_pitch():
    plain = _evidence(np.full((200, 300), 200.0), 18.0)
    a = np.array([[90.0, 100.0]])
    assert np.isnan(plain.repetition(a, a + [20.0, 0.0])[0])  # self-similar, but no evidence
    ev = _evidence(_cells(20.0), 18.0)
    # two pitches on, the image repeats under half that step as well: a finer lattice (or a
    # mesh) repeats there too, so this step is not the one the image shows
    assert np.isnan(ev.repetition(a, a + [40.0, 0.0])[0])
    step, half = ev.repetition_ncc(a, a + [40.0, 0.0])
    assert step[0] >= REPEAT_NCC and half[0] >= REPEAT_NCC
