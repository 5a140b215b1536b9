"""Content-addressed blob store: files under `<data_dir>/blobs/ab/cdef...`, metadata in SQL.

Writes are atomic (temp file in the same directory, fsync, rename). A blob written by a request that
later fails is removed again by `BlobStore.discard`, so failed requests leave no files behind.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from sqlalchemy.orm import Session

from pickgrid.store.errors import BlobError, NotFound
from pickgrid.store.models import Blob


class BlobStore:
    """Files addressed by the SHA-256 of their bytes."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    def path_of(self, sha256: str) -> Path:
        if len(sha256) != 64 or any(c not in "0123456789abcdef" for c in sha256):
            raise NotFound(f"no blob {sha256!r}")
        return self.root / sha256[:2] / sha256[2:]

    def write(self, data: bytes) -> tuple[str, bool]:
        """Store `data`; return (sha256, created) where created is False if it was already there."""
        sha = hashlib.sha256(data).hexdigest()
        path = self.path_of(sha)
        if path.exists():
            return sha, False
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            raise BlobError(f"cannot write blob {sha}: {exc}") from exc
        return sha, True

    def read(self, sha256: str) -> bytes:
        try:
            return self.path_of(sha256).read_bytes()
        except FileNotFoundError as exc:
            raise NotFound(f"blob {sha256} is missing from the store") from exc

    def discard(self, sha256: str) -> None:
        """Remove a blob file that a failed request created."""
        self.path_of(sha256).unlink(missing_ok=True)


class BlobWriter:
    """Writes blobs within one request and records them in SQL; undoes new files on rollback.

    Use as a context manager around the request's transaction: on an exception it removes every file
    this writer created (rows roll back with the transaction).
    """

    def __init__(self, store: BlobStore, session: Session) -> None:
        self.store = store
        self.session = session
        self.created: list[str] = []

    def put(self, data: bytes, content_type: str) -> str:
        sha, created = self.store.write(data)
        if created:
            self.created.append(sha)
        if self.session.get(Blob, sha) is None:
            self.session.add(Blob(sha256=sha, size=len(data), content_type=content_type))
        return sha

    def rollback_files(self) -> None:
        for sha in self.created:
            self.store.discard(sha)
        self.created.clear()

    def __enter__(self) -> BlobWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is not None:
            self.rollback_files()
