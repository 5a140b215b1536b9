"""A tray seen obliquely, on a scan without depth (issue 9, peach_tray_3).

Without depth the pick face's pose is assumed (the camera looking straight down). A tray
photographed close and at an angle grows its pitch 1.6x from the far rows to the near ones, and
no lattice on the assumed plane fits its products; the plane through the same rays on which the
located products do fit one is measured (`plane_tilt`), and the method runs again on it.
"""

import numpy as np
import pytest

from pickgrid.geometry import CameraModel
from pickgrid.grid.ours import plane_tilt
from tests.grid.grid_helpers import ours_on_photo

HEIGHT = 0.065  # top faces above the table, metres
DISTANCE = 0.6  # camera above the top faces


def _camera() -> CameraModel:
    """A 640 x 480 pinhole camera looking straight down at the world origin (as the benchmark's)."""
    K = np.array([[550.0, 0.0, 319.5], [0.0, 550.0, 239.5], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.0, 0.0, HEIGHT + DISTANCE]
    return CameraModel(K=K, depth_scale=0.001, T_world_camera=T)


def _hex_tray(camera: CameraModel, tilt_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pixels (K, 2), cells (K, 2), world normal (3,)) of a 6 x 5 hexagonal tray, pitch 8 cm,
    whose plane is turned by `tilt_deg` about the world x axis through the point below the camera."""
    t = np.radians(tilt_deg)
    e1 = np.array([np.cos(0.3), np.sin(0.3) * np.cos(t), np.sin(0.3) * np.sin(t)])
    e2_flat = np.array([-np.sin(0.3), np.cos(0.3), 0.0])
    e2 = np.array([e2_flat[0], e2_flat[1] * np.cos(t), e2_flat[1] * np.sin(t)])
    cells = np.array([(i, j) for i in range(6) for j in range(5)])
    along = 0.08 * (cells[:, 0] + 0.5 * np.mod(cells[:, 1], 2) - 2.5)
    across = 0.08 * 0.866 * (cells[:, 1] - 2.0)
    pts = np.array([0.0, 0.0, HEIGHT]) + along[:, None] * e1 + across[:, None] * e2
    normal = np.cross(e1, e2)
    return camera.project_world(pts), cells, normal / np.linalg.norm(normal)


@pytest.mark.parametrize("tilt_deg", [20.0, 35.0])
def test_the_tilt_of_a_tray_seen_obliquely_is_measured_from_its_sites(tilt_deg):
    camera = _camera()
    uv, cells, normal = _hex_tray(camera, tilt_deg)
    found = plane_tilt(camera, uv, cells, 0.5)
    assert found is not None
    assert np.degrees(np.arccos(min(1.0, abs(float(found @ normal))))) < 1.0


def test_a_tray_seen_from_above_keeps_the_posed_plane():
    camera = _camera()
    uv, cells, _ = _hex_tray(camera, 5.0)  # below TILT_MIN_DEG: the lattice's warp follows it
    assert plane_tilt(camera, uv, cells, 0.5) is None
    assert plane_tilt(camera, uv[:6], cells[:6], 0.5) is None  # two lines of cells: too few


def test_peaches_seen_close_and_obliquely_are_found_in_the_near_rows():
    out = ours_on_photo("peach_tray_3", "random", rng_seed=7)
    assert out.recall >= 0.7  # 0.50 on the camera-facing plane
    assert out.precision >= 0.85


def test_a_corner_and_its_neighbours_clicked_on_peaches_seen_obliquely():
    out = ours_on_photo("peach_tray_3", "neighbours")
    assert out.recall >= 0.35  # 0.29 (8 of 28) on the camera-facing plane
    assert out.precision >= 0.5
