"""Load benchmark: simulated labellers and robot workers against real `pickgrid serve` processes.

    .venv/bin/python benchmarks/load.py            # the full run, about ten minutes
    .venv/bin/python benchmarks/load.py --quick    # a short run for development
    .venv/bin/python benchmarks/load.py --only micro,closed --quick

Deployments: 1 API process on SQLite, 1 and 2 API processes on one fresh PostgreSQL database (each
a `.venv/bin/pickgrid serve` subprocess with a temporary data directory). With two processes every
labeller sends its HTTP requests to one and listens on the WebSocket of the other, so every event it
checks for crossed processes.

Modes:
- closed: 16 labellers without think time creating, moving and deleting labels (capacity);
- paced: 64 labellers, one action every 3 s each (the study's pace), the full mix (open the next
  scan, list its labels, grid suggest with 3-6 seeds, accept the suggestions, move, delete, add one,
  submit) and 4 robot workers claiming and completing the jobs and uploading the next tray;
- micro: server CPU per request (label create, patch, delete, a 300-label list), one client.

Afterwards it checks that every label is where the labeller left it (none lost or doubled), that every
submitted job holds the accepted picks and was completed exactly once, and that every labeller's
browser received every `labels.changed` / `job.updated` event of the scans it had open.
Latency is measured by the load generator (it shares the two cores); CPU seconds are read from
/proc for the server processes and everything they started (their grid worker processes) and from
getrusage for the generator. The labellers talk through `LeanClient` (keep-alive HTTP/1.1, about
0.1 ms of CPU per request where httpx took about 1 ms) so that the generator leaves the cores to
the servers; `load-gen CPU s` in the table says what it took.

    PICKGRID_LOAD_SERVER_CODE=/other/checkout/backend .venv/bin/python benchmarks/load.py
        # the same benchmark against another version of the server (before/after tables)
    PICKGRID_LOAD_SERVER_BIN=/other/venv/bin/pickgrid .venv/bin/python benchmarks/load.py
        # the servers run in another venv (other versions of their dependencies)
    .venv/bin/python benchmarks/load.py --compute-workers 0
        # grid suggestions in the request's thread instead of a worker process
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import random
import resource
import socket
import struct
import subprocess
import sys
import tempfile
import time
import uuid
import zlib
from collections import defaultdict
from collections.abc import Coroutine, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import cv2
import httpx
import numpy as np
from sqlalchemy import create_engine, text

from pickgrid.serve_process import stop, wait_healthy

ROOT = Path(__file__).resolve().parents[1]
# the servers' executable: this checkout's venv, or another venv's (PICKGRID_LOAD_SERVER_BIN, to
# compare dependency versions, e.g. SQLAlchemy 2.0 against 2.1)
PICKGRID = Path(os.environ.get("PICKGRID_LOAD_SERVER_BIN", ROOT / ".venv" / "bin" / "pickgrid"))
ADMIN = "load-admin-token"
POSTGRES_ADMIN_URL = os.environ.get(
    "PICKGRID_TEST_POSTGRES", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
)
TICK = os.sysconf("SC_CLK_TCK")
PACE_SECONDS = 3.0  # seconds between one labeller's actions in paced mode (on average)
SESSION_ACTIONS = 11  # actions of one paced labeller per scan (open ... submit)
MICRO_ROUNDS = 3  # rounds of the per-request CPU measurement; the lowest is reported
EVENT_GRACE_SECONDS = 5.0  # seconds the check waits for the last WebSocket events
# the servers' code: this checkout's, or another's (PICKGRID_LOAD_SERVER_CODE, to compare versions)
SERVER_CODE = Path(os.environ.get("PICKGRID_LOAD_SERVER_CODE", ROOT / "backend"))
COMPUTE_WORKERS = ""  # PICKGRID_COMPUTE_WORKERS for the servers ("": theirs), --compute-workers


# -- servers --------------------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@contextlib.contextmanager
def postgres_database() -> Iterator[str]:
    name = f"pickgrid_load_{uuid.uuid4().hex[:8]}"
    admin = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield f"{POSTGRES_ADMIN_URL.rsplit('/', 1)[0]}/{name}"
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@dataclass
class Deployment:
    name: str
    urls: list[str]
    procs: list[subprocess.Popen]
    database_url: str

    def cpu_seconds(self) -> float:
        """CPU seconds of the server processes and of every process they started (the grid
        workers), live or ended (for an ended one: what its parent has waited for)."""
        total = 0.0
        for proc in self.procs:
            for pid in (proc.pid, *_descendants(proc.pid)):
                with contextlib.suppress(OSError):
                    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                    # utime, stime, and cutime, cstime of its children that ended
                    total += sum(int(fields[i]) for i in (11, 12, 13, 14)) / TICK
        return total


def _descendants(pid: int) -> list[int]:
    found, todo = [], [pid]
    while todo:
        parent = todo.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):  # each thread's own children
            with contextlib.suppress(OSError):
                children = [int(c) for c in (task / "children").read_text().split()]
                found += children
                todo += children
    return found


def _proc_cpu(pid: int, children: bool = False) -> float:
    """CPU seconds of `pid` (with `children`: plus those of its ended children it waited for)."""
    with contextlib.suppress(OSError):
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return sum(int(fields[i]) for i in ((11, 12, 13, 14) if children else (11, 12))) / TICK
    return 0.0


class PostgresCpu:
    """CPU seconds of the PostgreSQL server during a run, by part (read from /proc, so the server
    must run on this machine): the client backends of the benchmark's database by what they do
    (the LISTEN connections, the NOTIFY senders, the others: the API's statements), the background
    processes (WAL writer, checkpointer, ...), and everything else (ended backends, autovacuum
    workers, other databases: what the postmaster waited for, and its other live children);
    with the database's transactions (commits) and its statements' row counts."""

    def __init__(self, database_url: str) -> None:
        self.database = database_url.rsplit("/", 1)[1]
        self.engine = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT")
        with self.engine.connect() as conn:
            own = conn.execute(text("SELECT pg_backend_pid()")).scalar_one()
        stat = Path(f"/proc/{own}/stat").read_text().rsplit(")", 1)[1].split()
        self.postmaster = int(stat[1])
        self.start = self._sample()

    def _sample(self) -> tuple[dict[int, tuple[str, float]], float, int]:
        with self.engine.connect() as conn:
            rows = conn.execute(
                text(
                    "SELECT pid, backend_type, datname, query FROM pg_stat_activity "
                    "WHERE pid <> pg_backend_pid()"
                )
            ).all()
            commits = conn.execute(
                text("SELECT xact_commit FROM pg_stat_database WHERE datname = :d"),
                {"d": self.database},
            ).scalar_one()
        parts: dict[int, tuple[str, float]] = {}
        for pid, backend_type, datname, query in rows:
            if backend_type == "client backend" and datname != self.database:
                part = "other"
            elif backend_type == "client backend":
                query = query or ""
                part = (
                    "LISTEN"
                    if query.startswith("LISTEN")
                    else "NOTIFY"
                    if "pg_notify" in query
                    else "API statements"
                )
            else:
                part = backend_type
            parts[pid] = (part, _proc_cpu(pid))
        children = [
            int(c)
            for c in Path(f"/proc/{self.postmaster}/task/{self.postmaster}/children")
            .read_text()
            .split()
        ]
        rest = _proc_cpu(self.postmaster, children=True) + sum(
            _proc_cpu(pid) for pid in children if pid not in parts
        )
        return parts, rest, int(commits)

    def finish(self) -> tuple[dict[str, float], int]:
        """CPU seconds by part since the start, and the database's transactions meanwhile."""
        (before, rest0, commits0), (after, rest1, commits1) = self.start, self._sample()
        self.engine.dispose()
        parts: dict[str, float] = defaultdict(float)
        for pid, (part, cpu) in after.items():
            parts[part] += cpu - (before[pid][1] if pid in before else 0.0)
        parts["other"] += rest1 - rest0  # ended backends included (the postmaster waited for them)
        return dict(parts), commits1 - commits0


@contextlib.contextmanager
def deployment(database: str, processes: int, workdir: Path) -> Iterator[Deployment]:
    """`processes` serve processes sharing one database and data directory (migrated once first)."""
    with contextlib.ExitStack() as stack:
        url = (
            stack.enter_context(postgres_database())
            if database == "postgresql"
            else f"sqlite:///{workdir / 'data' / 'pickgrid.db'}"
        )
        env = {
            **os.environ,
            "PICKGRID_DATA_DIR": str(workdir / "data"),
            "PICKGRID_DATABASE_URL": url,
            "PICKGRID_ADMIN_TOKEN": ADMIN,
            "PICKGRID_LOG_LEVEL": "WARNING",
            "PYTHONPATH": os.pathsep.join(  # this checkout's code, whatever the venv points at
                [str(SERVER_CODE), *filter(None, [os.environ.get("PYTHONPATH")])]
            ),
            **({"PICKGRID_COMPUTE_WORKERS": COMPUTE_WORKERS} if COMPUTE_WORKERS else {}),
        }
        subprocess.run([str(PICKGRID), "migrate"], env=env, check=True)
        procs, urls = [], []
        for i in range(processes):
            port = free_port()
            log = stack.enter_context(open(workdir / f"server-{i}.log", "w"))
            args = [str(PICKGRID), "serve", "--host", "127.0.0.1", "--port", str(port)]
            procs.append(subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT))
            urls.append(f"http://127.0.0.1:{port}")
        try:
            for url_, proc in zip(urls, procs, strict=True):
                wait_healthy(url_, proc, timeout=60.0, poll=0.1)
            yield Deployment(
                f"{database}, {processes} process{'es' * (processes > 1)}", urls, procs, url
            )
        finally:
            for proc in procs:
                proc.terminate()  # all at once, then each waited for
            for proc in procs:
                stop(proc)


