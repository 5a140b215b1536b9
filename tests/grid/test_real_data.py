"""The real-photograph benchmark's data is well-formed and its harness runs (benchmarks/grid_real.py)."""

import dataclasses
import json
import re
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from benchmarks import grid_real
from benchmarks.grid_real import DATA, PROTOCOLS

NAMES = grid_real.photo_names()
REQUIRED = {"name", "image", "lattice", "footprint_px", "yaw", "product", "sites"}


def spec(name: str) -> dict:
    return json.loads((DATA / f"{name}.json").read_text())


def test_the_data_set_is_small_and_every_photo_is_described_in_sources():
    total = sum(p.stat().st_size for p in DATA.rglob("*") if p.is_file())
    assert total < 20e6, f"benchmarks/data/real holds {total / 1e6:.1f} MB"
    sources = (DATA / "SOURCES.md").read_text()
    assert NAMES, "no photos found"
    for name in NAMES:
        assert f"`{name}`" in sources, f"SOURCES.md does not describe {name}"


@pytest.mark.parametrize("name", NAMES)
def test_truth_file_is_well_formed(name):
    s = spec(name)
    assert s.keys() >= REQUIRED, f"missing {REQUIRED - s.keys()}"
    assert s["name"] == name
    assert s["lattice"] in ("rect", "hex")
    image = cv2.imread(str(DATA / s["image"]), cv2.IMREAD_COLOR)
    assert image is not None, s["image"]
    H, W = image.shape[:2]
    fp = np.array(s["footprint_px"], float)
    assert fp.shape == (2,) and np.all(fp > 0)
    assert all(site["present"] in (True, False, None) for site in s["sites"])
    indices = [tuple(site["index"]) for site in s["sites"]]
    assert len(set(indices)) == len(indices), "two sites share a lattice index"
    present = np.array([[t["u"], t["v"]] for t in s["sites"] if t["present"]])
    assert len(present) >= 2
    every = np.array([[t["u"], t["v"]] for t in s["sites"]], float)
    off = every[~np.all((every >= -0.5) & (every <= [W - 0.5, H - 0.5]), axis=1)]
    assert not len(off), f"site centres off the {W}x{H} image: {off.tolist()}"
    gaps = np.linalg.norm(present[:, None] - present[None], axis=2) + 1e9 * np.eye(len(present))
    assert gaps.min() > 0.5 * fp.min(), "two true centres closer than half a footprint"
    if "camera" in s:
        depth = cv2.imread(str(DATA / s["camera"]["depth"]), cv2.IMREAD_UNCHANGED)
        assert depth is not None and depth.dtype == np.uint16 and depth.shape == (H, W)
        assert np.array(s["camera"]["K"]).shape == (3, 3)
        assert np.array(s["camera"]["T_world_camera"]).shape == (4, 4)
        assert s["product"]["height_m"] > 0
    else:
        assert len(s["product"]["size_m"]) == 3 and min(s["product"]["size_m"]) > 0
    assert isinstance(s.get("held_out", False), bool)
    if s.get("held_out"):  # a held-out array says when it was added
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", s["added"]), s.get("added")
    if "held_out_until" in s:  # held out once, developed on since: a development array now
        assert s["held_out"] is False
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", s["held_out_until"])


@pytest.mark.parametrize("name", NAMES)
def test_loaded_photo_puts_one_footprint_at_the_product_size(name):
    photo = grid_real.load_photo(name)
    H, W = photo.rgb.shape[:2]
    assert photo.depth_m.shape == (H, W)
    if photo.scale == "depth":  # the real frame: its depth is valid at every true centre
        for u, v in photo.truth:
            assert photo.depth_m[int(v), int(u)] > 0
        return
    assert not photo.depth_m.any(), "an RGB photograph gets an all-zero depth image"
    # back-project one footprint along u onto the top-face plane: it spans the product's width
    T, K_inv = photo.camera.T_world_camera, np.linalg.inv(photo.camera.K)
    u, v = photo.truth[0]
    points = []
    for du in (0.0, photo.footprint_px[0]):
        ray = T[:3, :3] @ K_inv @ [u + du, v, 1.0]
        t = (photo.object_size[2] - T[2, 3]) / ray[2]
        points.append(T[:3, 3] + t * ray)
    assert np.linalg.norm(points[1] - points[0]) == pytest.approx(photo.object_size[0], rel=1e-6)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_seeds_are_true_centres_with_the_first_two_in_one_row_or_column(name, protocol):
    photo = grid_real.load_photo(name)
    cells = grid_real.seed_cells(photo, protocol, np.random.default_rng(7))
    assert len(cells) >= 2 and len(set(cells)) == len(cells)
    (i0, j0), (i1, j1) = cells[:2]
    assert i0 == i1 or j0 == j1, "the first two seeds must share a row or a column"
    assert all(c in photo.present for c in cells), "a seed on an empty site"
    seeds = grid_real.click_seeds(photo, cells)
    assert np.allclose(seeds[:, :2], [photo.sites[c] for c in cells])


