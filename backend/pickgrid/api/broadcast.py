"""Fan-out of JSON events to the connected WebSocket clients, across API processes.

    route --publish--> Hub --(SQLite)-------------------------------> every client of this process
                        \\--(PostgreSQL) sender task on the loop: NOTIFY pickgrid_events
                              --> the LISTEN task of every process (this one included)
                              --> every client of that process

With SQLite there is one API process and the hub fans out in it. With PostgreSQL `publish` hands the
event to a sender task on the event loop that NOTIFYs it on its own connection, after the change
committed and in a transaction of its own (a NOTIFY inside a writing transaction would hold
PostgreSQL's notify lock through that commit's WAL flush, and so commit concurrent label changes one
at a time); every process (this one too) LISTENs and fans out what arrives, so every browser sees the
same events in the same order whichever process made the change. The sender takes every event queued
by the time it runs (all that one turn of the loop published) and sends them as one statement: joined
by line breaks into as few notifications as fit (`pack`), in one transaction of its own that does not
wait for its WAL flush (`synchronous_commit = off`: notifications do not outlive the server anyway).
One NOTIFY transaction per event cost the database a commit, and a WAL flush, per event. NOTIFY payloads
stop at 8000 bytes: a larger event is written to `broadcast_events` and the notification carries its id.
(A process of a version before batching would pass a joined notification on as one message: upgrade
all processes together.) `publish` is
safe to call from any thread and never blocks; each event is serialised once, not once per client.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import threading
from collections.abc import Callable
from typing import Any

from sqlalchemy.engine import make_url

logger = logging.getLogger(__name__)

CLIENT_QUEUE_SIZE = 256  # events buffered per client before the oldest are dropped
CHANNEL = "pickgrid_events"
NOTIFY_LIMIT = 7900  # bytes; PostgreSQL refuses NOTIFY payloads of 8000 bytes or more
BROADCAST_KEEP_SECONDS = 600.0  # seconds a large event's row is kept for listeners to read
RECONNECT_SECONDS = 1.0  # seconds between attempts to reach PostgreSQL again


class Hub:
    """Holds one queue of serialised events per connected client of this process."""

    def __init__(self, relay: PostgresRelay | None = None) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None
        self._queues: set[asyncio.Queue[str]] = set()
        self._relay = relay
        self._pending: list[str] = []  # events handed over by other threads, not yet fanned out
        self._pending_lock = threading.Lock()
        self._wake_scheduled = False

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        """Start delivering on `loop` (and, with PostgreSQL, start the relay's threads)."""
        self._loop = loop
        if self._relay is not None:
            self._relay.start(self.deliver_on_loop, loop)

    def close(self) -> None:
        if self._relay is not None:
            self._relay.stop()

    def subscribe(self) -> asyncio.Queue[str]:
        events: asyncio.Queue[str] = asyncio.Queue(CLIENT_QUEUE_SIZE)
        self._queues.add(events)
        return events

    def unsubscribe(self, events: asyncio.Queue[str]) -> None:
        self._queues.discard(events)

    @property
    def clients(self) -> int:
        return len(self._queues)

    def publish(self, type_: str, **payload: Any) -> None:
        """Send `{"type": type_, **payload}` to every client of every API process."""
        text = json.dumps({"type": type_, **payload}, separators=(",", ":"), default=str)
        if self._relay is not None:
            self._relay.send(text)
        else:
            self.deliver(text)

    def deliver(self, text: str) -> None:
        """Fan one serialised event out to this process's clients (from any thread).

        Events that arrive while the loop has not yet run the last wake-up join it: one
        `call_soon_threadsafe` (a write to the loop's wake-up pipe) per burst, not per event.
        Without clients (no browser open) nothing is scheduled at all.
        """
        if not self._queues or self._loop is None or self._loop.is_closed():
            return
        with self._pending_lock:
            self._pending.append(text)
            if self._wake_scheduled:
                return
            self._wake_scheduled = True
        try:
            self._loop.call_soon_threadsafe(self._fan_out)
        except RuntimeError:  # the loop is shutting down
            with self._pending_lock:
                self._pending.clear()
                self._wake_scheduled = False

    def deliver_on_loop(self, text: str) -> None:
        """`deliver`, called on the loop itself (the relay's listener): fanned out at once, unless
        events handed over by threads wait for their wake-up (then after them, in order)."""
        if not self._queues:
            return
        with self._pending_lock:
            if self._wake_scheduled:
                self._pending.append(text)
                return
        self._put([text])

    def _fan_out(self) -> None:
        with self._pending_lock:
            texts, self._pending = self._pending, []
            self._wake_scheduled = False
        self._put(texts)

    def _put(self, texts: list[str]) -> None:
        for events in list(self._queues):
            for text in texts:
                if events.full():
                    events.get_nowait()
                events.put_nowait(text)


class PostgresRelay:
    """NOTIFY from a task on the event loop, LISTEN in another, each on its own connection.

    The sender is a task of the hub's loop on an `AsyncConnection`: an event published on the loop
    (the label routes on PostgreSQL run there, store/loop_db.py) is queued without any hand-over,
    one published in a worker thread with one `call_soon_threadsafe` (a sender thread cost a
    hand-over to it and its GIL for every event; so did a listener thread, which also had to hand
    each event it received over to the loop). Events are sent in the order they reach the
    loop; a thread's event is queued before the loop learns that the thread's route finished,
    so it goes out before that request's response, as before.
    """

    def __init__(self, database_url: str) -> None:
        self._conninfo = (
            make_url(database_url)
            .set(drivername="postgresql")
            .render_as_string(hide_password=False)
        )
        self._outgoing: asyncio.Queue[str | None] = asyncio.Queue()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread: int | None = None  # the loop's thread, once the sender runs
        self._sender: concurrent.futures.Future[None] | None = None
        self._listener: concurrent.futures.Future[None] | None = None
        self._stopping = threading.Event()
        self.listening = threading.Event()  # set while LISTEN is in force

    def start(self, deliver: Callable[[str], None], loop: asyncio.AbstractEventLoop) -> None:
        """Start the sender and the listener on `loop` (from another thread: it waits until
        LISTEN is in force); `deliver` is called on the loop with each event that arrives."""
        self._stopping.clear()
        self._loop = loop
        self._sender = asyncio.run_coroutine_threadsafe(self._send_loop(), loop)
        self._listener = asyncio.run_coroutine_threadsafe(self._listen_loop(deliver), loop)
        if not self.listening.wait(timeout=10.0):
            logger.warning("not yet listening for events from other API processes")

    def stop(self) -> None:
        """(From a thread other than the loop's, while the loop runs: it waits for both tasks.)"""
        self._stopping.set()
        self.send(None)
        if self._listener is not None:
            self._listener.cancel()
        for task in (self._sender, self._listener):
            if task is not None:
                with contextlib.suppress(BaseException):
                    task.result(timeout=5.0)

    def send(self, text: str | None) -> None:
        """Queue `text` for the sender (None: stop it); from any thread, never blocks."""
        if threading.get_ident() == self._loop_thread:
            self._outgoing.put_nowait(text)
            return
        if self._loop is None:  # not started: no sender takes from the queue yet, so no race
            self._outgoing.put_nowait(text)
            return
        try:
            self._loop.call_soon_threadsafe(self._outgoing.put_nowait, text)
        except RuntimeError:  # the loop has closed: nobody is left to tell
            logger.warning("event dropped: the event loop has closed")

    def _connect(self) -> Any:
        import psycopg

        return psycopg.connect(self._conninfo, autocommit=True)

    async def _send_loop(self) -> None:
        import psycopg

        self._loop_thread = threading.get_ident()
        pending: list[str | None] = []
        while True:
            try:
                async with await psycopg.AsyncConnection.connect(
                    self._conninfo, autocommit=True
                ) as conn:
                    # its transactions hold nothing but notifications (lost with the server
                    # anyway) and the rows of large events: no need to wait for their WAL flush
                    await conn.execute("SET synchronous_commit = off")
                    while True:
                        if not pending:
                            pending.append(await self._outgoing.get())
                        while not self._outgoing.empty():  # all that one loop turn queued
                            pending.append(self._outgoing.get_nowait())
                        stop = None in pending  # stop() was called: send what came before
                        batch = [t for t in pending[: pending.index(None) if stop else None] if t]
                        if batch:
                            await self._notify(conn, batch)
                        if stop:
                            return
                        pending = []
            except Exception:
                if self._stopping.is_set():
                    return
                logger.exception("cannot NOTIFY events; retrying in %.0f s", RECONNECT_SECONDS)
                await asyncio.sleep(RECONNECT_SECONDS)

    @staticmethod
    async def _notify(conn: Any, texts: list[str]) -> None:
        """NOTIFY `texts` in their order: packed into as few notifications as fit (`pack`), sent
        in one statement (one transaction) unless two payloads are equal; large events are
        written to `broadcast_events` first and sent as their ids."""
        notes = texts
        if any(len(text.encode()) > NOTIFY_LIMIT for text in texts):
            notes = []
            async with conn.transaction():
                for text in texts:
                    if len(text.encode()) <= NOTIFY_LIMIT:
                        notes.append(text)
                        continue
                    cursor = await conn.execute(
                        "INSERT INTO broadcast_events (payload, created_at) "
                        "VALUES (%s, timezone('utc', now())) RETURNING id",
                        (text,),
                    )
                    row = await cursor.fetchone()
                    notes.append(json.dumps({"ref": row[0]}))
                await conn.execute(
                    "DELETE FROM broadcast_events WHERE created_at < "
                    "timezone('utc', now()) - make_interval(secs => %s)",
                    (BROADCAST_KEEP_SECONDS,),
                )
        for payloads in distinct_runs(pack(notes)):
            await conn.execute(_NOTIFY_ALL, (CHANNEL, payloads))

    async def _listen_loop(self, deliver: Callable[[str], None]) -> None:
        import psycopg

        while not self._stopping.is_set():
            try:
                async with await psycopg.AsyncConnection.connect(
                    self._conninfo, autocommit=True
                ) as conn:
                    await conn.execute(f"LISTEN {CHANNEL}")
                    self.listening.set()
                    async for note in conn.notifies():
                        for text in unpack(note.payload):
                            deliver(await self._resolve(text))
            except Exception:
                self.listening.clear()
                if self._stopping.is_set():
                    return
                logger.exception(
                    "lost the event listener; events made meanwhile by other processes are missed"
                )
                await asyncio.sleep(RECONNECT_SECONDS)
        self.listening.clear()

    async def _resolve(self, payload: str) -> str:
        """The event itself, read from its row when the notification carries only its id (the
        next notifications wait meanwhile: the order stays)."""
        if not payload.startswith('{"ref":'):
            return payload
        import psycopg

        ref = json.loads(payload)["ref"]
        # not the listening connection: it is iterating its notifications
        async with await psycopg.AsyncConnection.connect(self._conninfo, autocommit=True) as conn:
            cursor = await conn.execute(
                "SELECT payload FROM broadcast_events WHERE id = %s", (ref,)
            )
            row = await cursor.fetchone()
        return row[0] if row else json.dumps({"type": "events.missed", "ref": ref})


# One statement for a batch: the notifications go out in the array's order (a function scan
# yields its rows in order, and PostgreSQL delivers one transaction's notifications in the order
# they were made).
_NOTIFY_ALL = (
    "SELECT pg_notify(%s, note) FROM unnest(%s::text[]) WITH ORDINALITY AS t(note, n) ORDER BY n"
)
SEPARATOR = "\n"  # between the events of one notification: compact JSON has no raw line break


def pack(texts: list[str], limit: int = NOTIFY_LIMIT) -> list[str]:
    """`texts` (events as compact JSON, each at most `limit` bytes) joined by `SEPARATOR` into as
    few notification payloads of at most `limit` bytes as keep their order (greedily)."""
    payloads: list[str] = []
    current: list[str] = []
    size = 0
    for text in texts:
        n = len(text.encode())
        if current and size + len(SEPARATOR) + n > limit:
            payloads.append(SEPARATOR.join(current))
            current, size = [], 0
        size += n + (len(SEPARATOR) if current else 0)
        current.append(text)
    if current:
        payloads.append(SEPARATOR.join(current))
    return payloads


def distinct_runs(payloads: list[str]) -> list[list[str]]:
    """`payloads` cut, in order, into runs without a repeated payload: PostgreSQL delivers equal
    notifications of one transaction once, so each run is a transaction of its own."""
    runs: list[list[str]] = [[]]
    for payload in payloads:
        if payload in runs[-1]:
            runs.append([])
        runs[-1].append(payload)
    return runs if runs[0] else []


def unpack(payload: str) -> list[str]:
    """The events of one notification, in order (`pack`'s inverse)."""
    return payload.split(SEPARATOR)


def make_hub(database_url: str) -> Hub:
    """The in-process hub for SQLite, relayed through PostgreSQL NOTIFY/LISTEN otherwise."""
    if make_url(database_url).get_backend_name() == "postgresql":
        return Hub(PostgresRelay(database_url))
    return Hub()
