"""Where SQLite's write tail comes from: 16 threads of short write transactions, four engine setups.

    .venv/bin/python benchmarks/sqlite_writers.py

Each thread runs 100 transactions shaped like a label change (a read, two inserts, commit). "busy
handler" is the engine pickgrid had (WAL, a 15 s busy timeout: a writer that finds the lock taken
sleeps in SQLite's busy handler and retries); "writer lock" is `store.db.make_engine` (writers queue
on a lock in the process), each with `synchronous` FULL (SQLite's default) and NORMAL.
"""

from __future__ import annotations

import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Engine, create_engine, event, text

ROOT = Path(__file__).resolve().parents[1]
THREADS = 16
TRANSACTIONS = 100  # per thread


def busy_handler_engine(url: str, synchronous: str) -> Engine:
    engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 15})

    @event.listens_for(engine, "connect")
    def _pragmas(conn: Any, _record: Any) -> None:
        for pragma in ("journal_mode=WAL", "busy_timeout=15000", f"synchronous={synchronous}"):
            conn.execute(f"PRAGMA {pragma}")

    return engine


def writer_lock_engine(url: str, synchronous: str) -> Engine:
    from pickgrid.store.db import make_engine

    engine = make_engine(url)

    @event.listens_for(engine, "connect")
    def _sync(conn: Any, _record: Any) -> None:  # runs after make_engine's own pragmas
        conn.execute(f"PRAGMA synchronous={synchronous}")

    return engine


def measure(engine: Engine) -> tuple[float, list[float]]:
    with engine.begin() as conn:
        conn.execute(text("CREATE TABLE t (x INTEGER, pad TEXT)"))
    latencies: list[float] = []

    def work() -> None:
        for i in range(TRANSACTIONS):
            started = time.perf_counter()
            with engine.begin() as conn:
                conn.execute(text("SELECT count(*) FROM t WHERE x = :x"), {"x": i})
                conn.execute(text("INSERT INTO t VALUES (:x, :p)"), {"x": i, "p": "u" * 200})
                conn.execute(text("INSERT INTO t VALUES (:x, :p)"), {"x": -i, "p": "v" * 200})
            latencies.append(time.perf_counter() - started)

    threads = [threading.Thread(target=work) for _ in range(THREADS)]
    started = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return time.perf_counter() - started, latencies


def main() -> int:
    sys.path.insert(0, str(ROOT / "backend"))
    print("| engine | synchronous | transactions/s | p50 ms | p99 ms | max ms |")
    print("|---|---|---|---|---|---|")
    for name, factory in (
        ("busy handler", busy_handler_engine),
        ("writer lock", writer_lock_engine),
    ):
        for synchronous in ("FULL", "NORMAL"):
            with tempfile.TemporaryDirectory() as tmp:
                engine = factory(f"sqlite:///{tmp}/t.db", synchronous)
                wall, lat = measure(engine)
                engine.dispose()
            ms = 1000 * np.array(lat)
            print(
                f"| {name} | {synchronous} | {len(lat) / wall:.0f} | {np.percentile(ms, 50):.1f} | "
                f"{np.percentile(ms, 99):.1f} | {ms.max():.0f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
