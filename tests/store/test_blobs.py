"""The content-addressed blob store writes atomically and undoes a failed request's files."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from sqlalchemy import event, select
from sqlalchemy.orm import Session

from pickgrid.store.blobs import BlobStore, BlobWriter
from pickgrid.store.db import make_engine, make_session_factory
from pickgrid.store.errors import NotFound
from pickgrid.store.migrate import upgrade
from pickgrid.store.models import Blob


@pytest.fixture
def session(tmp_path: Path):  # type: ignore[no-untyped-def]
    engine = make_engine(f"sqlite:///{tmp_path / 'db.sqlite'}")
    upgrade(engine)
    with make_session_factory(engine)() as s:
        yield s
    engine.dispose()


def test_blob_is_addressed_by_its_sha256_and_deduplicated(tmp_path: Path) -> None:
    store = BlobStore(tmp_path / "blobs")
    sha, created = store.write(b"scan bytes")
    assert sha == hashlib.sha256(b"scan bytes").hexdigest() and created
    assert store.write(b"scan bytes") == (sha, False)
    assert store.read(sha) == b"scan bytes"
    assert not [p for p in store.path_of(sha).parent.iterdir() if p.name.startswith(".tmp-")]


def test_unknown_or_malformed_blob_is_not_found(tmp_path: Path) -> None:
    store = BlobStore(tmp_path / "blobs")
    with pytest.raises(NotFound):
        store.read("0" * 64)
    with pytest.raises(NotFound):
        store.read("../../etc/passwd")


def test_writer_writes_every_file_before_its_first_sql_write(
    tmp_path: Path, session: Session
) -> None:
    """A file's fsync must not happen inside the write transaction (SQLite: under the lock)."""
    store = BlobStore(tmp_path / "blobs")
    colour, depth = b"colour bytes", b"depth bytes"
    on_disk_at_insert: list[bool] = []

    def before(_conn, _cursor, statement, *_args) -> None:  # type: ignore[no-untyped-def]
        if statement.lstrip().upper().startswith("INSERT"):
            on_disk_at_insert.append(
                all(store.path_of(hashlib.sha256(b).hexdigest()).exists() for b in (colour, depth))
            )

    event.listen(session.get_bind(), "before_cursor_execute", before)
    try:
        with BlobWriter(store, session) as writer:
            shas = writer.put_all(
                [(colour, "image/png"), (depth, "image/png"), (colour, "image/png")]
            )
            writer.commit()
    finally:
        event.remove(session.get_bind(), "before_cursor_execute", before)
    assert shas == [hashlib.sha256(b).hexdigest() for b in (colour, depth, colour)]
    assert on_disk_at_insert == [True]  # one INSERT, after both files
    assert {b.sha256 for b in session.scalars(select(Blob))} == set(shas)


def test_writer_removes_the_files_it_created_when_the_request_fails(
    tmp_path: Path, session: Session
) -> None:
    store = BlobStore(tmp_path / "blobs")
    kept, _ = store.write(b"already there")
    with pytest.raises(RuntimeError), BlobWriter(store, session) as writer:
        writer.put(b"already there", "image/png")
        new = writer.put(b"new bytes", "image/png")
        raise RuntimeError("the request failed after writing")
    session.rollback()
    assert store.path_of(kept).exists()
    assert not store.path_of(new).exists()
    assert session.get(Blob, new) is None
