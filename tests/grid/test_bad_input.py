"""Bad input raises a GridError subclass whose message says what is wrong, for both methods."""

import warnings

import numpy as np
import pytest

from pickgrid.grid import (
    DepthError,
    Grid,
    GridError,
    GridRangeError,
    GridSpecError,
    ImageError,
    ObjectSizeError,
    SeedError,
    apply_template,
    render_grid,
    suggest_grid,
)
from pickgrid.sim.tray import click_seeds
from tests.grid.grid_helpers import CANS

METHODS = ("ours", "thesis")


@pytest.fixture(scope="module")
def seeds(cans):
    return click_seeds(cans, "neighbours_far", None, np.random.default_rng(0))


@pytest.mark.parametrize("method", METHODS)
def test_fewer_than_two_seeds(cans, seeds, method):
    with pytest.raises(SeedError, match="at least 2"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds[:1], CANS, method=method)
    with pytest.raises(SeedError, match="at least 2"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, np.zeros((0, 3)), CANS, method=method)


@pytest.mark.parametrize("method", METHODS)
def test_seed_off_the_image(cans, seeds, method):
    bad = seeds.copy()
    bad[2, 0] = 700.0
    with pytest.raises(SeedError, match=r"seed 2 at \(u=700.0.*off the 640x360 image"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, bad, CANS, method=method)


@pytest.mark.parametrize("method", METHODS)
def test_duplicate_seeds(cans, seeds, method):
    dup = np.vstack([seeds, seeds[1] + [0.5, 0.5, 0.0]])
    with pytest.raises(SeedError, match=r"seeds 1 and 4 .*\(duplicates\)"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, dup, CANS, method=method)


def test_two_clicks_on_one_product_are_duplicates_too(cans, seeds):
    near = np.vstack([seeds, seeds[3] + [6.0, 0.0, 0.0]])  # same can, 6 px apart
    with pytest.raises(SeedError, match=r"seeds 3 and 4 .*one product"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, near, CANS)


def test_no_depth_around_the_seeds_is_refused_by_the_thesis_method(cans, seeds):
    depth = cans.depth_m.copy()
    for u, v in np.round(seeds[:, :2]).astype(int):
        depth[max(v - 40, 0) : v + 40, max(u - 40, 0) : u + 40] = np.nan
    with pytest.raises(DepthError, match="no valid depth"):
        suggest_grid(cans.rgb, depth, cans.camera, seeds, CANS, method="thesis")
    with pytest.raises(DepthError, match="no valid depth"):
        suggest_grid(
            cans.rgb, np.zeros_like(cans.depth_m), cans.camera, seeds, CANS, method="thesis"
        )


def test_no_depth_without_a_product_size_says_the_size_is_needed(cans, seeds):
    """Ours treats a scan without depth at the seeds as RGB-only: the height places the pick face."""
    with pytest.raises(ObjectSizeError, match="no depth at the seeds"):
        suggest_grid(cans.rgb, np.zeros_like(cans.depth_m), cans.camera, seeds, None)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "size, message",
    [
        ((0.066, -0.1, 0.1), "length=-0.1"),
        ((0.0, 0.066, 0.1), "width=0.0"),
        ((0.066, 0.066, np.nan), "height=nan"),
        ((0.066, 0.066), "three numbers"),
    ],
)
def test_non_positive_product_sizes(cans, seeds, method, size, message):
    with pytest.raises(ObjectSizeError, match=message):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, size, method=method)


def test_object_dict_missing_a_field(cans, seeds):
    with pytest.raises(ObjectSizeError, match="missing 'height'"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, {"width": 0.066, "length": 0.066})


def test_images_of_the_wrong_shape_or_type(cans, seeds):
    with pytest.raises(ImageError, match=r"\(H, W, 3\) uint8"):
        suggest_grid(cans.rgb.astype(float), cans.depth_m, cans.camera, seeds, CANS)
    with pytest.raises(DepthError, match=r"expected shape \(360, 640\)"):
        suggest_grid(cans.rgb, cans.depth_m[:100], cans.camera, seeds, CANS)