# -- scans ----------------------------------------------------------------------------------------


@dataclass
class Tray:
    """A rendered tray as the robot uploads it, and the pixels of its products (the labeller's eye)."""

    rgb_png: bytes
    depth_png: bytes
    meta: str
    pixels: np.ndarray  # (N, 2) u, v
    yaws: np.ndarray  # (N,) radians
    width: int
    height: int


def render_trays(count: int) -> list[Tray]:
    from pickgrid.sim.tray import TraySpec, render_tray_scan

    trays = []
    for seed in range(count):
        spec = TraySpec(rows=3 + seed % 2, cols=4, packing="rect", seed=seed, yaw=0.05 * seed)
        scan = render_tray_scan(spec)
        ok_rgb, rgb = cv2.imencode(".png", cv2.cvtColor(scan.rgb, cv2.COLOR_RGB2BGR))
        ok_depth, depth = cv2.imencode(".png", scan.depth_raw)
        assert ok_rgb and ok_depth
        trays.append(
            Tray(
                rgb.tobytes(),
                depth.tobytes(),
                json.dumps({"camera": scan.camera.to_dict(), "kind": "pick", "cell": "load"}),
                np.array([p.pixel for p in scan.products], dtype=float),
                np.array([p.yaw for p in scan.products], dtype=float),
                scan.rgb.shape[1],
                scan.rgb.shape[0],
            )
        )
    return trays


