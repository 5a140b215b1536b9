"""The per-scan look learned from the clicks (`pickgrid.grid.learned`), on synthetic RGB-only
photographs: a tray of seedling pots whose look is everywhere on the scan (soil, walls, plants,
the first pot's patch matching nothing), and round caps in many colours."""

import numpy as np
import pytest

from pickgrid.grid import suggest_grid
from pickgrid.grid.evidence import appearance_map, build_evidence
from pickgrid.grid.learned import (
    MIXTURE_FLOOR,
    LearnedLook,
    feature_maps,
    learn_look,
    look_groups,
    outline_points,
    pair_midpoints,
)
from pickgrid.grid.ours import _centred, _Frame, pose_plane
from pickgrid.grid.scene import seeds_on_plane
from tests.grid.test_photo_arrays import H, W, camera_for, draw_peas, found, seeds_at
from tests.grid.test_shape_evidence import CORNERS, GRID, PITCH, _evidence

POT_PX = 46.0
POT = (0.06, 0.06, 0.06)


def draw_pots(rows: int, cols: int, pitch: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 tray of square pots `pitch` px apart, and their centres (rows * cols, 2):
    brown soil with its own grain and grit in every pot, a green rosette of 5-7 leaves in most
    (none in the first, so that its patch matches no other pot), dark plastic between them."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), (38.0, 36.0, 34.0)) + rng.normal(0, 4, (H, W, 3))
    x0, y0 = (W - (cols - 1) * pitch) / 2, (H - (rows - 1) * pitch) / 2
    centres = np.array([[x0 + j * pitch, y0 + i * pitch] for i in range(rows) for j in range(cols)])
    yy, xx = np.mgrid[0:H, 0:W]
    for k, (u, v) in enumerate(centres):
        on = (np.abs(xx - u) <= POT_PX / 2) & (np.abs(yy - v) <= POT_PX / 2)
        soil = np.array([95.0, 70.0, 50.0]) * (1 + rng.normal(0, 0.25, (H, W, 1)))
        img[on] = soil[on]
        img[on & (rng.random((H, W)) < 0.06)] = (200, 190, 170)
        if k > 0 and rng.random() < 0.6:
            n = int(rng.integers(5, 8))
            r_leaf = rng.uniform(0.1, 0.17) * POT_PX
            for a in rng.uniform(0, 2 * np.pi) + np.arange(n) * 2 * np.pi / n:
                cu, cv = u + 0.18 * POT_PX * np.cos(a), v + 0.18 * POT_PX * np.sin(a)
                img[np.hypot(xx - cu, yy - cv) <= r_leaf] = (80, 170, 60)
    return np.clip(img, 0, 255).astype(np.uint8), centres


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_row_of_pots_clicked_finds_the_whole_tray_when_every_pot_looks_alike(seed):
    """The whole first row of a 5 x 6 tray clicked, no depth. Every pot looks like the clicked
    ones, so the nearest-seed look cannot tell where products are; the first pot's patch (plain
    soil) matches no other. Before: 17, 29 and 17 of 30 (the lattice stopped at the seeds'
    extent or short of it)."""
    rows, cols = 5, 6
    img, centres = draw_pots(rows, cols, 56.0, seed)
    seeds = seeds_at(centres[:cols])
    res = suggest_grid(img, np.zeros((H, W)), camera_for(POT, POT_PX), seeds, POT)
    assert found(res, centres, 0.25 * POT_PX) == (rows * cols, rows * cols)
    assert res.to_dict()["evidence"]["appearance"] is True


def draw_caps(rows: int, cols: int, pitch: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 round caps 16 px across in random bright colours, lit from above (brighter
    at the centre), `pitch` px apart on a dark grey case, and their centres (rows * cols, 2)."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), 60.0) + rng.normal(0, 3, (H, W, 3))
    x0, y0 = (W - (cols - 1) * pitch) / 2, (H - (rows - 1) * pitch) / 2
    centres = np.array([[x0 + j * pitch, y0 + i * pitch] for i in range(rows) for j in range(cols)])
    yy, xx = np.mgrid[0:H, 0:W]
    for u, v in centres:
        d = np.hypot(xx - u, yy - v)
        on = d <= 8.0
        colour = rng.uniform(40, 255, 3)
        img[on] = colour * (1.0 - 0.4 * (d[on, None] / 8.0) ** 2)
    return np.clip(img, 0, 255).astype(np.uint8), centres


def test_the_learned_look_finds_caps_of_colours_no_seed_has_and_not_the_gaps():
    """Caps in many colours, four clicked: the model learns that colour varies among products
    and scores the centres of caps of other colours above the points between them."""
    img, centres = draw_caps(8, 10, 20.0, 3)
    fp = 16.0
    feats = feature_maps(img, fp)
    spread = 1.4826 * np.median(
        np.abs(feats.reshape(-1, feats.shape[2]) - np.median(feats.reshape(-1, feats.shape[2]), 0)),
        axis=0,
    )
    z = feats / np.maximum(spread, 1e-3)
    seeds = centres[[0, 1, 10, 79]]
    look = learn_look(z, seeds, fp)
    assert look is not None
    score = look.score_map()
    at = np.round(centres).astype(int)
    mids = np.round(0.5 * (centres[:-1] + centres[1:])[np.arange(79) % 10 != 9]).astype(int)
    assert np.mean(score[at[:, 1], at[:, 0]] > 0) >= 0.95
    assert np.mean(score[mids[:, 1], mids[:, 0]] < 0) >= 0.95
    # the nearest seed's look, widened by the seeds' many colours, tells the gaps far less well
    near = appearance_map(img.astype(np.float32), seeds, fp)
    assert near is not None and near.learned is not None
    assert np.mean(near.distance_ratio()[mids[:, 1], mids[:, 0]] >= 1.0) > 0.5


def test_the_learned_look_says_nothing_where_clicks_are_not_told_from_their_surroundings():
    """Noise everywhere: held-out seeds rank no higher than the points around them."""
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (H, W, 3)).astype(np.uint8)
    z = feature_maps(img, 16.0)
    z = (z - z.mean(axis=(0, 1))) / z.std(axis=(0, 1))
    seeds = np.array([[100.0, 100.0], [140.0, 100.0], [100.0, 180.0], [300.0, 300.0]])
    assert learn_look(z, seeds, 16.0) is None


def test_negatives_are_never_where_a_product_could_be_centred():
    """Outline points lie half a footprint from their seed, pair midpoints only between seeds
    closer than twice the minimum pitch."""
    seed = np.array([50.0, 60.0])
    out = outline_points(seed, 20.0)
    d = np.linalg.norm(out - seed, axis=1)
    assert (
        len(out) == 8 and d.min() == pytest.approx(10.0) and d.max() == pytest.approx(10 * 2**0.5)
    )
    seeds = np.array([[0.0, 0.0], [20.0, 0.0], [100.0, 0.0]])
    np.testing.assert_allclose(pair_midpoints(seeds, 20.0), [[10.0, 0.0]])


def test_a_first_patch_match_does_not_rescue_a_site_the_learned_look_says_is_no_centre():
    """Peas on a white table: where the first pea's patch matches a point of the table (as it
    matches a saucer's shaded rim in a photograph) that the learned look says is no product's
    centre, and whose look is unlike every seed, the site is absent; the seeds' shape, checked on
    every seed, still rescues a site whose colour no seed has."""
    ev = _evidence(draw_peas(GRID), CORNERS)
    assert ev.appearance is not None and ev.appearance.learned is not None
    table = GRID[:3] + [0.5 * PITCH, -1.5 * PITCH]  # above the first row, between columns
    rows, cols, _, _ = ev._windows(table, 0.25)
    learned = ev.appearance.at(rows, cols, which="learned").reshape(len(table), -1)
    assert np.all(learned.max(axis=1) < 0.5)  # the learned look: no centre there
    assert ev.ncc is not None
    ev.ncc[rows, cols] = 0.9  # the first pea's patch matches there
    assert np.all(ev.presence(table, radius_frac=0.25) < 1.0)  # was 1.6: "a product"
    ev.shape_ncc = np.full_like(ev.ncc, -1.0)
    ev.shape_ncc[rows, cols] = 0.9  # the seeds' shape matches there: a product of a new colour
    assert np.all(ev.presence(table, radius_frac=0.25) >= 1.0)
    assert np.all(ev.presence(GRID[:3], radius_frac=0.25) >= 1.0)  # the clicked row's peas


WELL = (0.0069, 0.0056, 0.014)  # an oblique 96-well plate's well, footprint 26 x 21 px
WELL_PX = 26.0


def draw_plate(rows: int, cols: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 black plate on a blue cloth, plain dark wells with a grey rim 32 px apart
    along a row and 27 px between rows, and their centres (rows * cols, 2). A well's inside is
    plain, so the first seed's patch has no texture to match (no template) and there is no depth:
    the localisation map is flat everywhere."""
    rng = np.random.default_rng(seed)
    pu, pv = 32.0, 27.0
    img = np.full((H, W, 3), (40.0, 70.0, 150.0)) + rng.normal(0, 6, (H, W, 3))
    x0, y0 = (W - (cols - 1) * pu) / 2, (H - (rows - 1) * pv) / 2
    centres = np.array([[x0 + j * pu, y0 + i * pv] for i in range(rows) for j in range(cols)])
    yy, xx = np.mgrid[0:H, 0:W]
    plate = (xx > x0 - pu) & (xx < x0 + cols * pu) & (yy > y0 - pv) & (yy < y0 + rows * pv)
    img[plate] = (35.0, 35.0, 38.0)
    for u, v in centres:
        r = np.hypot(xx - u, yy - v)
        img[(r > 9) & (r <= 11.5)] = (90, 90, 95)
        img[r <= 9] = (12, 12, 14)
    return np.clip(img + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8), centres


@pytest.mark.parametrize("seed", [0, 1])
def test_the_lattice_score_counts_learned_centres_where_nothing_localises(seed):
    """Plain wells, no depth: the localisation map is flat, so the score that chooses between the
    footprint orders (`_centred`) had penalties only and the lattice with the fewest sites won (a
    black 96-well plate with its first row clicked: the clicked 12 wells and nothing beyond,
    both lattices scoring 0 or less). The learned look's "a centre" now counts: the whole plate
    scores above its clicked row, and a plate shifted half a pitch (nodes on the rims and between
    wells) below it."""
    rows, cols = 8, 12
    img, centres = draw_plate(rows, cols, seed)
    cam = camera_for(WELL, WELL_PX)
    plane = pose_plane(cam, WELL[2])
    seeds = centres[:cols]
    ev = build_evidence(img, np.full((H, W), np.nan), cam, plane, 21.0, seeds[0], 0.004, seeds)
    assert ev.ncc is None and ev.appearance is not None and ev.appearance.learned is not None
    pts = seeds_on_plane(cam, plane, centres)
    frame = _Frame(pts[0], plane.basis(pts[1] - pts[0]), plane, cam, (H, W))
    xy = frame.to2(pts)
    whole, row = _centred(xy, ev, frame), _centred(xy[:cols], ev, frame)
    assert whole > row >= 0.5 * cols  # was 0.0 and 0.0
    off = frame.to2(seeds_on_plane(cam, plane, centres + [16.0, 13.5]))
    assert _centred(off, ev, frame) < row


def test_seeds_of_two_looks_are_split_into_their_two_groups():
    """Complete linkage on the seeds' features: two tight clusters far apart come back as
    themselves, in order of their first seed; one group asks for no split."""
    rng = np.random.default_rng(1)
    x = np.vstack([rng.normal(0, 0.1, (3, 11)), rng.normal(3, 0.1, (2, 11))])[[0, 3, 1, 4, 2]]
    assert look_groups(x, 2) == [[0, 2, 4], [1, 3]]
    assert look_groups(x, 1) == [[0, 1, 2, 3, 4]]


def test_a_look_of_two_groups_calls_a_centre_where_either_does_and_never_says_no_centre():
    """Two groups' discriminants on a map of two features (and the chromaticity ones, which
    place every pixel in the first group's colour): the score is the better group's, and where
    neither calls a centre it is floored at "cannot tell" (L = 4 ** score >= 0.5); a pixel of a
    colour no group of seeds has is "cannot tell" whatever the discriminants say."""
    z = np.zeros((4, 4, 11), np.float32)
    z[0, 0, 0], z[0, 1, 1], z[0, 2, :2] = 2.0, 2.0, -3.0
    z[0, 3, 0] = 2.0
    z[0, 3, 7:11] = 5.0  # a colour far from every seed's
    w = np.zeros((2, 11))
    w[0, 0], w[1, 1] = 1.0, 1.0
    colours = [(np.zeros((1, 4)), 1.0), (np.zeros((2, 4)), 1.0)]
    look = LearnedLook(w, np.zeros(2), np.ones(2), z, 2.0, colours=colours)
    score = look.score_map()
    assert look.groups == 2
    assert score[0, 0] == pytest.approx(2.0) and score[0, 1] == pytest.approx(2.0)
    assert score[0, 2] == pytest.approx(MIXTURE_FLOOR)  # -3 from both: not "no centre"
    assert score[0, 3] == pytest.approx(MIXTURE_FLOOR)  # 2 by the first group, but unlike colour
    assert 4.0**MIXTURE_FLOOR >= 0.5