def test_unknown_method_and_bad_grid_dicts(cans, seeds):
    with pytest.raises(GridError, match="method"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, CANS, method="magic")
    with pytest.raises(GridSpecError, match=r"missing fields \['plane'\]"):
        Grid.from_dict(
            {
                "origin": [0, 0, 0],
                "axes": [[1, 0, 0], [0, 1, 0]],
                "steps": [0.1, 0.1],
                "counts": [2, 2],
            }
        )
    good = {
        "origin": [0, 0, 0],
        "axes": [[1, 0, 0], [0, 1, 0]],
        "steps": [0.1, -0.1],
        "counts": [2, 2],
        "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]},
    }
    with pytest.raises(GridSpecError, match="steps must be positive"):
        Grid.from_dict(good)


def test_every_grid_error_is_a_value_error():
    for cls in (SeedError, DepthError, ImageError, ObjectSizeError, GridSpecError, GridRangeError):
        assert issubclass(cls, GridError) and issubclass(cls, ValueError)


def test_contract_seed_objects_are_accepted_and_checked(cans, seeds):
    as_json = [{"u": u, "v": v, "yaw": yaw} for u, v, yaw in seeds]
    res = suggest_grid(
        cans.rgb,
        cans.depth_m,
        cans.camera,
        as_json,
        {"width": 0.066, "length": 0.066, "height": 0.1},
    )
    assert len(res.suggestions) == 12
    with pytest.raises(SeedError, match=r"seed 1 is missing \['v'\]"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, [{"u": 1, "v": 2}, {"u": 3}], CANS)
    with pytest.raises(SeedError, match="expected numbers"):
        suggest_grid(cans.rgb, cans.depth_m, cans.camera, [["a", 1, 0], [2, 3, 0]], CANS)


def test_evidence_for_a_product_larger_than_the_scan_is_no_crash(cans):
    """A saved grid may come from another tray: a product wider than this whole scan still gets an
    evidence map (the fuzzer found OpenCV asserting on an empty one, a 500 from grid/apply)."""
    from pickgrid.geometry.plane import Plane
    from pickgrid.grid.evidence import build_evidence

    plane = Plane(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    width_px = float(cans.rgb.shape[1])
    evidence = build_evidence(cans.rgb, cans.depth_m, cans.camera, plane, 20 * width_px, None, 0.01)
    assert evidence is not None


@pytest.fixture(scope="module")
def cans_grid(cans, seeds):
    return suggest_grid(cans.rgb, cans.depth_m, cans.camera, seeds, CANS).grid.to_dict()


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("steps", [1e30, 1e30], "steps must be"),
        ("steps", [1e6, 0.07], "steps must be"),
        ("origin", [1e308, 0.0, 0.0], "within 100 m"),
        ("stagger", 1e15, "stagger must be"),
        ("yaw", 1e300, "yaw must be"),
        ("object_size", [1e6, 1e6, 1e6], "object_size must be"),
        ("object_size", [0.0, 0.05, 0.05], "object_size must be"),
        ("axes", [[1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]], "parallel"),
    ],
)
def test_extreme_grid_values_are_a_range_error_not_a_crash(cans, cans_grid, field, value, message):
    """The API fuzzer's extreme grids (a 500 from a NaN-to-int cast in the evidence before) are
    refused with a GridRangeError (422) that names the field; warnings are errors here."""
    bad = {**cans_grid, field: value}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(GridRangeError, match=message):
            render_grid(bad, cans.rgb, cans.depth_m, cans.camera, snap=True)


def test_huge_axes_and_normals_are_scaled_not_overflowed(cans, cans_grid):
    """Directions are only directions: 1e308-long axes and normal render like unit ones."""
    big = {
        **cans_grid,
        "axes": (np.array(cans_grid["axes"]) * 1e308).tolist(),
        "plane": {"point": cans_grid["plane"]["point"], "normal": [0.0, 0.0, 1e308]},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = render_grid(big, cans.rgb, cans.depth_m, cans.camera, snap=False)
    assert len(out) == 12


def test_cells_behind_the_camera_are_off_the_image_not_a_crash(cans, cans_grid):
    """A saved grid whose far cells project behind the camera (NaN pixels) loads without a cast
    warning; those cells are simply not suggested."""
    grid = {**cans_grid, "axes": [[-1.0, 5e-5, 100.0], [-1.0, 100.0, 5e-5]], "steps": [1.0, 10.0]}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = apply_template(grid, cans.rgb, cans.depth_m, cans.camera)
    assert all(np.isfinite([s["u"], s["v"]]).all() for s in result.suggestions)