def _tagged(png: bytes) -> bytes:
    """The PNG with a unique text chunk: every upload is a new scan with blobs of its own."""
    body = b"tEXt" + b"pickgrid-load\0" + uuid.uuid4().hex.encode()
    chunk = struct.pack(">I", len(body) - 4) + body + struct.pack(">I", zlib.crc32(body))
    return png[:-12] + chunk + png[-12:]  # before IEND


async def upload(client: httpx.AsyncClient, tray: Tray) -> int:
    files = {
        "rgb": ("rgb.png", _tagged(tray.rgb_png), "image/png"),
        "depth": ("depth.png", _tagged(tray.depth_png), "image/png"),
    }
    response = await client.post("/api/scans", files=files, data={"meta": tray.meta})
    response.raise_for_status()
    return int(response.json()["id"])


# -- a lean HTTP client for the labellers ---------------------------------------------------------


class LeanHTTPError(Exception):
    """The connection failed or the server's answer could not be read."""


@dataclass
class Reply:
    status_code: int
    content: bytes

    @property
    def text(self) -> str:
        return self.content.decode(errors="replace")

    def json(self) -> Any:
        return json.loads(self.content)


class LeanClient:
    """HTTP/1.1 with keep-alive on one connection, JSON bodies only: one labeller's browser.

    The load generator shares the two cores with the servers, so its own cost per request matters:
    httpx spends about 1 ms of CPU on one, this client a tenth of that. A request is never sent
    twice; a connection idle for longer than the server keeps it is opened again first.
    """

    IDLE_SECONDS = 4.0  # uvicorn closes keep-alive connections idle for 5 s

    def __init__(self, base_url: str, token: str, timeout: float = 60.0) -> None:
        parts = urlsplit(base_url)
        self.host, self.port = parts.hostname or "127.0.0.1", parts.port or 80
        self.head = f"Host: {self.host}:{self.port}\r\nAuthorization: Bearer {token}\r\n"
        self.timeout = timeout
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None
        self.last_used = 0.0

    async def request(self, method: str, url: str, json: Any = None) -> Reply:
        body = b"" if json is None else _dumps(json)
        kind = "Content-Type: application/json\r\n" if json is not None else ""
        head = f"{method} {url} HTTP/1.1\r\n{self.head}{kind}Content-Length: {len(body)}\r\n\r\n"
        if self.writer is not None and time.monotonic() - self.last_used > self.IDLE_SECONDS:
            await self.aclose()
        try:
            async with asyncio.timeout(self.timeout):
                if self.writer is None:
                    self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
                assert self.reader is not None
                self.writer.write(head.encode() + body)
                reply, keep = await self._read(self.reader)
        except (OSError, TimeoutError, ValueError, asyncio.IncompleteReadError) as exc:
            await self.aclose()
            raise LeanHTTPError(f"{method} {url}: {exc!r}") from exc
        if not keep:
            await self.aclose()
        self.last_used = time.monotonic()
        return reply

    @staticmethod
    async def _read(reader: asyncio.StreamReader) -> tuple[Reply, bool]:
        status_line = await reader.readline()
        if not status_line:
            raise ValueError("the server closed the connection")
        status = int(status_line.split(None, 2)[1])
        length, chunked, keep = 0, False, True
        while (line := await reader.readline()) not in (b"\r\n", b""):
            name, _, value = line.partition(b":")
            name = name.strip().lower()
            if name == b"content-length":
                length = int(value)
            elif name == b"transfer-encoding" and b"chunked" in value.lower():
                chunked = True
            elif name == b"connection" and b"close" in value.lower():
                keep = False
        if not chunked:
            return Reply(status, await reader.readexactly(length) if length else b""), keep
        chunks = []
        while size := int((await reader.readline()).split(b";")[0], 16):
            chunks.append(await reader.readexactly(size))
            await reader.readline()
        await reader.readline()
        return Reply(status, b"".join(chunks)), keep

    async def aclose(self) -> None:
        writer, self.reader, self.writer = self.writer, None, None
        if writer is not None:
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()


def _dumps(value: Any) -> bytes:
    return json.dumps(value, separators=(",", ":")).encode()


# -- measurements ---------------------------------------------------------------------------------


@dataclass
class Stats:
    latency: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    errors: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    error_samples: list[str] = field(default_factory=list)

    async def call(
        self,
        kind: str,
        client: httpx.AsyncClient | LeanClient,
        method: str,
        url: str,
        ok: tuple[int, ...] = (),
        **kw: Any,
    ) -> httpx.Response | Reply | None:
        started = time.perf_counter()
        try:
            response = await client.request(method, url, **kw)
        except (httpx.HTTPError, LeanHTTPError) as exc:
            self.errors[kind] += 1
            self.error_samples.append(f"{kind}: {exc!r}")
            return None
        self.latency[kind].append(time.perf_counter() - started)
        if response.status_code >= 400 and response.status_code not in ok:
            self.errors[kind] += 1
            self.error_samples.append(f"{kind}: {response.status_code} {response.text[:200]}")
            return None
        return response


@dataclass
class ScanRecord:
    scan_id: int
    tray: Tray
    labels: dict[int, tuple[float, float, str]] = field(default_factory=dict)  # id -> u, v, status
    job_id: int | None = None
    submitted_picks: set[int] = field(default_factory=set)


@dataclass
class Browser:
    """A labeller's WebSocket: the events it got, and the ones its own changes should produce."""

    got: set[tuple[Any, ...]] = field(default_factory=set)
    expected: set[tuple[Any, ...]] = field(default_factory=set)

    def on(self, event: dict[str, Any]) -> None:
        if event.get("type") == "labels.changed":
            self.got.add(
                ("labels", event["scan_id"], event["action"], tuple(sorted(event["label_ids"])))
            )
        elif event.get("type") == "job.updated":
            self.got.add(("job", event["job_id"], event["status"]))


