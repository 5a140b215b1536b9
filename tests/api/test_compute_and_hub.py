"""The grid worker pool gives the in-thread answer and survives a dead worker; the hub's batched
fan-out delivers every event from every thread, in order, to every client."""

from __future__ import annotations

import asyncio
import os
import signal
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from pickgrid.api.broadcast import Hub
from pickgrid.api.compute import ComputePool, ScanRef
from pickgrid.api.scan_data import ScanImages
from pickgrid.sim.tray import TraySpec, render_tray_scan
from pickgrid.store.blobs import BlobStore
from tests.own_loop import run_on_own_loop


@pytest.fixture(scope="module")
def stored_scan(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ScanRef, np.ndarray]:
    """A rendered 3 x 4 tray written to a blob directory: (blob dir, its ScanRef, 3 seeds)."""
    blob_dir = tmp_path_factory.mktemp("blobs")
    blobs = BlobStore(blob_dir)
    scan = render_tray_scan(TraySpec(rows=3, cols=4, packing="rect", seed=3, yaw=0.1))
    ok_rgb, rgb = cv2.imencode(".png", cv2.cvtColor(scan.rgb, cv2.COLOR_RGB2BGR))
    ok_depth, depth = cv2.imencode(".png", scan.depth_raw)
    assert ok_rgb and ok_depth
    rgb_sha, _ = blobs.write(rgb.tobytes())
    depth_sha, _ = blobs.write(depth.tobytes())
    pixels = np.array([p.pixel for p in scan.products], dtype=float)
    yaws = np.array([p.yaw for p in scan.products], dtype=float)
    row = [i for i in range(1, len(pixels)) if abs(pixels[i, 1] - pixels[0, 1]) < 20]
    other = next(i for i in range(1, len(pixels)) if i not in row)
    picked = [0, row[0], other]
    seeds = np.column_stack([pixels[picked], yaws[picked]])
    return blob_dir, ScanRef(rgb_sha, depth_sha, scan.camera.to_dict()), seeds


def test_a_worker_process_suggests_what_the_request_thread_would(
    stored_scan: tuple[Path, ScanRef, np.ndarray],
) -> None:
    blob_dir, ref, seeds = stored_scan
    images = ScanImages(BlobStore(blob_dir))
    inline = ComputePool(blob_dir, images, workers=0).suggest(ref, seeds, time_budget=None)
    pool = ComputePool(blob_dir, images, workers=1)
    try:
        pooled = pool.suggest(ref, seeds, time_budget=None)
        assert len(pooled.suggestions) == len(inline.suggestions) >= 12
        assert pooled.suggestions == inline.suggestions
        assert pooled.grid.to_dict() == inline.grid.to_dict()
        awaited = run_on_own_loop(lambda: pool.suggest_async(ref, seeds, time_budget=None))
        assert awaited.suggestions == inline.suggestions
    finally:
        pool.shutdown()


def test_a_dead_worker_is_replaced_and_the_suggestion_still_answered(
    stored_scan: tuple[Path, ScanRef, np.ndarray],
) -> None:
    blob_dir, ref, seeds = stored_scan
    pool = ComputePool(blob_dir, ScanImages(BlobStore(blob_dir)), workers=1)
    try:
        first = pool.suggest(ref, seeds, time_budget=None)
        executor = pool._executor
        assert executor is not None
        for pid in list(executor._processes):  # type: ignore[attr-defined]
            os.kill(pid, signal.SIGKILL)
        again = pool.suggest(ref, seeds, time_budget=None)
        assert again.suggestions == first.suggestions
        assert pool._executor is not executor
    finally:
        pool.shutdown()


def _worker_decodes() -> tuple[int, int]:
    """(in a worker) (colour images, depth maps) it has decoded."""
    from pickgrid.api import compute

    assert compute._worker_images is not None
    return compute._worker_images.decodes()


