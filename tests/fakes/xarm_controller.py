"""A fake xArm controller that speaks the SDK's wire protocol on loopback.

The real `xarm.wrapper.XArmAPI` connects to it unchanged: the control socket on TCP 502 (private
Modbus-TCP frames: transaction id u16, protocol id u16, length u16, register u8, parameters; replies
add a status byte after the register; floats fp32 little-endian) and the rich report socket on TCP
30002 (a big-endian u32 length, then the fields), which this fake pushes every `REPORT_PERIOD`.

Each fake binds its own random 127.x.y.z address, so the SDK's real port numbers are used and
parallel tests never collide (binding 502 needs root; tests run as root here).

The fake keeps a TCP pose (mm, radians), a state machine (1 moving, 2 idle, 4 stopped), error and
warning codes, motion enable, mode, the tool digital outputs and the vacuum sensor input. Linear
moves are interpolated in a thread at the commanded speed (times `time_scale`). An optional `world`
object (the simulated cell) is told when the vacuum switches and decides whether the cup sealed.
Errors can be injected (`fail_next_move`) to test the worker's error path.
"""

from __future__ import annotations

import contextlib
import logging
import math
import random
import socket
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

logger = logging.getLogger(__name__)

CONTROL_PORT = 502  # the SDK's XCONF.SocketConf.TCP_CONTROL_PORT
REPORT_RICH_PORT = 30002  # XCONF.SocketConf.TCP_REPORT_RICH_PORT
REPORT_PERIOD = 0.05  # seconds between pushed reports
RICH_REPORT_SIZE = 245  # bytes, the smallest rich report the SDK accepts without guessing
DIGITAL_IN = 0x0A14  # XCONF.ServoConf.DIGITAL_IN, tool digital inputs
DIGITAL_OUT = 0x0A15  # XCONF.ServoConf.DIGITAL_OUT, tool digital outputs
DIGITAL_OUT_READBACK = 0x0A18  # the register get_tgpio_output_digital reads
FEEDBACK_MOTION_FINISH = 2  # XCONF.FeedbackType.MOTION_FINISH
COLLISION_ERROR = 31  # controller error code: collision caused abnormal current

STATE_MOVING, STATE_IDLE, STATE_PAUSED, STATE_STOPPED = 1, 2, 3, 4

# (mask bit, value bit) of each tool output in the DIGITAL_OUT write, as the SDK encodes them.
TOOL_OUTPUT_BITS = (
    (0x0100, 0x0001),
    (0x0200, 0x0002),
    (0x1000, 0x0010),
    (0x0400, 0x0004),
    (0x0800, 0x0008),
)


def _random_loopback() -> str:
    return f"127.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(2, 254)}"


def pose_to_matrix(pose: list[float]) -> np.ndarray:
    """(4, 4) metres from an xArm pose [x, y, z (mm), roll, pitch, yaw (rad)], R = Rz Ry Rx."""
    x, y, z, roll, pitch, yaw = pose
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = np.array([x, y, z]) / 1000.0
    return T


@dataclass
class Motion:
    start: list[float]
    target: list[float]
    t0: float
    duration: float
    trans_id: int | None = None  # set when the client asked for a motion-finish feedback frame
    prot_id: int = 2


@dataclass
class ControllerState:
    pose: list[float] = field(
        default_factory=lambda: [300.0, 0.0, 400.0, math.pi, 0.0, 0.0]
    )  # mm, rad
    angles: list[float] = field(default_factory=lambda: [0.0] * 7)  # rad
    state: int = STATE_STOPPED
    mode: int = 0
    enabled: bool = False
    error: int = 0
    warn: int = 0
    cmd_num: int = 0
    feedback_type: int = 0
    tool_outputs: list[int] = field(default_factory=lambda: [0] * 5)
    sealed: bool = False  # the vacuum sensor (tool input 0)


