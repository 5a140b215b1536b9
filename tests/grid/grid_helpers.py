"""Helpers for the grid tests: small scans and matching suggestions to the truth."""

import numpy as np
from benchmarks import grid_real
from scipy.optimize import linear_sum_assignment

from pickgrid.grid.evidence import Evidence
from pickgrid.sim.tray import TraySpec

SMALL = dict(width_px=640, height_px=360)
CANS = (0.066, 0.066, 0.10)


def size_of(spec: TraySpec) -> tuple[float, float, float]:
    return (spec.width, spec.length if spec.shape == "box" else spec.width, spec.height)


def match(scan, result, tol: float = 0.01) -> tuple[int, int, float]:
    """(correct, suggestions, worst matched error in metres) against the scan's truth."""
    truth = np.array([p.centre_world for p in scan.products])
    pos = np.array([s["position"] for s in result.suggestions]).reshape(-1, 3)
    if len(pos) == 0:
        return 0, 0, np.inf
    d = np.linalg.norm(pos[:, None] - truth[None], axis=2)
    r, c = linear_sum_assignment(d)
    good = d[r, c] < tol
    return int(good.sum()), len(pos), float(d[r, c][good].max()) if good.any() else np.inf


def ours_on_photo(name: str, protocol: str, rng_seed: int = 7) -> grid_real.Score:
    """Our method on a real photograph of benchmarks/data/real, clicked as `protocol` says (the
    benchmark's seeds, drawn with `rng_seed`), scored against its truth; it must not raise."""
    photo = grid_real.load_photo(name)
    cells = grid_real.seed_cells(photo, protocol, np.random.default_rng(rng_seed))
    out = grid_real.run(photo, grid_real.click_seeds(photo, cells), "ours")
    assert out.error is None
    return out


def grey_evidence(grey: np.ndarray, footprint_px: float) -> Evidence:
    """Evidence over a grey image (H, W) at full resolution (factor 1) with only its grey image set:
    no depth, no template."""
    h, w = grey.shape
    return Evidence(
        factor=1,
        footprint_px=footprint_px,
        valid=np.zeros((h, w), np.float32),
        depth_match=np.full((h, w), np.nan, np.float32),
        ncc=None,
        image_grey=grey.astype(np.float32),
    )