async def listen(url: str, token: str, browser: Browser, ready: asyncio.Event) -> None:
    """A browser's WebSocket: every event parsed and given to `browser`; `ready` after hello.

    A lean client (`LeanSocket`): every click's event reaches all the labellers' sockets (16 frames
    per request in the closed run), and the websockets library's per-frame machinery cost the
    generator more CPU than parsing the frames' JSON."""
    socket_ = await LeanSocket.connect(url.replace("http", "ws", 1) + f"/api/ws?token={token}")
    try:
        messages = socket_.messages()
        hello = json.loads(await anext(messages))
        assert hello["type"] == "hello", hello
        ready.set()
        async for message in messages:
            browser.on(json.loads(message))
    finally:
        socket_.close()


WS_GUID = b"258EAFA5-E914-47DA-95CA-C5AB0DC85B11"  # RFC 6455's handshake constant


class LeanSocket:
    """The client side of RFC 6455 for text events over plain TCP: the handshake (its accept key
    checked), then frames parsed from whatever each read brings (unmasked, from the server; no
    extension negotiated, so any RSV bit is an error), fragments joined, pings answered with a
    masked pong, a close frame or EOF ending the messages."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    @classmethod
    async def connect(cls, url: str) -> LeanSocket:
        import base64
        import hashlib

        parts = urlsplit(url)
        assert parts.hostname is not None and parts.port is not None, url
        reader, writer = await asyncio.open_connection(parts.hostname, parts.port)
        key = base64.b64encode(os.urandom(16))
        target = parts.path + (f"?{parts.query}" if parts.query else "")
        writer.write(
            f"GET {target} HTTP/1.1\r\nHost: {parts.netloc}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key.decode()}\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n".encode()
        )
        status = await reader.readline()
        assert status.split()[1:2] == [b"101"], status
        headers = {}
        while (line := await reader.readline()) not in (b"\r\n", b""):
            name, _, value = line.partition(b":")
            headers[name.strip().lower()] = value.strip()
        accept = base64.b64encode(hashlib.sha1(key + WS_GUID).digest())
        assert headers.get(b"sec-websocket-accept") == accept, headers
        assert b"sec-websocket-extensions" not in headers, headers  # none was offered
        return cls(reader, writer)

    async def messages(self) -> Any:
        """Each text message (str) as it arrives, until the server closes."""
        buffer = bytearray()
        fragments: list[bytes] = []
        while chunk := await self.reader.read(1 << 16):
            buffer += chunk
            position = 0
            while (frame := _frame(buffer, position)) is not None:
                first, payload, position = frame
                opcode = first & 0x0F
                assert first & 0x70 == 0, f"RSV bits set: {first:#x}"
                if opcode == 0x8:  # close
                    return
                if opcode == 0x9:  # ping: answer with a pong of the same payload (masked)
                    self.writer.write(_masked(0x8A, payload))
                elif opcode in (0x0, 0x1, 0x2):
                    assert opcode != 0x2, "a binary frame"
                    assert (opcode == 0x0) == bool(fragments), f"opcode {opcode} out of turn"
                    fragments.append(payload)
                    if first & 0x80:  # FIN
                        yield b"".join(fragments).decode()
                        fragments = []
                elif opcode != 0xA:  # (pongs are ignored)
                    raise AssertionError(f"unknown opcode {opcode}")
            del buffer[:position]

    def close(self) -> None:
        self.writer.close()


def _frame(buffer: bytearray, position: int) -> tuple[int, bytes, int] | None:
    """(first byte, payload, the next frame's position) of the frame at `position`, or None while
    it has not fully arrived."""
    if len(buffer) - position < 2:
        return None
    first, second = buffer[position], buffer[position + 1]
    assert not second & 0x80, "a masked frame from the server"
    length, start = second & 0x7F, position + 2
    if length == 126:
        if len(buffer) - start < 2:
            return None
        (length,), start = struct.unpack_from(">H", buffer, start), start + 2
    elif length == 127:
        if len(buffer) - start < 8:
            return None
        (length,), start = struct.unpack_from(">Q", buffer, start), start + 8
    end = start + length
    if len(buffer) < end:
        return None
    return first, bytes(buffer[start:end]), end


def _masked(first: int, payload: bytes) -> bytes:
    """A client frame (masked, as RFC 6455 requires) with a payload of at most 125 bytes."""
    mask = os.urandom(4)
    body = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    return bytes([first, 0x80 | len(payload)]) + mask + body


# -- the simulated people and robots --------------------------------------------------------------


@dataclass
class Run:
    stats: Stats
    trays: dict[int, Tray]  # scan id -> the tray it shows
    records: dict[int, ScanRecord] = field(default_factory=dict)
    completed: dict[int, int] = field(default_factory=lambda: defaultdict(int))
    stop_at: float = 0.0
    mix: str = "labels"
    paced: bool = False
    starved: int = 0
    rng: random.Random = field(default_factory=lambda: random.Random(0))

    def running(self) -> bool:
        return time.monotonic() < self.stop_at


class Labeller:
    def __init__(self, run: Run, client: LeanClient, browser: Browser, index: int) -> None:
        self.run, self.http, self.browser = run, client, browser
        self.rng = random.Random(index)
        # paced labellers start spread over one scan's worth of actions, as people who did not
        # all sit down at the same second (a herd would put every grid suggest in one burst)
        start = self.rng.uniform(0, SESSION_ACTIONS * PACE_SECONDS) if run.paced else 0.0
        self.next_action = time.monotonic() + start

    async def act(self) -> bool:
        """Wait for this labeller's turn (paced mode); False once the run is over."""
        if self.run.paced:
            delay = self.next_action - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            self.next_action += self.rng.uniform(0.5, 1.5) * PACE_SECONDS  # 3 s on average
        return self.run.running()

    async def work(self) -> None:
        while await self.act():
            response = await self.run.stats.call(
                "open next scan", self.http, "POST", "/api/queue/next", json={}
            )
            if response is None or response.status_code == 204:
                self.run.starved += response is not None
                await asyncio.sleep(0.5)
                continue
            scan_id = int(response.json()["id"])
            record = ScanRecord(scan_id, self.run.trays[scan_id])
            self.run.records[scan_id] = record
            if self.run.mix == "full":
                await self.full_session(record)
            else:
                await self.label_session(record)

    async def list_labels(self, record: ScanRecord) -> None:
        if await self.act():
            await self.run.stats.call(
                "list labels", self.http, "GET", f"/api/scans/{record.scan_id}/labels"
            )

    async def create(self, record: ScanRecord, u: float, v: float, yaw: float = 0.0) -> None:
        response = await self.run.stats.call(
            "label create",
            self.http,
            "POST",
            f"/api/scans/{record.scan_id}/labels",
            json={"kind": "pick", "u": u, "v": v, "yaw": yaw},
        )
        if response is not None:
            label = response.json()
            record.labels[label["id"]] = (label["u"], label["v"], label["status"])
            self.expect(record, "created", [label["id"]])

    async def move(self, record: ScanRecord) -> None:
        label_id = self.rng.choice(sorted(record.labels))
        u, v, status = record.labels[label_id]
        u = min(max(u + self.rng.uniform(-3, 3), 0.0), record.tray.width - 1.0)
        v = min(max(v + self.rng.uniform(-3, 3), 0.0), record.tray.height - 1.0)
        response = await self.run.stats.call(
            "label move", self.http, "PATCH", f"/api/labels/{label_id}", json={"u": u, "v": v}
        )
        if response is not None:
            record.labels[label_id] = (u, v, status)
            self.expect(record, "updated", [label_id])

    async def delete(self, record: ScanRecord) -> None:
        label_id = self.rng.choice(sorted(record.labels))
        response = await self.run.stats.call(
            "label delete", self.http, "DELETE", f"/api/labels/{label_id}"
        )
        if response is not None:
            del record.labels[label_id]
            self.expect(record, "deleted", [label_id])

    def expect(self, record: ScanRecord, action: str, ids: list[int]) -> None:
        self.browser.expected.add(("labels", record.scan_id, action, tuple(sorted(ids))))

    async def submit(self, record: ScanRecord) -> None:
        if not await self.act():
            return
        accepted = {i for i, (_, _, status) in record.labels.items() if status == "accepted"}
        response = await self.run.stats.call(
            "submit", self.http, "POST", f"/api/scans/{record.scan_id}/submit"
        )
        if response is not None:
            record.job_id = int(response.json()["job_id"])
            record.submitted_picks = accepted
            self.browser.expected.add(("job", record.job_id, "queued"))

    async def label_session(self, record: ScanRecord) -> None:
        """Closed-loop capacity: 40 creates, moves and deletes on one scan, a list, a submit."""
        await self.list_labels(record)
        for _ in range(40):
            if not await self.act():
                return
            roll = self.rng.random()
            if not record.labels or roll < 0.45:
                await self.create(
                    record,
                    self.rng.uniform(10, record.tray.width - 10),
                    self.rng.uniform(10, record.tray.height - 10),
                )
            elif roll < 0.8:
                await self.move(record)
            else:
                await self.delete(record)
        await self.list_labels(record)
        await self.submit(record)

    async def full_session(self, record: ScanRecord) -> None:
        """The labelling of one tray: list, suggest (3 seeds, then all 3-6), accept, fix up, submit."""
        tray = record.tray
        await self.list_labels(record)
        order = self.rng.sample(range(len(tray.pixels)), len(tray.pixels))
        first = [order[0], order[1]] if self._same_row(tray, order[0], order[1]) else None
        if first is None:  # the first two clicks in one row, as the contract asks
            row = [i for i in order if abs(tray.pixels[i, 1] - tray.pixels[order[0], 1]) < 20]
            first = [order[0], row[1] if len(row) > 1 else order[1]]
        rest = [i for i in order if i not in first]
        seeds_idx = first + rest[: self.rng.randint(1, 4)]
        seeds = [
            {
                "u": float(tray.pixels[i, 0] + self.rng.gauss(0, 1.5)),
                "v": float(tray.pixels[i, 1] + self.rng.gauss(0, 1.5)),
                "yaw": float(tray.yaws[i]),
            }
            for i in seeds_idx
        ]
        suggestions: list[dict[str, Any]] = []
        for count in sorted({3, len(seeds)}):
            if not await self.act():
                return
            response = await self.run.stats.call(
                "grid suggest",
                self.http,
                "POST",
                f"/api/scans/{record.scan_id}/grid/suggest",
                json={"seeds": seeds[:count]},
            )
            if response is not None:
                suggestions = response.json()["suggestions"]
        if not suggestions or not await self.act():
            return
        inside = [
            s
            for s in suggestions
            if 0 <= s["u"] <= tray.width - 1 and 0 <= s["v"] <= tray.height - 1
        ]
        items = [
            {"kind": "pick", "u": s["u"], "v": s["v"], "yaw": s["yaw"], "source": "grid",
             "status": "accepted", "grid_index": s.get("index")}
            for s in inside
        ]  # fmt: skip
        response = await self.run.stats.call(
            "accept (bulk)",
            self.http,
            "POST",
            f"/api/scans/{record.scan_id}/labels/bulk",
            json={"labels": items},
        )
        if response is None:
            return
        created = response.json()
        for label in created:
            record.labels[label["id"]] = (label["u"], label["v"], label["status"])
        self.expect(record, "created", [label["id"] for label in created])
        for _ in range(2):
            if record.labels and await self.act():
                await self.move(record)
        if record.labels and await self.act():
            await self.delete(record)
        if await self.act():
            await self.create(
                record, float(tray.pixels[order[0], 0]), float(tray.pixels[order[0], 1])
            )
        await self.submit(record)

    @staticmethod
    def _same_row(tray: Tray, a: int, b: int) -> bool:
        return bool(abs(tray.pixels[a, 1] - tray.pixels[b, 1]) < 20)


async def robot(run: Run, client: httpx.AsyncClient, name: str, trays: list[Tray]) -> None:
    """Claim a job, 'move' for a second, complete every pick, upload the next tray."""
    rng = random.Random(name)
    while run.running():
        response = await run.stats.call(
            "job claim",
            client,
            "POST",
            "/api/jobs/claim",
            json={"worker": name, "lease_seconds": 60},
        )
        if response is None or response.status_code == 204:
            await asyncio.sleep(0.5)
            continue
        job = response.json()
        await asyncio.sleep(1.0)
        results = [{"label_id": p["label_id"], "success": True} for p in job["picks"]]
        done = await run.stats.call(
            "job complete",
            client,
            "POST",
            f"/api/jobs/{job['id']}/complete",
            json={"worker": name, "results": results},
        )
        if done is not None:
            run.completed[int(job["id"])] += 1
        tray = rng.choice(trays)
        started = time.perf_counter()
        try:
            run.trays[await upload(client, tray)] = tray
            run.stats.latency["scan upload"].append(time.perf_counter() - started)
        except httpx.HTTPError as exc:
            run.stats.errors["scan upload"] += 1
            run.stats.error_samples.append(f"scan upload: {exc!r}")


# -- one measured run -----------------------------------------------------------------------------


@dataclass
class Outcome:
    deployment: str
    mode: str
    labellers: int
    robots: int
    seconds: float
    stats: Stats
    server_cpu: float
    generator_cpu: float
    lost: int
    missing_events: int
    job_problems: int
    starved: int
    load_average: float  # 1-minute load average of the machine at the end of the run
    postgres_cpu: dict[str, float]  # PostgreSQL's CPU seconds by part (PostgresCpu), if used
    transactions: int  # the database's commits during the run (PostgreSQL)

    @property
    def requests(self) -> int:
        return sum(len(v) for v in self.stats.latency.values())


def _client(url: str, token: str) -> httpx.AsyncClient:
    return httpx.AsyncClient(
        base_url=url, headers={"Authorization": f"Bearer {token}"}, timeout=60.0
    )


async def measure(
    dep: Deployment, trays: list[Tray], mode: str, labellers: int, robots: int, seconds: float
) -> Outcome:
    stats = Stats()
    run = Run(stats, {}, mix="full" if mode == "paced" else "labels", paced=mode == "paced")
    urls = dep.urls
    async with _client(urls[0], ADMIN) as admin:
        tokens = []
        for role, count in (("labeller", labellers), ("robot", max(robots, 1))):
            for i in range(count):
                made = await admin.post("/api/tokens", json={"name": f"{role}-{i}", "role": role})
                made.raise_for_status()
                tokens.append((role, made.json()["token"]))
        robot_tokens = [t for role, t in tokens if role == "robot"]
        per_scan = 40 * 0.06 if mode == "closed" else SESSION_ACTIONS * PACE_SECONDS
        wanted = int(labellers * (seconds / per_scan + 1.5)) + 4
        async with _client(urls[0], robot_tokens[0]) as uploader:
            run.trays[await upload(uploader, trays[0])] = trays[0]  # creates the cell
            for i in range(1, wanted, 8):
                ids = await asyncio.gather(
                    *(upload(uploader, trays[(i + k) % len(trays)]) for k in range(8))
                )
                for k, scan_id in enumerate(ids):
                    run.trays[scan_id] = trays[(i + k) % len(trays)]

        for url in urls:  # each server's grid worker process starts on its first suggestion
            await _warm_up(admin, url, trays[0], next(iter(run.trays)))

    clients = [
        LeanClient(urls[i % len(urls)], token)
        for i, (role, token) in enumerate(t for t in tokens if t[0] == "labeller")
    ]
    browsers = [Browser() for _ in clients]
    ready = [asyncio.Event() for _ in clients]
    labeller_tokens = [t for role, t in tokens if role == "labeller"]
    listeners = [
        asyncio.create_task(listen(urls[(i + 1) % len(urls)], token, browsers[i], ready[i]))
        for i, token in enumerate(labeller_tokens)
    ]
    await asyncio.wait_for(asyncio.gather(*(r.wait() for r in ready)), 30)
    robot_clients = [_client(urls[i % len(urls)], robot_tokens[i]) for i in range(robots)]

    pg = PostgresCpu(dep.database_url) if dep.database_url.startswith("postgresql") else None
    cpu_server, cpu_self, started = dep.cpu_seconds(), _self_cpu(), time.monotonic()
    run.stop_at = started + seconds
    people = [Labeller(run, client, browsers[i], i) for i, client in enumerate(clients)]
    await asyncio.gather(
        *(p.work() for p in people),
        *(robot(run, c, f"robot-{i}", trays) for i, c in enumerate(robot_clients)),
    )
    elapsed = time.monotonic() - started
    server_cpu, generator_cpu = dep.cpu_seconds() - cpu_server, _self_cpu() - cpu_self
    postgres_cpu, transactions = pg.finish() if pg is not None else ({}, 0)
    load_average = os.getloadavg()[0]

    if robots:  # let the robots finish what was submitted, then check every job
        await _drain_jobs(run, robot_clients, trays)
    await asyncio.sleep(0)
    deadline = time.monotonic() + EVENT_GRACE_SECONDS
    while time.monotonic() < deadline and any(b.expected - b.got for b in browsers):
        await asyncio.sleep(0.1)
    missing = sum(len(b.expected - b.got) for b in browsers)
    for task in listeners:
        task.cancel()
    async with _client(urls[-1], ADMIN) as admin:
        lost = await _check_labels(admin, run)
        job_problems = await _check_jobs(admin, run, robots > 0)
    for client in (*clients, *robot_clients):
        await client.aclose()
    return Outcome(
        dep.name, mode, labellers, robots, elapsed, stats, server_cpu, generator_cpu,
        lost, missing, job_problems, run.starved, load_average, postgres_cpu, transactions,
    )  # fmt: skip


async def _warm_up(admin: httpx.AsyncClient, url: str, tray: Tray, scan_id: int) -> None:
    seeds = [{"u": float(u), "v": float(v), "yaw": 0.0} for u, v in tray.pixels[_row_seeds(tray)]]
    response = await admin.post(
        f"{url}/api/scans/{scan_id}/grid/suggest", json={"seeds": seeds}, timeout=120
    )
    response.raise_for_status()


def _row_seeds(tray: Tray) -> list[int]:
    """Three products: the first, one in its row, one in another row (the contract's seeds)."""
    first = tray.pixels[0]
    row = [i for i in range(1, len(tray.pixels)) if abs(tray.pixels[i, 1] - first[1]) < 20]
    other = next(i for i in range(1, len(tray.pixels)) if i not in row)
    return [0, row[0], other]


def _self_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


async def _drain_jobs(run: Run, robot_clients: list[httpx.AsyncClient], trays: list[Tray]) -> None:
    run.stop_at = time.monotonic() + 60.0
    waiting = {r.job_id for r in run.records.values() if r.job_id is not None}

    async def all_done() -> None:
        while waiting - set(run.completed):
            await asyncio.sleep(0.2)
        run.stop_at = 0.0

    await asyncio.gather(
        all_done(), *(robot(run, c, f"robot-{i}", trays) for i, c in enumerate(robot_clients))
    )


async def _check_labels(admin: httpx.AsyncClient, run: Run) -> int:
    """Labels lost, doubled or not where their labeller left them."""
    bad = 0
    for record in run.records.values():
        response = await admin.get(f"/api/scans/{record.scan_id}/labels")
        response.raise_for_status()
        stored = {label["id"]: label for label in response.json()}
        if len(stored) != len(record.labels) or set(stored) != set(record.labels):
            bad += len(set(stored) ^ set(record.labels)) or 1
            continue
        for label_id, (u, v, _) in record.labels.items():
            if abs(stored[label_id]["u"] - u) > 1e-6 or abs(stored[label_id]["v"] - v) > 1e-6:
                bad += 1
    return bad


async def _check_jobs(admin: httpx.AsyncClient, run: Run, robots: bool) -> int:
    """Jobs whose picks differ from the accepted labels, or (with robots) not completed exactly once."""
    bad = 0
    for record in run.records.values():
        if record.job_id is None:
            continue
        job = (await admin.get(f"/api/jobs/{record.job_id}")).json()
        picks = {p["label_id"] for p in job["picks"]}
        if picks != record.submitted_picks:
            bad += 1
        if robots and (job["status"] != "done" or run.completed.get(record.job_id) != 1):
            bad += 1
    return bad


# -- server CPU per request -----------------------------------------------------------------------


def micro(dep: Deployment, tray: Tray, count: int) -> list[tuple[str, float, float]]:
    """(request kind, server CPU ms per request, client-side wall ms per request), one client."""
    url = dep.urls[0]
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {ADMIN}"}) as admin:
        token = admin.post("/api/tokens", json={"name": "micro", "role": "labeller"}).json()
        robot_token = admin.post("/api/tokens", json={"name": "micro-r", "role": "robot"}).json()
    files = {"rgb": ("r.png", tray.rgb_png), "depth": ("d.png", tray.depth_png)}
    with httpx.Client(
        base_url=url, headers={"Authorization": f"Bearer {robot_token['token']}"}
    ) as robot_http:
        scan_id = robot_http.post("/api/scans", files=files, data={"meta": tray.meta}).json()["id"]
    seeds = [
        {"u": float(tray.pixels[i, 0]), "v": float(tray.pixels[i, 1]), "yaw": float(tray.yaws[i])}
        for i in _row_seeds(tray)
    ]
    best: dict[str, tuple[float, float]] = {}
    with httpx.Client(
        base_url=url, headers={"Authorization": f"Bearer {token['token']}"}, timeout=60
    ) as http:
        for _ in range(20):  # warm up: imports, caches, connection pool
            http.get(f"/api/scans/{scan_id}/labels").raise_for_status()
        ids: list[int] = []

        def timed(kind: str, n: int, one: Any) -> None:
            cpu, wall = dep.cpu_seconds(), time.perf_counter()
            for i in range(n):
                one(i)
            cpu_ms = 1000 * (dep.cpu_seconds() - cpu) / n
            wall_ms = 1000 * (time.perf_counter() - wall) / n
            if kind not in best or cpu_ms < best[kind][0]:
                best[kind] = (cpu_ms, wall_ms)

        def create(i: int) -> None:
            r = http.post(
                f"/api/scans/{scan_id}/labels",
                json={"kind": "pick", "u": 10 + i % 600, "v": 10 + i // 600, "yaw": 0.1},
            )
            r.raise_for_status()
            ids.append(r.json()["id"])

        for _ in range(MICRO_ROUNDS):  # the best round: the machine is shared
            ids.clear()
            timed("GET /api/health (no database)", 100, lambda i: http.get("/api/health").raise_for_status())  # fmt: skip
            timed("label create", count, create)
            timed("label patch", count, lambda i: http.patch(f"/api/labels/{ids[i]}", json={"u": 20.0 + i % 500}).raise_for_status())  # fmt: skip
            timed(f"list of {count} labels", 50, lambda i: http.get(f"/api/scans/{scan_id}/labels").raise_for_status())  # fmt: skip
            timed("label delete", count, lambda i: http.delete(f"/api/labels/{ids[i]}").raise_for_status())  # fmt: skip
            timed("grid suggest, 3 seeds (images decoded)", 10, lambda i: http.post(f"/api/scans/{scan_id}/grid/suggest", json={"seeds": seeds}).raise_for_status())  # fmt: skip
    return [(kind, cpu, wall) for kind, (cpu, wall) in best.items()]


# -- report ---------------------------------------------------------------------------------------


def _pct(values: list[float], q: float) -> str:
    return f"{1000 * float(np.percentile(values, q)):.0f}" if values else "-"


def outcome_rows(out: Outcome) -> list[str]:
    rows = []
    for kind in sorted(out.stats.latency):
        lat = out.stats.latency[kind]
        rows.append(
            f"| {out.deployment} | {out.mode} | {out.labellers}+{out.robots} | {kind} | {len(lat)} | "
            f"{_pct(lat, 50)} | {_pct(lat, 99)} | {out.stats.errors.get(kind, 0)} |"
        )
    return rows


def outcome_summary(out: Outcome) -> str:
    return (
        f"| {out.deployment} | {out.mode} | {out.labellers}+{out.robots} | {out.requests / out.seconds:.0f} | "
        f"{sum(out.stats.errors.values())} | {out.lost} | {out.job_problems} | {out.missing_events} | "
        f"{out.server_cpu:.1f} | {out.generator_cpu:.1f} | {out.seconds:.0f} | {out.load_average:.1f} |"
    )


def cpu_per_request(out: Outcome) -> str:
    """ms of CPU per request by component: the API processes, the load generator, PostgreSQL's
    parts; and the database's transactions per request."""
    n = max(out.requests, 1)
    parts = {"server": out.server_cpu, "load generator": out.generator_cpu}
    parts.update({f"pg {k}": v for k, v in sorted(out.postgres_cpu.items()) if abs(v) > 0.005})
    text_ = ", ".join(f"{k} {1000 * v / n:.2f}" for k, v in parts.items())
    if out.postgres_cpu:
        text_ += f"; pg total {1000 * sum(out.postgres_cpu.values()) / n:.2f}"
        text_ += f"; transactions/request {out.transactions / n:.2f}"
    return f"{out.deployment}, {out.mode}: CPU ms per request: {text_}"


def _run(main: Coroutine[Any, Any, Outcome]) -> Outcome:
    """asyncio.run, on uvloop when it is installed (the generator's own CPU is part of the budget)."""
    try:
        import uvloop
    except ImportError:
        return asyncio.run(main)
    return uvloop.run(main)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="short runs, fewer labellers")
    parser.add_argument("--only", default="micro,closed,paced", help="modes, comma-separated")
    parser.add_argument("--deployments", default="sqlite:1,postgresql:1,postgresql:2")
    parser.add_argument("--seconds", type=float, help="seconds per measured run")
    parser.add_argument(
        "--compute-workers",
        default="",
        help="grid worker processes per server (0: grid suggestions in the request's thread)",
    )
    args = parser.parse_args()
    global COMPUTE_WORKERS
    COMPUTE_WORKERS = args.compute_workers
    modes = args.only.split(",")
    closed_n, paced_n, robots = (8, 24, 2) if args.quick else (16, 64, 4)
    closed_s = args.seconds or (8.0 if args.quick else 30.0)
    paced_s = args.seconds or (20.0 if args.quick else 90.0)
    sys.path.insert(0, str(ROOT / "backend"))
    trays = render_trays(4)
    outcomes: list[Outcome] = []
    micro_rows: list[str] = []
    for spec in args.deployments.split(","):
        database, processes = spec.split(":")
        for mode in modes:
            if mode == "micro" and int(processes) != 1:
                continue
            with (
                tempfile.TemporaryDirectory(prefix="pickgrid-load-") as tmp,
                deployment(database, int(processes), Path(tmp)) as dep,
            ):
                if mode == "micro":
                    for kind, cpu, wall in micro(dep, trays[0], 100 if args.quick else 300):
                        micro_rows.append(f"| {dep.name} | {kind} | {cpu:.2f} | {wall:.2f} |")
                        print(micro_rows[-1], flush=True)
                    continue
                n, s = (closed_n, closed_s) if mode == "closed" else (paced_n, paced_s)
                out = _run(measure(dep, trays, mode, n, robots if mode == "paced" else 0, s))
                outcomes.append(out)
                print(outcome_summary(out), flush=True)
                print(cpu_per_request(out), flush=True)
                for sample in out.stats.error_samples[:5]:
                    print("   error:", sample, flush=True)
    print()
    if micro_rows:
        print(f"Server CPU per request (one client, sequential, best of {MICRO_ROUNDS}):\n")
        print("| deployment | request | server CPU ms | wall ms |\n|---|---|---|---|")
        print("\n".join(micro_rows) + "\n")
    if outcomes:
        print(
            "| deployment | mode | labellers+robots | req/s | errors | labels lost | job problems | "
            "events missing | server CPU s | load-gen CPU s | seconds | load avg |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|"
        )
        print("\n".join(outcome_summary(o) for o in outcomes) + "\n")
        print("\n".join(cpu_per_request(o) for o in outcomes) + "\n")
        print(
            "| deployment | mode | labellers+robots | request | count | p50 ms | p99 ms | errors |"
        )
        print("|---|---|---|---|---|---|---|---|")
        print("\n".join(row for o in outcomes for row in outcome_rows(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
