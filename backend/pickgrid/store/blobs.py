"""Content-addressed blob store: files under `<data_dir>/blobs/ab/cdef...`, metadata in SQL.

Writes are atomic (temp file `.tmp-*` in the same directory, fsync, rename); a write that fails
(a full disk: `StorageFull`) removes its temp file. Several requests, in several processes, may
store the same bytes at once, so a file is shared by every row that names its hash:

- rows are inserted with ``INSERT ... ON CONFLICT DO NOTHING`` (never a UNIQUE error);
- a request that fails removes a file it wrote only when no committed row refers to it, and a
  request that commits makes sure its files are still there (rewriting one that a failing request
  removed meanwhile). Both run under an advisory file lock per hash prefix (`.locks/ab`), so one of
  them always sees the other's outcome.

`sweep` (run at start-up) removes leftover `.tmp-*` files and files that no row refers to.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import logging
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from pickgrid.store.errors import BlobError, NotFound, StorageFull
from pickgrid.store.models import Blob

logger = logging.getLogger(__name__)

HEX = frozenset("0123456789abcdef")
TMP_PREFIX = ".tmp-"
SWEEP_GRACE_SECONDS = 3600.0  # seconds; younger row-less files may belong to a request in flight


class BlobStore:
    """Files addressed by the SHA-256 of their bytes."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        (self.root / ".locks").mkdir(exist_ok=True)

    def path_of(self, sha256: str) -> Path:
        if len(sha256) != 64 or any(c not in HEX for c in sha256):
            raise NotFound(f"no blob {sha256!r}")
        return self.root / sha256[:2] / sha256[2:]

    @contextlib.contextmanager
    def locked(self, sha256: str) -> Iterator[None]:
        """An exclusive lock (across processes) on every blob whose hash starts like `sha256`."""
        with open(self.root / ".locks" / sha256[:2], "a") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)

    def write(self, data: bytes) -> tuple[str, bool]:
        """Store `data`; return (sha256, created) where created is False if it was already there."""
        sha = hashlib.sha256(data).hexdigest()
        path = self.path_of(sha)
        if path.exists():
            return sha, False
        tmp: str | None = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=TMP_PREFIX)
            with os.fdopen(fd, "wb") as fh:
                self._write_file(fh, data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            if exc.errno in (errno.ENOSPC, errno.EDQUOT):
                raise StorageFull(
                    f"the server's disk is full: {len(data)} bytes could not be stored; "
                    "nothing was kept, try again once space is freed"
                ) from exc
            raise BlobError(f"cannot write blob {sha}: {exc}") from exc
        return sha, True

    def _write_file(self, fh: object, data: bytes) -> None:
        fh.write(data)  # type: ignore[attr-defined]

    def read(self, sha256: str) -> bytes:
        try:
            return self.path_of(sha256).read_bytes()
        except FileNotFoundError as exc:
            raise NotFound(f"blob {sha256} is missing from the store") from exc

    def discard(self, sha256: str) -> None:
        """Remove a blob file (callers make sure no committed row refers to it)."""
        self.path_of(sha256).unlink(missing_ok=True)

    def sweep(self, session: Session, grace_seconds: float = SWEEP_GRACE_SECONDS) -> int:
        """Remove `.tmp-*` leftovers and files without a row (older than `grace_seconds`).

        Returns the number of files removed. Meant for start-up, after a crash.
        """
        known = set(session.scalars(select(Blob.sha256)))
        cutoff = time.time() - grace_seconds
        removed = 0
        for shard in self.root.iterdir():
            if not shard.is_dir() or len(shard.name) != 2 or not set(shard.name) <= HEX:
                continue
            for path in shard.iterdir():
                sha = shard.name + path.name
                orphan = not path.name.startswith(TMP_PREFIX) and sha not in known
                if not (path.name.startswith(TMP_PREFIX) or orphan):
                    continue
                with contextlib.suppress(FileNotFoundError):
                    if path.stat().st_mtime > cutoff:
                        continue
                    if orphan:
                        with self.locked(sha):
                            if session.get(Blob, sha) is None:
                                path.unlink()
                                removed += 1
                    else:
                        path.unlink()
                        removed += 1
        return removed


class BlobWriter:
    """Writes blobs within one request and records them in SQL; undoes new files on failure.

    Call `commit()` instead of `session.commit()`; on an error, `rollback_files()` after the
    session's rollback (or use the writer as a context manager around the transaction).
    """

    def __init__(self, store: BlobStore, session: Session) -> None:
        self.store = store
        self.session = session
        self.written: dict[str, bytes] = {}  # every blob this request stored, by hash
        self.created: set[str] = set()  # those whose file this request wrote

    def put(self, data: bytes, content_type: str) -> str:
        return self.put_all([(data, content_type)])[0]

    def put_all(self, blobs: list[tuple[bytes, str]]) -> list[str]:
        """Store (data, content type) pairs; their hashes in order. Every file is written (and
        fsynced) before the first row is inserted: with SQLite the insert takes the writer lock,
        which every other write of the process waits for until this request commits."""
        shas = []
        for data, _ in blobs:
            sha, created = self.store.write(data)
            self.written[sha] = data
            if created:
                self.created.add(sha)
            shas.append(sha)
        dialect = self.session.get_bind().dialect.name
        insert = postgresql.insert if dialect == "postgresql" else sqlite.insert
        rows = {
            sha: {"sha256": sha, "size": len(data), "content_type": content_type}
            for sha, (data, content_type) in zip(shas, blobs, strict=True)
        }  # one row per hash: the same bytes twice are one blob
        self.session.execute(
            insert(Blob)
            .values(list(rows.values()))
            .on_conflict_do_nothing(index_elements=["sha256"])
        )
        return shas

    def commit(self) -> None:
        """Commit the session, then make sure every file its rows name is (still) on disk."""
        self.session.commit()
        for sha, data in self.written.items():
            with self.store.locked(sha):
                if not self.store.path_of(sha).exists():
                    logger.warning("blob %s was removed by a failed request; rewriting it", sha)
                    self.store.write(data)
        self.written.clear()
        self.created.clear()

    def rollback_files(self) -> None:
        """After the rollback: remove the files this request wrote that no committed row names."""
        for sha in self.created:
            with self.store.locked(sha):
                if self.session.get(Blob, sha) is None:
                    self.store.discard(sha)
        self.session.rollback()  # end the read transaction the check opened
        self.written.clear()
        self.created.clear()

    def __enter__(self) -> BlobWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is not None:
            self.session.rollback()
            self.rollback_files()
