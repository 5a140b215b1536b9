"""Rendered tray scans shared by the grid tests (640x360 keeps them quick)."""

import pytest

from pickgrid.sim.tray import TraySpec, render_tray_scan
from tests.grid.grid_helpers import SMALL


@pytest.fixture(scope="session")
def cans():
    return render_tray_scan(TraySpec(**SMALL))


@pytest.fixture(scope="session")
def render():
    cache = {}

    def _render(**kw):
        key = tuple(sorted(kw.items()))
        if key not in cache:
            cache[key] = render_tray_scan(TraySpec(**{**SMALL, **kw}))
        return cache[key]

    return _render
