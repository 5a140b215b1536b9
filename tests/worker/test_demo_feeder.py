"""The demo cell keeps the labelling queue fed: a new (varied) tray while few scans wait untaken,
and each job picked from the tray its scan shows."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import pytest

from fakes.job_server import FakeJobServer
from pickgrid.sim.cell import MAX_EMPTY_CELLS, VARIED_YAW, CellSpec, SimCell, varied_tray
from pickgrid.worker.client import JobClient
from pickgrid.worker.demo import Demo

from .conftest import SMALL_TRAY, make_worker, true_picks

FEW_VIEWS = 2  # object-scan views: enough for the fake server, quick to render


@pytest.fixture
def demo_cell() -> SimCell:
    return SimCell(replace(CellSpec(), tray=SMALL_TRAY, model_views=FEW_VIEWS))


def make_demo(cell: SimCell, server: FakeJobServer, queue_low: int = 2) -> Demo:
    client = JobClient("http://server", server.token, transport=server.transport)
    demo = Demo(client, cell, queue_low=queue_low)
    demo.start()
    return demo


def test_feed_adds_a_tray_only_while_fewer_than_queue_low_scans_wait_untaken(demo_cell):
    server = FakeJobServer()
    demo = make_demo(demo_cell, server, queue_low=2)
    assert len(server.scans) == 1
    assert demo.feed() is not None and len(server.scans) == 2
    assert demo.feed() is None and len(server.scans) == 2  # two wait: enough
    server.scans[0]["status"] = "submitted"
    assert demo.feed() is not None and len(server.scans) == 3
    server.scans[1]["leased_to"] = "ana"  # a labeller is on it: not takeable by others
    server.scans[1]["lease_expires_at"] = "2999-01-01T00:00:00+00:00"
    assert demo.feed() is not None and len(server.scans) == 4
    server.scans[1]["lease_expires_at"] = "2000-01-01T00:00:00"  # ran out: takeable again
    assert demo.feed() is None
    assert [s["meta"]["cell"] for s in server.scans] == ["sim-cans"] * 4


def test_each_fed_scan_shows_a_tray_of_its_own(demo_cell):
    server = FakeJobServer()
    demo = make_demo(demo_cell, server, queue_low=3)
    demo.feed()
    demo.feed()
    trays = [demo.trays[str(s["id"])] for s in server.scans]
    assert trays == [1, 2, 3]
    assert demo_cell.tray_number == 1  # the tray in the cell did not move


def test_the_feeder_thread_feeds_each_interval_until_stopped(demo_cell):
    server = FakeJobServer()
    demo = make_demo(demo_cell, server, queue_low=3)
    stop = threading.Event()
    demo.start_feeding(0.01, stop)
    deadline = time.monotonic() + 30.0
    while len(server.scans) < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(server.scans) == 3
    stop.set()
    demo.stop_feeding()
    assert demo._feeder is not None and not demo._feeder.is_alive()
    with pytest.raises(ValueError, match="seconds > 0"):
        demo.start_feeding(0.0, stop)


def test_a_job_is_picked_from_the_tray_its_scan_shows(demo_cell):
    server = FakeJobServer()
    demo = make_demo(demo_cell, server, queue_low=3)
    second = demo.feed()
    demo_cell.load_tray(demo.trays[str(second)])
    picks = true_picks(demo_cell)
    demo_cell.load_tray(1)  # the first tray is in the cell when the job comes
    job_id = server.add_job(picks)
    server.jobs[job_id]["scan_id"] = second
    worker = make_worker(demo_cell, server)
    worker.on_job_start = demo.before_job
    worker.run()
    assert [r["success"] for r in server.results[job_id]] == [True] * len(picks)
    assert demo_cell.tray_number == demo.trays[str(second)] and demo_cell.products == []
    demo_cell.load_tray(1)
    assert len(demo_cell.products) == 4  # the first tray is untouched, waiting for its own job


@pytest.mark.parametrize("seed", range(8))
def test_varied_trays_leave_a_few_cells_empty_and_turn_a_little(seed):
    base = CellSpec().tray
    tray = varied_tray(base, seed)
    assert len(tray.missing) <= MAX_EMPTY_CELLS
    assert all(0 <= i < base.rows and 0 <= j < base.cols for i, j in tray.missing)
    assert abs(tray.yaw - base.yaw) <= VARIED_YAW
    assert varied_tray(base, seed) == tray  # the seed decides


def test_varied_trays_are_not_all_alike():
    base = CellSpec().tray
    layouts = {(varied_tray(base, s).missing, round(varied_tray(base, s).yaw, 3)) for s in range(8)}
    assert len(layouts) == 8


def test_loading_a_tray_that_was_never_made_is_refused(demo_cell):
    from pickgrid.sim.cell import CellError

    with pytest.raises(CellError, match="no such tray"):
        demo_cell.load_tray(7)
    with pytest.raises(CellError, match="no such tray"):
        demo_cell.scan(7)
