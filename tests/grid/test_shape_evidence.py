"""Products that share a shape but not a print (markers in many colours): the seeds' mean shape.

Synthetic RGB-only photographs (no depth, the camera straight down as in
`benchmarks/grid_real.py`) of caps in an array on a dark case: every cap has its own colour, its
own highlight and its own printed stroke. The first seed's patch then matches the other caps off
their centres (its highlight and stroke are its own); the seeds' mean template of the
contrast-normalised scan keeps only the outline they share. The scan test failed before the shape
template (issue 9, markers_case: 0.54-0.91).
"""

import numpy as np
import pytest

from pickgrid.grid import suggest_grid
from pickgrid.grid.evidence import build_evidence, shape_template
from pickgrid.grid.ours import pose_plane
from tests.grid.test_photo_arrays import FOOTPRINT_PX, SIZE, H, W, camera_for, draw_peas, seeds_at

ROWS, COLS, PITCH = 8, 10, 18.0
GRID = np.array([[150 + j * PITCH, 130 + i * PITCH] for i in range(ROWS) for j in range(COLS)])
CORNERS = GRID[[0, COLS - 1, ROWS * COLS - 1, (ROWS - 1) * COLS]]
PALETTE = np.array(
    [
        [200, 30, 40],
        [240, 220, 60],
        [40, 170, 80],
        [60, 110, 220],
        [230, 230, 230],
        [150, 60, 170],
        [240, 140, 40],
        [110, 200, 230],
        [120, 120, 120],
        [230, 150, 170],
    ],
    float,
)


def draw_caps(centres: np.ndarray, seed: int) -> np.ndarray:
    """(H, W, 3) uint8: a dark case and a cap at each centre, each of a colour from PALETTE,
    shaded towards its rim, with a white highlight 2-4.5 px off its centre and a dark printed
    stroke at its own angle."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), 45.0) + rng.normal(0, 2.0, (H, W, 3))
    yy, xx = np.mgrid[0:H, 0:W]
    r = FOOTPRINT_PX / 2
    for u, v in centres:
        d = np.hypot(xx - u, yy - v)
        on = d <= r
        img[on] = PALETTE[rng.integers(len(PALETTE))] * (1.0 - 0.25 * (d[on, None] / r) ** 2)
        a, off = rng.uniform(0, 2 * np.pi), rng.uniform(2.0, 4.5)
        img[on & (np.hypot(xx - u - off * np.cos(a), yy - v - off * np.sin(a)) <= 2.5)] = 255.0
        b = rng.uniform(0, np.pi)
        along = (xx - u) * np.cos(b) + (yy - v) * np.sin(b)
        across = -(xx - u) * np.sin(b) + (yy - v) * np.cos(b)
        img[on & (np.abs(across) < 1.2) & (np.abs(along) < 0.6 * r)] = 30.0
    return np.clip(img, 0, 255).astype(np.uint8)


def test_caps_of_many_colours_and_prints_are_located_by_their_shared_shape():
    """Four corner clicks on six such cases. Before: 69 % of the caps had a suggestion within a
    quarter of the footprint (the rest sat where the first cap's highlight and stroke matched);
    now at least 90 %."""
    cam = camera_for()
    share = []
    for seed in range(6):
        result = suggest_grid(
            draw_caps(GRID, seed), np.zeros((H, W)), cam, seeds_at(CORNERS), SIZE, method="ours"
        )
        uv = np.array([[s["u"], s["v"]] for s in result.suggestions]).reshape(-1, 2)
        assert len(uv) <= len(GRID) + 2
        d = np.linalg.norm(GRID[:, None] - uv[None], axis=2).min(axis=1)
        share.append(np.mean(d < 0.25 * FOOTPRINT_PX))
    assert np.mean(share) >= 0.9


def _evidence(img: np.ndarray, seeds: np.ndarray):
    cam = camera_for()
    plane = pose_plane(cam, SIZE[2])
    no_depth = np.full((H, W), np.nan)  # what the checked inputs make of an all-zero depth image
    return build_evidence(img, no_depth, cam, plane, FOOTPRINT_PX, seeds[0], 0.004, seeds)


def test_the_shape_is_left_out_where_the_first_patch_matches_the_seeds_better():
    """Peas of one look: the first pea's own patch matches the others better than the seeds'
    mean shape does, so the shape adds nothing (its cue and snap stay off); caps of many prints:
    the shape matches better and is used."""
    peas = draw_peas(GRID)
    assert _evidence(peas, CORNERS).shape_ncc is None
    caps = _evidence(draw_caps(GRID, 0), CORNERS)
    assert caps.shape_ncc is not None
    # from 2 px off, the better of the two templates puts every cap's suggestion within 0.15
    # footprints of its centre; the first patch alone leaves a fifth of them off
    for locate, least, most in ((caps.locate, 0.0, 0.85), (caps.locate_best, 0.95, 1.0)):
        moved, score = locate(GRID + 2.0, 0.25)
        err = np.linalg.norm(moved - GRID, axis=1)
        assert least <= np.mean(np.isfinite(score) & (err < 0.15 * FOOTPRINT_PX)) <= most


@pytest.mark.parametrize("turns", [True, False])
def test_the_shape_template_finds_each_seed_from_the_others_only(turns):
    """Leave-one-out: a seed on a plain stretch of the case is not found by the caps' template."""
    small = draw_caps(GRID, 1).astype(np.float32)
    seeds = np.vstack([CORNERS, [[60.0, 60.0]]])  # the last one on the bare case
    shape = shape_template(small, seeds, FOOTPRINT_PX, quarter_turns=turns)
    assert shape is not None
    assert shape.located[:4].all()
    assert not shape.located[4]


def test_channel_sum_and_max_are_numpys_reductions_bit_for_bit():
    """The per-channel passes that replace img.sum(axis=2) and img.max(axis=2) (a reduction over
    so short a last axis is slow) give the very same values, NaN included, on strided views too."""
    from pickgrid.grid.evidence import _channel_max, _channel_sum

    rng = np.random.default_rng(4)
    for dtype in (np.float32, np.float64):
        img = (rng.random((37, 53, 3)) * 255.7 - 20.0).astype(dtype)
        img[3, 4, 1] = np.nan
        for view in (img, img[::2, 1::3]):
            np.testing.assert_array_equal(_channel_sum(view), view.sum(axis=2))
            np.testing.assert_array_equal(_channel_max(view), view.max(axis=2))
            assert _channel_sum(view).dtype == dtype and _channel_max(view).shape == view.shape[:2]


def test_two_clicks_make_no_mean_shape():
    """With two seeds each one's template is the other's patch: one match says nothing of a
    shared outline, and the shape took over the fill past the clicked row (issue 9,
    pink_lady_tray row: the apples of the other rows, whose learned look is a centre, were
    refused for not matching the two clicked apples' outline; recall 0.54)."""
    caps = draw_caps(GRID, 0)
    assert _evidence(caps, GRID[[0, 1]]).shape_ncc is None
    assert _evidence(caps, GRID[[0, 1, COLS]]).shape_ncc is not None


def test_the_pink_tray_clicked_along_one_row_is_filled_past_it():
    from tests.grid.grid_helpers import ours_on_photo

    out = ours_on_photo("pink_lady_tray", "row")
    assert out.recall >= 0.8  # 0.54 with the two clicked apples' shape in charge