def test_a_prefetch_decodes_the_scan_in_a_worker_before_any_suggestion(
    stored_scan: tuple[Path, ScanRef, np.ndarray],
) -> None:
    blob_dir, ref, seeds = stored_scan
    images = ScanImages(BlobStore(blob_dir))
    assert not ComputePool(blob_dir, images, workers=0).prefetch(ref)  # nothing to warm
    pool = ComputePool(blob_dir, images, workers=1)
    try:
        assert pool.prefetch(ref)
        assert not pool.prefetch(ref)  # the worker (still starting) has one to do already
        pool.shutdown()  # waits for the prefetch; the next call starts another pool
        assert pool.prefetch(ref)
        executor = pool._pool()
        assert executor.submit(_worker_decodes).result() == (1, 1)  # FIFO: after the prefetch
        pooled = pool.suggest(ref, seeds, time_budget=None)
        assert executor.submit(_worker_decodes).result() == (1, 1)  # the suggestion decoded none
        assert pooled.suggestions == pool.suggest(ref, seeds, time_budget=None).suggestions
        assert images.decodes() == (0, 0)  # the API process decoded nothing
    finally:
        pool.shutdown()


def test_events_from_many_threads_reach_every_client_in_order() -> None:
    async def scenario() -> list[list[str]]:
        hub = Hub()
        hub.bind(asyncio.get_running_loop())
        queues = [hub.subscribe() for _ in range(3)]

        def publisher(name: str) -> None:
            for i in range(60):
                hub.publish("test", source=name, i=i)

        threads = [threading.Thread(target=publisher, args=(f"t{k}",)) for k in range(4)]
        for thread in threads:
            thread.start()
        while any(thread.is_alive() for thread in threads):
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.05)
        return [[queue.get_nowait() for _ in range(queue.qsize())] for queue in queues]

    received = run_on_own_loop(scenario)
    assert received[0] == received[1] == received[2]  # one order for every client
    assert len(received[0]) == 240  # within CLIENT_QUEUE_SIZE: none dropped
    for name in ("t0", "t1", "t2", "t3"):
        mine = [text for text in received[0] if f'"source":"{name}"' in text]
        assert mine == [f'{{"type":"test","source":"{name}","i":{i}}}' for i in range(60)]


def test_events_without_clients_are_dropped_quietly() -> None:
    async def scenario() -> int:
        hub = Hub()
        hub.bind(asyncio.get_running_loop())
        hub.publish("test", i=1)  # nobody listens: nothing is scheduled or kept
        queue = hub.subscribe()
        hub.publish("test", i=2)
        await asyncio.sleep(0.01)
        return queue.qsize()

    assert run_on_own_loop(scenario) == 1


def test_postgresql_relay_sends_events_from_the_loop_and_from_threads_in_order() -> None:
    """The relay's sender runs on the event loop: events published on the loop itself and from
    worker threads all come back through NOTIFY/LISTEN, each publisher's in its own order, one
    order for every client; a large event (past one NOTIFY) too; close() stops it."""
    from sqlalchemy import create_engine

    from pickgrid.api.broadcast import NOTIFY_LIMIT, PostgresRelay
    from pickgrid.store.migrate import upgrade
    from tests.conftest import postgres_database

    with postgres_database() as url:
        engine = create_engine(url)
        upgrade(engine)  # broadcast_events holds the large event
        engine.dispose()

        async def scenario() -> list[list[str]]:
            hub = Hub(PostgresRelay(url))
            await asyncio.to_thread(hub.bind, asyncio.get_running_loop())
            queues = [hub.subscribe() for _ in range(2)]

            def publisher() -> None:
                for i in range(40):
                    hub.publish("test", source="thread", i=i)

            in_thread = asyncio.create_task(asyncio.to_thread(publisher))  # as a sync route
            for i in range(40):
                hub.publish("test", source="loop", i=i)
                await asyncio.sleep(0)
            await in_thread  # its events were queued before the loop learnt that it ended
            hub.publish("test", source="big", blob="x" * NOTIFY_LIMIT)
            for _ in range(500):
                if all(queue.qsize() >= 81 for queue in queues):
                    break
                await asyncio.sleep(0.01)
            await asyncio.to_thread(hub.close)
            return [[queue.get_nowait() for _ in range(queue.qsize())] for queue in queues]

        received = run_on_own_loop(scenario)
    assert received[0] == received[1]
    assert len(received[0]) == 81
    for name in ("thread", "loop"):
        mine = [text for text in received[0] if f'"source":"{name}"' in text]
        assert mine == [f'{{"type":"test","source":"{name}","i":{i}}}' for i in range(40)]
    assert received[0][-1] == f'{{"type":"test","source":"big","blob":"{"x" * NOTIFY_LIMIT}"}}'