def test_scoring_counts_suggestions_within_the_tolerance_only():
    photo = grid_real.load_photo(NAMES[0])
    exact = grid_real.score(photo, photo.truth)
    assert exact.recall == exact.precision == exact.f1 == 1.0
    off = grid_real.score(photo, photo.truth + [1.5 * photo.tolerance_px, 0.0])
    assert off.f1 == 0.0
    doubled = grid_real.score(photo, np.vstack([photo.truth, photo.truth + 0.1]))
    assert doubled.recall == 1.0 and doubled.precision == pytest.approx(0.5)
    assert grid_real.score(photo, np.zeros((0, 2))).f1 == 0.0


def test_scoring_pairs_as_many_suggestions_within_the_tolerance_as_it_can():
    """Suggestion p lies 0.9 tolerances from centre a and 0.1 from b, q 0.9 from b and 1.35 from
    a: both are right (p on a, q on b), though p-b plus q-a is the shorter sum."""
    t = 10.0
    truth = t * np.array([[0.0, 0.9], [0.1, 0.0]])
    photo = SimpleNamespace(truth=truth, ignored_uv=np.zeros((0, 2)), tolerance_px=t)
    got = grid_real.score(photo, t * np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert got.recall == got.precision == 1.0


def test_harness_runs_on_one_photo_and_writes_its_overlay(tmp_path):
    name = "pallet_cases_rgbd" if "pallet_cases_rgbd" in NAMES else NAMES[0]
    rows, notes = grid_real.benchmark([name], ["row"], tmp_path, tolerance=0.4)
    assert len(rows) == 1 and rows[0]["protocol"] == "row"
    assert rows[0]["photo"].tolerance_px == pytest.approx(0.4 * min(rows[0]["photo"].footprint_px))
    table = grid_real.markdown(rows, notes)
    assert f"| {name} | row |" in table and "Mean F1 over 1 rows" in table
    assert "within 0.4 x the smaller footprint side" in table
    assert cv2.imread(str(tmp_path / f"{name}_row.png")) is not None
    for method in grid_real.METHODS:
        assert rows[0][method].error is None or rows[0][method].f1 == 0.0


def test_cli_rejects_an_unknown_photo(capsys):
    with pytest.raises(SystemExit):
        grid_real.main(["--photo", "no_such_photo"])
    assert "unknown photo" in capsys.readouterr().err


def test_flat_depth_puts_every_pixel_at_the_top_faces():
    rgb_only = [n for n in NAMES if "camera" not in spec(n)]
    photo = grid_real.load_photo(rgb_only[0], "flat")
    T = photo.camera.T_world_camera
    assert np.allclose(photo.depth_m, T[2, 3] - photo.object_size[2])
    with pytest.raises(ValueError, match="depth_mode"):
        grid_real.load_photo(rgb_only[0], "noisy")


def test_random_protocol_averages_its_draws():
    name = NAMES[0]
    rows, _ = grid_real.benchmark([name], ["random"], None, trials=2)
    photo = rows[0]["photo"]
    draws = [
        grid_real.click_seeds(
            photo, grid_real.seed_cells(photo, "random", np.random.default_rng(s))
        )
        for s in (7, 8)
    ]
    expected = [grid_real.run(photo, d, "ours").recall for d in draws]
    assert rows[0]["ours"].recall == pytest.approx(np.mean(expected))


def test_a_suggestion_on_an_ignored_site_counts_neither_way():
    with_ignored = [n for n in NAMES if any(t["present"] is None for t in spec(n)["sites"])]
    assert with_ignored, "markers_case marks its overturned markers as ignored sites"
    photo = grid_real.load_photo(with_ignored[0])
    both = grid_real.score(photo, np.vstack([photo.truth, photo.ignored_uv]))
    assert both.recall == both.precision == 1.0 and both.count == len(photo.truth)
    assert len(photo.truth) + len(photo.ignored) <= len(photo.sites)


def test_errors_are_grouped_by_method_and_kind():
    notes = [
        "a / row / ours: DepthError: no depth near 4 seeds",
        "a / corners / ours: DepthError: no depth near 5 seeds",
        "b / row / thesis (2 of 3 draws): SeedError: bad",
    ]
    lines = grid_real.summarise(notes)
    assert lines == [
        "- ours on 2 rows, a (row, corners): DepthError: no depth near N seeds",
        "- thesis on 1 rows, b (row): SeedError: bad",
    ]


def _held_out_copy(name: str) -> str:
    """The name of a held-out copy of photo `name` (a photo added later, not yet scored)."""
    return f"{name}_new"


def test_held_out_photos_are_marked_and_their_mean_is_printed_apart():
    # every array has been scored once and developed on by now (SOURCES.md, "Held out"); one
    # that is held out must say so where it is described
    sources = (DATA / "SOURCES.md").read_text()
    for name in [n for n in NAMES if spec(n).get("held_out")]:
        assert grid_real.load_photo(name).held_out
        assert f"`{name}` (held out" in sources
    dev = next(n for n in NAMES if not spec(n).get("held_out"))
    assert not grid_real.load_photo(dev).held_out
    held = [_held_out_copy(dev)]

    def row(name, ours, thesis):
        score = lambda f: grid_real.Score(f, f, [], 0.0, 1, None, np.zeros((0, 2)))  # noqa: E731
        photo = held_photo if name == held[0] else grid_real.load_photo(name)
        return {
            "photo": photo,
            "protocol": "row",
            "seeds": 2,
            "ours": score(ours),
            "thesis": score(thesis),
        }

    held_photo = dataclasses.replace(grid_real.load_photo(dev), name=held[0], held_out=True)
    rows = [row(dev, 1.0, 0.0), row(held[0], 0.5, 0.0)]
    table = grid_real.markdown(rows, [])
    assert "Mean F1 over 2 rows: ours 0.750" in table
    assert "development photos (1 arrays, 1 rows): ours 1.000" in table
    assert "held-out photos (1 arrays, 1 rows): ours 0.500" in table
    assert f"| {held[0]} (held out) | row |" in table
    assert "held-out" not in grid_real.markdown(rows[:1], [])
    assert "development" in grid_real.markdown(rows[:1], [])
    only_held = grid_real.markdown(rows[1:], [])
    assert "held-out photos (1 arrays, 1 rows)" in only_held and "development" not in only_held


def test_arrays_held_out_once_and_developed_on_count_as_development():
    former = [n for n in NAMES if "held_out_until" in spec(n)]
    assert former, "the well plates were held out until 2026-12-19 and developed on since"
    photo = grid_real.load_photo(former[0])
    assert not photo.held_out and photo.held_out_until == spec(former[0])["held_out_until"]
    sources = (DATA / "SOURCES.md").read_text()
    assert f"`{former[0]}` (held out until" in sources
    other = next(n for n in NAMES if n != former[0])
    held = dataclasses.replace(
        grid_real.load_photo(other), name=_held_out_copy(other), held_out=True
    )
    score = lambda f: grid_real.Score(f, f, [], 0.0, 1, None, np.zeros((0, 2)))  # noqa: E731
    rows = [
        {"photo": p, "protocol": "row", "seeds": 2, "ours": score(f), "thesis": score(0.0)}
        for p, f in ((grid_real.load_photo(former[0]), 0.25), (held, 1.0))
    ]
    table = grid_real.markdown(rows, [])
    until = spec(former[0])["held_out_until"]
    assert (
        f"development photos (1 arrays, 1 rows; 1 of them held out until {until}, developed on "
        "since): ours 0.250" in table
    )
    assert "held-out photos (1 arrays, 1 rows): ours 1.000" in table
    assert "Mean F1 over 2 rows: ours 0.625" in table
    assert f"| {former[0]} | row |" in table