class FakeXArmController:
    """A loopback xArm controller. Use as a context manager; `host` is the address to give XArmAPI.

    world : optional object with ``suction(on: bool, T_world_gripper: (4, 4) metres) -> bool``;
        called when the vacuum switches, its answer (on and sealed) drives the vacuum sensor.
        Without it the sensor follows the output.
    time_scale : motion durations are multiplied by this (1.0 = real speed).
    """

    def __init__(
        self,
        *,
        version: str = "6,6,XI1304,AC1300,v2.3.0",
        world: object | None = None,
        time_scale: float = 0.2,
        host: str | None = None,
    ) -> None:
        self.version = version
        self.world = world
        self.time_scale = time_scale
        self.host = (
            host
            or f"127.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(2, 254)}"
        )
        self.s = ControllerState()
        self.lock = threading.RLock()
        self.commands: list[tuple[int, bytes]] = []  # (register, parameters) of every request
        self.moves: list[list[float]] = []  # every commanded target pose, mm / rad
        self._motion: Motion | None = None
        self._fail_next_move: int | None = None
        self._trans_id, self._prot_id = 0, 2
        self.muted = threading.Event()  # set: control requests are read but never answered
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._servers: list[socket.socket] = []
        self._clients: list[socket.socket] = []
        self._handlers: dict[int, Callable[[bytes], bytes]] = {
            1: self._get_version,
            11: self._motion_enable,
            12: self._set_state,
            13: lambda p: bytes([self.s.state]),
            14: lambda p: struct.pack(">H", self.s.cmd_num),
            15: lambda p: bytes([self.s.error, self.s.warn]),
            16: self._clean_error,
            17: self._clean_warn,
            19: self._set_mode,
            21: self._move_line,
            41: lambda p: struct.pack("<6f", *self.s.pose),
            42: lambda p: struct.pack("<7f", *self.s.angles),
            127: self._tgpio_write,
            128: self._tgpio_read,
            254: self._set_feedback_type,
        }

    # -- lifecycle -------------------------------------------------------------------------------

    def __enter__(self) -> FakeXArmController:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        servers = self._bind()
        for server, serve in zip(servers, (self._serve_control, self._serve_report), strict=True):
            server.settimeout(0.2)
            self._servers.append(server)
            self._spawn(self._accept_loop, server, serve)
        self._spawn(self._motion_loop)

    def _bind(self, attempts: int = 20) -> list[socket.socket]:
        """Both listening sockets on `host`; another random loopback address if one is taken."""
        for _ in range(attempts):
            try:
                control = socket.create_server((self.host, CONTROL_PORT))
            except OSError:
                self.host = _random_loopback()
                continue
            try:
                return [control, socket.create_server((self.host, REPORT_RICH_PORT))]
            except OSError:
                control.close()
                self.host = _random_loopback()
        raise OSError(f"no free loopback address for ports {CONTROL_PORT} and {REPORT_RICH_PORT}")

    def stop(self) -> None:
        self._stop.set()
        for sock in self._servers + self._clients:
            with contextlib.suppress(OSError):
                sock.close()
        for thread in self._threads:
            thread.join(timeout=2.0)

    def _spawn(self, target: Callable[..., None], *args: object) -> None:
        thread = threading.Thread(
            target=target, args=args, daemon=True, name=f"fake-xarm-{target.__name__}"
        )
        self._threads.append(thread)
        thread.start()

    # -- test controls ---------------------------------------------------------------------------

    def fail_next_move(self, error_code: int = COLLISION_ERROR) -> None:
        """The next linear move stops the arm with `error_code` (e.g. a collision)."""
        with self.lock:
            self._fail_next_move = error_code

    def raise_error(self, error_code: int) -> None:
        """Stop the arm now with a controller error, as a protective stop would."""
        with self.lock:
            self.s.error = error_code
            self._halt()

    def registers_seen(self) -> set[int]:
        with self.lock:
            return {reg for reg, _ in self.commands}

    @property
    def T_world_gripper(self) -> np.ndarray:
        with self.lock:
            return pose_to_matrix(self.s.pose)

    # -- sockets ---------------------------------------------------------------------------------

    def _accept_loop(self, server: socket.socket, serve: Callable[[socket.socket], None]) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conn.settimeout(0.2)
            self._clients.append(conn)
            self._spawn(serve, conn)

    def _serve_control(self, conn: socket.socket) -> None:
        buffer = b""
        while not self._stop.is_set():
            try:
                data = conn.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return
            buffer += data
            while len(buffer) >= 6:
                length = struct.unpack(">H", buffer[4:6])[0] + 6
                if len(buffer) < length:
                    break
                frame, buffer = buffer[:length], buffer[length:]
                reply = None if self.muted.is_set() else self._handle_frame(frame)
                if reply is not None and not self._send(conn, reply):
                    return

    def _serve_report(self, conn: socket.socket) -> None:
        while not self._stop.wait(REPORT_PERIOD):
            if not self._send(conn, self.rich_report()):
                return

    def _send(self, conn: socket.socket, data: bytes) -> bool:
        try:
            conn.sendall(data)
            return True
        except OSError:
            return False

    # -- the control protocol ------------------------------------------------------------------

    def _handle_frame(self, frame: bytes) -> bytes | None:
        trans_id, prot_id, _ = struct.unpack(">HHH", frame[:6])
        register, params = frame[6], frame[7:]
        if prot_id not in (2, 3):  # the SDK's optional heartbeat frames (protocol 1) get no answer
            return None
        with self.lock:
            self.commands.append((register, params))
            handler = self._handlers.get(register)
            if handler is None:
                logger.debug(
                    "fake xArm: register %d not modelled, answering with no data", register
                )
                payload = b""
            else:
                self._trans_id, self._prot_id = trans_id, prot_id
                try:
                    payload = handler(params)
                except Exception:  # a broken world or frame must not kill the controller thread
                    logger.exception("fake xArm: register %d failed", register)
                    body = bytes([register, self._status_byte() | 0x08])  # 0x08: result invalid
                    return struct.pack(">HHH", trans_id, prot_id, len(body)) + body
            status = self._status_byte()
        body = bytes([register, status]) + payload
        return struct.pack(">HHH", trans_id, prot_id, len(body)) + body

    def _status_byte(self) -> int:
        status = 0
        if self.s.error:
            status |= 0x40
        elif self.s.warn:
            status |= 0x20
        if self.s.state >= STATE_STOPPED or not self.s.enabled:
            status |= 0x10  # not ready to move
        return status

    def _get_version(self, params: bytes) -> bytes:
        return self.version.encode().ljust(40, b"\0")[:40]

    def _motion_enable(self, params: bytes) -> bytes:
        self.s.enabled = bool(params[1]) if len(params) > 1 else True
        if not self.s.enabled:
            self._halt()
        return b""

    def _set_state(self, params: bytes) -> bytes:
        requested = params[0] if params else 0
        if requested == 0 and self.s.enabled and not self.s.error:
            self.s.state = STATE_MOVING if self._motion else STATE_IDLE
        elif requested == STATE_PAUSED and self._motion:
            self.s.state = STATE_PAUSED
        elif requested == STATE_STOPPED:
            self._halt()
        return b""

    def _clean_error(self, params: bytes) -> bytes:
        self.s.error = 0
        return b""

    def _clean_warn(self, params: bytes) -> bytes:
        self.s.warn = 0
        return b""

    def _set_mode(self, params: bytes) -> bytes:
        self.s.mode = params[0] if params else 0
        return b""

    def _set_feedback_type(self, params: bytes) -> bytes:
        self.s.feedback_type = params[0] if params else 0
        return b""

    def _move_line(self, params: bytes) -> bytes:
        n_floats = 10 if len(params) >= 43 else 9
        values = list(struct.unpack(f"<{n_floats}f", params[: 4 * n_floats]))
        target, speed = values[:6], max(values[6], 0.1)
        if self.s.error or not self.s.enabled or self.s.state >= STATE_STOPPED:
            return bytes(3)
        if self._fail_next_move is not None:
            self.s.error, self._fail_next_move = self._fail_next_move, None
            self._halt()
            return bytes(3)
        target = [self.s.pose[i] if not math.isfinite(v) else v for i, v in enumerate(target)]
        self.moves.append(target)
        distance = math.dist(self.s.pose[:3], target[:3])
        turn = abs(math.remainder(target[5] - self.s.pose[5], 2 * math.pi))
        duration = max(distance / speed, turn / math.radians(180.0)) * self.time_scale
        wants_feedback = bool(self.s.feedback_type & FEEDBACK_MOTION_FINISH)
        self._motion = Motion(
            list(self.s.pose),
            target,
            time.monotonic(),
            max(duration, 0.02),
            trans_id=self._trans_id if wants_feedback else None,
            prot_id=self._prot_id,
        )
        self.s.state = STATE_MOVING
        self.s.cmd_num = 1
        return bytes(3)

    def _tgpio_write(self, params: bytes) -> bytes:
        address = struct.unpack(">H", params[1:3])[0]
        value = int(round(struct.unpack("<f", params[3:7])[0]))
        if address == DIGITAL_OUT:
            for i, (mask, bit) in enumerate(TOOL_OUTPUT_BITS):
                if value & mask:
                    self.s.tool_outputs[i] = int(bool(value & bit))
            self._update_vacuum()
        return b""

    def _tgpio_read(self, params: bytes) -> bytes:
        address = struct.unpack(">H", params[1:3])[0]
        value = 0
        if address == DIGITAL_IN:
            value = int(self.s.sealed)
        elif address == DIGITAL_OUT_READBACK:
            out = self.s.tool_outputs
            value = out[0] | out[1] << 1 | out[3] << 2 | out[4] << 3 | out[2] << 4
        return struct.pack(">i", value)

    def _update_vacuum(self) -> None:
        on = self.s.tool_outputs[0] == 1 and self.s.tool_outputs[1] == 0
        sealed = on
        if self.world is not None:
            sealed = bool(self.world.suction(on, pose_to_matrix(self.s.pose))) and on
        self.s.sealed = sealed

    # -- motion and reports ----------------------------------------------------------------------

    def _halt(self) -> None:
        self._motion = None
        self.s.state = STATE_STOPPED
        self.s.cmd_num = 0

    def _motion_loop(self) -> None:
        while not self._stop.wait(0.01):
            finished: Motion | None = None
            with self.lock:
                motion = self._motion
                if motion is None or self.s.state != STATE_MOVING:
                    continue
                f = min((time.monotonic() - motion.t0) / motion.duration, 1.0)
                self.s.pose = [
                    a + f * (b - a)
                    for a, b in zip(motion.start[:5], motion.target[:5], strict=True)
                ] + [
                    motion.start[5]
                    + f * math.remainder(motion.target[5] - motion.start[5], 2 * math.pi)
                ]
                if f >= 1.0:
                    self.s.pose = list(motion.target)
                    self._motion, self.s.state, self.s.cmd_num = None, STATE_IDLE, 0
                    finished = motion
            if finished is not None and finished.trans_id is not None:
                self._push_feedback(finished)

    def _push_feedback(self, motion: Motion) -> None:
        """A motion-finish feedback frame (unit id 0xFF) on every control connection."""
        body = bytes(
            [0xFF, self._status_byte(), FEEDBACK_MOTION_FINISH, 0, 0, 0, 0]
        )  # [12] = code 0
        frame = struct.pack(">HHH", motion.trans_id, motion.prot_id, len(body)) + body
        for conn in list(self._clients):
            with contextlib.suppress(OSError):
                if conn.getsockname()[1] == CONTROL_PORT:
                    conn.sendall(frame)

    def rich_report(self) -> bytes:
        """One rich report (port 30002 layout, `RICH_REPORT_SIZE` bytes)."""
        with self.lock:
            s = self.s
            data = bytearray(RICH_REPORT_SIZE)
            struct.pack_into(">I", data, 0, RICH_REPORT_SIZE)
            data[4] = (s.state & 0x0F) | (s.mode << 4)
            struct.pack_into(">H", data, 5, s.cmd_num)
            struct.pack_into("<7f", data, 7, *s.angles)
            struct.pack_into("<6f", data, 35, *s.pose)
            motors = 0xFF if s.enabled else 0x00
            data[87:91] = bytes([motors, motors, s.error, s.warn])
            data[131:133] = bytes([3, 3])  # collision and teach sensitivity, 0..5
            struct.pack_into("<3f", data, 133, 0.0, 0.0, -1.0)  # gravity direction
            data[145:151] = bytes([6, 6, 0, 0, 0, 0])  # arm type xArm6, 6 axes
            struct.pack_into(
                "<5f", data, 181, 1000.0, 1.0, 50000.0, 0.1, 1000.0
            )  # TCP jerk, acc, speed
            struct.pack_into(
                "<5f", data, 201, 20.0, 0.01, 20.0, 0.0001, 4.0
            )  # joint jerk, acc, speed
            struct.pack_into("<2f", data, 221, 2.3, 2.7)  # rotation jerk, acc
            return bytes(data)
