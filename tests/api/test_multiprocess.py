"""Several `pickgrid serve` processes on one PostgreSQL database and one data directory.

Real subprocesses: a change made through one process reaches the WebSocket clients of the other (large
events too), and grid suggestions do not depend on which process answers.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np
import pytest
import websockets
from sqlalchemy import create_engine, text

from pickgrid.sim.tray import TraySpec, click_seeds, render_tray_scan
from tests.api.test_ws import run_async
from tests.conftest import ADMIN_TOKEN, postgres_database
from tests.served import PICKGRID, serve_process


def _env(data_dir: Path, url: str) -> dict[str, str]:
    return {
        **os.environ,
        "PICKGRID_DATA_DIR": str(data_dir),
        "PICKGRID_DATABASE_URL": url,
        "PICKGRID_ADMIN_TOKEN": ADMIN_TOKEN,
    }


@contextlib.contextmanager
def serve(env: dict[str, str], *extra: str) -> Iterator[tuple[str, subprocess.Popen[bytes]]]:
    with serve_process(env, *extra) as served:
        yield served.url, served.proc


@pytest.fixture(scope="module")
def shared_database() -> Iterator[str]:
    """The fresh PostgreSQL database of `two_processes` (its SQLAlchemy URL)."""
    with postgres_database() as url:
        yield url


@pytest.fixture(scope="module")
def two_processes(
    tmp_path_factory: pytest.TempPathFactory, shared_database: str
) -> Iterator[tuple[str, str]]:
    """Two serve processes (migrated once beforehand) sharing a fresh database and data directory."""
    env = _env(tmp_path_factory.mktemp("shared") / "data", shared_database)
    subprocess.run([str(PICKGRID), "migrate"], env=env, check=True)
    with serve(env) as (first, _), serve(env) as (second, _):
        yield first, second


def _client(url: str) -> httpx.Client:
    return httpx.Client(
        base_url=url, headers={"Authorization": f"Bearer {ADMIN_TOKEN}"}, timeout=60
    )


def _upload(http: httpx.Client, tray: Any) -> int:
    ok_rgb, rgb = cv2.imencode(".png", cv2.cvtColor(tray.rgb, cv2.COLOR_RGB2BGR))
    ok_depth, depth = cv2.imencode(".png", tray.depth_raw)
    assert ok_rgb and ok_depth
    meta = {"camera": tray.camera.to_dict(), "kind": "pick"}
    response = http.post(
        "/api/scans",
        files={"rgb": ("rgb.png", rgb.tobytes()), "depth": ("depth.png", depth.tobytes())},
        data={"meta": json.dumps(meta)},
    )
    response.raise_for_status()
    return int(response.json()["id"])


async def _events(ws_url: str, wanted: int, action: Any) -> list[dict[str, Any]]:
    """The labels.changed events a client of `ws_url` receives while `action` runs."""
    seen: list[dict[str, Any]] = []
    async with websockets.connect(ws_url, max_size=2**24) as ws:
        assert json.loads(await asyncio.wait_for(ws.recv(), 10))["type"] == "hello"
        await asyncio.to_thread(action)
        while len(seen) < wanted:
            event = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if event["type"] == "labels.changed":
                seen.append(event)
    return seen


def test_a_label_made_through_one_process_reaches_a_browser_on_the_other(
    two_processes: tuple[str, str],
) -> None:
    first, second = two_processes
    tray = render_tray_scan(TraySpec(rows=2, cols=2, width_px=320, height_px=240))
    made: list[int] = []

    def act() -> None:
        with _client(first) as http:
            scan_id = _upload(http, tray)
            label = http.post(
                f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 100, "v": 80}
            )
            label.raise_for_status()
            made.append(label.json()["id"])
            many = [{"kind": "pick", "u": 10 + i % 300, "v": 10 + i // 300} for i in range(2000)]
            bulk = http.post(f"/api/scans/{scan_id}/labels/bulk", json={"labels": many})
            bulk.raise_for_status()  # its event is larger than one NOTIFY may carry
            made.extend(label["id"] for label in bulk.json())

    events = run_async(
        _events(second.replace("http", "ws") + f"/api/ws?token={ADMIN_TOKEN}", 2, act)
    )
    assert events[0]["label_ids"] == made[:1]
    assert events[0]["action"] == "created"
    assert events[1]["label_ids"] == made[1:]


def test_grid_suggestions_are_the_same_whichever_process_answers(
    two_processes: tuple[str, str],
) -> None:
    first, second = two_processes
    tray = render_tray_scan(TraySpec(rows=3, cols=4, width_px=640, height_px=360, yaw=0.2))
    seeds = [
        {"u": float(u), "v": float(v), "yaw": float(yaw)}
        for u, v, yaw in click_seeds(tray, "row", 5, np.random.default_rng(3))
    ]
    with _client(first) as a, _client(second) as b:
        one_process, two = _upload(a, tray), _upload(a, tray)
        answers = []
        for scan_id, (start, then) in ((one_process, (a, a)), (two, (a, b))):
            start.post(
                f"/api/scans/{scan_id}/grid/suggest", json={"seeds": seeds[:3]}
            ).raise_for_status()
            refined = then.post(f"/api/scans/{scan_id}/grid/suggest", json={"seeds": seeds})
            refined.raise_for_status()
            answers.append(refined.json())
    assert answers[0]["grid"] == answers[1]["grid"]
    assert answers[0]["suggestions"] == answers[1]["suggestions"]
    assert len(answers[0]["suggestions"]) == 12


def test_serve_workers_starts_several_processes(tmp_path: Path) -> None:
    with postgres_database() as url:
        env = _env(tmp_path / "data", url)
        with serve(env, "--workers", "2") as (base, proc):
            assert len(_children(proc.pid)) >= 2
            with _client(base) as http:
                for _ in range(10):
                    assert http.get("/api/me").status_code == 200


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError):
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(stat.parent.name))
    return found


def test_serve_workers_refuses_sqlite(tmp_path: Path) -> None:
    env = _env(tmp_path / "data", f"sqlite:///{tmp_path / 'one.db'}")
    done = subprocess.run(
        [str(PICKGRID), "serve", "--workers", "2"], env=env, capture_output=True, text=True
    )
    assert done.returncode == 2
    assert "PostgreSQL" in done.stderr


def test_a_token_revoked_in_the_database_stops_clicking_through_every_process_at_once(
    two_processes: tuple[str, str], shared_database: str
) -> None:
    """Each process keeps the users of recent tokens (the gate's cache); the click's statement
    checks the token again, so a revocation stops the next click in both at once, with a 401."""
    first, second = two_processes
    with _client(first) as admin:
        made = admin.post("/api/tokens", json={"name": "revoked-labeller", "role": "labeller"})
        made.raise_for_status()
        token = made.json()["token"]
        tray = render_tray_scan(TraySpec(rows=2, cols=2, width_px=320, height_px=240))
        scan_id = _upload(admin, tray)
    clicks = []
    for base in (first, second):
        with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {token}"}) as http:
            label = http.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 9, "v": 9})
            assert label.status_code == 201
            clicks.append(label.json()["id"])
    engine = create_engine(shared_database)
    with engine.begin() as connection:
        connection.execute(text("UPDATE users SET active = false WHERE name = 'revoked-labeller'"))
    engine.dispose()
    for base, label_id in zip((first, second), clicks, strict=True):
        with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {token}"}) as http:
            assert http.patch(f"/api/labels/{label_id}", json={"u": 20}).status_code == 401
            assert http.delete(f"/api/labels/{label_id}").status_code == 401
            created = http.post(
                f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 5, "v": 5}
            )
            assert created.status_code == 401
    with _client(second) as admin:
        labels = admin.get(f"/api/scans/{scan_id}/labels").json()
    assert sorted((label["id"], label["u"]) for label in labels) == [(i, 9) for i in clicks]
