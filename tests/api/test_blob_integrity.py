"""Nothing acknowledged is lost: identical uploads at once, a full disk, leftovers after a crash."""

from __future__ import annotations

import errno
import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from pickgrid.store.blobs import BlobStore
from tests.api import scanfactory as sf
from tests.conftest import DATABASES, LiveServer, database_url, run_server


def _files(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.is_file() and p.parent.name != ".locks"]


def test_identical_uploads_at_once_all_succeed_and_every_image_is_readable(
    fresh_server: LiveServer,
) -> None:
    rng = np.random.default_rng(int(time.time_ns() % 2**32))
    rgb = sf.png(rng.integers(0, 255, (sf.HEIGHT, sf.WIDTH, 3), dtype=np.uint8))
    depth = sf.png(sf.depth(metres=float(rng.uniform(0.5, 0.9))))
    token = fresh_server.token("robot")

    def upload(_: int) -> tuple[int, str]:
        with fresh_server.client(token) as robot:
            response = sf.upload(robot, rgb=rgb, depth_png=depth)
            return response.status_code, response.text

    with ThreadPoolExecutor(8) as pool:
        answers = list(pool.map(upload, range(8)))
    assert [status for status, _ in answers] == [201] * 8, answers
    with fresh_server.client() as admin:
        for _, text in answers:
            scan_id = json.loads(text)["id"]
            image = admin.get(f"/api/scans/{scan_id}/rgb")
            assert image.status_code == 200 and image.content == rgb
            assert admin.get(f"/api/scans/{scan_id}/depth.png").content == depth
        # the same upload retried later is another usable scan on the same files
        retry = sf.upload(admin, rgb=rgb, depth_png=depth)
        assert retry.status_code == 201
        assert admin.get(f"/api/scans/{retry.json()['id']}/rgb").content == rgb


class FullDisk(BlobStore):
    """A blob store whose disk fills up half-way through every file."""

    def _write_file(self, fh: object, data: bytes) -> None:
        fh.write(data[: len(data) // 2])  # type: ignore[attr-defined]
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_is_507_and_leaves_no_temp_file_or_row(fresh_server: LiveServer) -> None:
    state = fresh_server.app.state.pickgrid  # type: ignore[attr-defined]
    healthy = state.blobs
    state.blobs = FullDisk(healthy.root)
    try:
        with fresh_server.client() as admin:
            before = admin.get("/api/scans").json()
            response = sf.upload(admin)
            assert response.status_code == 507, response.text
            assert "disk is full" in response.json()["detail"]
            assert admin.get("/api/scans").json() == before
    finally:
        state.blobs = healthy
    assert _files(healthy.root) == []


@pytest.mark.parametrize("kind", DATABASES)
def test_start_up_removes_partial_writes_and_files_without_rows(kind: str, tmp_path: Path) -> None:
    with database_url(kind, tmp_path) as url:
        with run_server(kind, tmp_path, database_url=url) as live, live.client() as admin:
            scan_id = sf.new_scan(admin)
            blob_root = live.settings.blob_dir
        kept = _files(blob_root)
        old = time.time() - 2 * 3600
        partial = blob_root / "ab" / ".tmp-crashed"
        orphan = blob_root / "cd" / ("e" * 62)
        fresh_orphan = blob_root / "cd" / ("f" * 62)  # a request in flight in another process
        for path in (partial, orphan, fresh_orphan):
            path.parent.mkdir(exist_ok=True)
            path.write_bytes(b"left over")
        for path in (partial, orphan):
            os.utime(path, (old, old))
        with run_server(kind, tmp_path, database_url=url) as live, live.client() as admin:
            assert admin.get(f"/api/scans/{scan_id}/rgb").status_code == 200
        assert sorted(_files(blob_root)) == sorted([*kept, fresh_orphan])