def test_pack_joins_events_in_order_within_the_notify_limit() -> None:
    from pickgrid.api.broadcast import distinct_runs, pack, unpack

    texts = [f'{{"type":"test","i":{i},"pad":"{"y" * (i % 7) * 50}"}}' for i in range(200)]
    payloads = pack(texts, limit=1000)
    assert len(payloads) < len(texts)
    assert all(len(p.encode()) <= 1000 for p in payloads)
    assert [text for p in payloads for text in unpack(p)] == texts
    assert pack([], limit=1000) == [] and distinct_runs([]) == []
    assert distinct_runs(["a", "b", "a", "a", "c"]) == [["a", "b"], ["a"], ["a", "c"]]


def test_postgresql_relay_batches_one_loop_turns_events_and_loses_none() -> None:
    """Events published in one turn of the loop go out as few notifications (one statement), yet
    every client gets every one in the order published: small and large ones mixed, equal events
    and equal batches too (PostgreSQL would deliver equal notifications of one transaction once)."""
    import psycopg
    from sqlalchemy import create_engine
    from sqlalchemy.engine import make_url

    from pickgrid.api.broadcast import CHANNEL, NOTIFY_LIMIT, PostgresRelay
    from pickgrid.store.migrate import upgrade
    from tests.conftest import postgres_database

    with postgres_database() as url:
        engine = create_engine(url)
        upgrade(engine)
        engine.dispose()
        conninfo = make_url(url).set(drivername="postgresql").render_as_string(False)
        # 20 events of 390 bytes fill one notification (21 do not): twice = two equal payloads
        block = [f'{{"type":"test","i":{i:02d},"pad":"{"z" * 359}"}}' for i in range(20)]
        assert {len(text) for text in block} == {390}
        published = (
            block * 2
            + [f'{{"type":"test","i":{i},"pad":"{"z" * 300}"}}' for i in range(60)]
            + ['{"type":"test","same":1}'] * 3
            + [f'{{"type":"test","big":"{"x" * NOTIFY_LIMIT}"}}']
        ) * 2

        async def scenario() -> tuple[list[str], int]:
            notes = await psycopg.AsyncConnection.connect(conninfo, autocommit=True)
            await notes.execute(f"LISTEN {CHANNEL}")
            hub = Hub(PostgresRelay(url))
            await asyncio.to_thread(hub.bind, asyncio.get_running_loop())
            queue = hub.subscribe()
            for text in published:  # all in one turn: no await in between
                hub._relay.send(text)  # type: ignore[union-attr]  # as publish, text as given
            for _ in range(500):
                if queue.qsize() >= len(published):
                    break
                await asyncio.sleep(0.01)
            await asyncio.to_thread(hub.close)
            count = 0
            async for _note in notes.notifies(timeout=0.5):
                count += 1
            await notes.close()
            return [queue.get_nowait() for _ in range(queue.qsize())], count

        received, notifications = run_on_own_loop(scenario)
    assert received == published
    assert notifications < len(published) / 10
