"""The UFACTORY xArm through the real `xarm-python-sdk` (`xarm.wrapper.XArmAPI`).

The SDK speaks millimetres; this driver speaks metres and radians (the API is opened with
`is_radian=True`). Every SDK call runs under a `Deadline`, so a controller that stops answering
turns into an ArmError instead of a hung worker. `forbid_uds=True` keeps the SDK from ever using a
stale Unix socket left by a controller on this machine.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import numpy as np

from pickgrid.worker.arm import ArmStatus
from pickgrid.worker.arm.poses import pose_from_xarm, xarm_from_pose
from pickgrid.worker.errors import ArmError, CallTimeout
from pickgrid.worker.timeouts import Deadline

logger = logging.getLogger(__name__)

CONNECT_TIMEOUT = 20.0  # seconds; the SDK retries its version query for up to ~10 s
CALL_TIMEOUT = 5.0  # seconds for any non-motion SDK call
DISCONNECT_TIMEOUT = 5.0  # seconds for disconnect, which joins the SDK's socket threads
MOTION_TIMEOUT = 30.0  # seconds the SDK waits for one linear move to finish
VACUUM_TIMEOUT = 3.0  # seconds the SDK waits for the suction sensor to report a seal
DEFAULT_SPEED = 0.15  # m/s, TCP speed of linear moves
DEFAULT_ACCELERATION = 1.0  # m/s^2
SUCTION_CUP_TIMEOUT_CODE = 41  # xarm.x3.code.APIState.SUCTION_CUP_TOUT: no seal within the wait
STOPPED_STATES = (4, 5)  # controller states: 4 stopped, 5 not initialised


def describe_error(code: int) -> str:
    """'31 (Collision Caused Abnormal Current)': the controller error code with the SDK's title."""
    if not code:
        return "0"
    try:
        from xarm.core.config.x_code import ControllerErrorCodeMap

        title = ControllerErrorCodeMap.get(int(code), {}).get("en", {}).get("title")
    except (ImportError, AttributeError):
        title = None
    return f"{code} ({title})" if title else str(code)


class XArm:
    """An xArm at `ip` with a vacuum gripper on the tool I/O (`hardware_version` 1 = plug-in)."""

    def __init__(
        self,
        ip: str,
        *,
        speed: float = DEFAULT_SPEED,
        motion_timeout: float = MOTION_TIMEOUT,
        call_timeout: float = CALL_TIMEOUT,
        hardware_version: int = 1,
        api_factory: Callable[..., Any] | None = None,
    ) -> None:
        self.ip = ip
        self.speed = float(speed)
        self.motion_timeout = float(motion_timeout)
        self.call_timeout = float(call_timeout)
        self.hardware_version = hardware_version
        self._deadline = Deadline(f"xarm@{ip}")
        self._api = self._connect(api_factory)
        self._enable()

    # -- plumbing --------------------------------------------------------------------------------

    def _connect(self, api_factory: Callable[..., Any] | None) -> Any:
        if api_factory is None:
            from xarm.wrapper import XArmAPI

            api_factory = XArmAPI
        try:
            api = self._deadline.call(
                api_factory,
                self.ip,
                is_radian=True,
                forbid_uds=True,
                timeout=CONNECT_TIMEOUT,
                what="connect",
            )
        except CallTimeout as exc:
            raise ArmError(str(exc)) from exc
        except Exception as exc:  # the SDK raises bare Exception when the socket will not open
            raise ArmError(f"xArm at {self.ip}: cannot connect: {exc}") from exc
        if not api.connected:
            raise ArmError(f"xArm at {self.ip}: not connected after connect()")
        logger.info(
            "xArm connected", extra={"arm_ip": self.ip, "version": getattr(api, "version", None)}
        )
        return api

    def _call(
        self,
        what: str,
        fn: Callable[..., Any],
        *args: Any,
        timeout: float | None = None,
        **kwargs: Any,
    ) -> Any:
        try:
            return self._deadline.call(
                fn, *args, timeout=timeout or self.call_timeout, what=what, **kwargs
            )
        except CallTimeout as exc:
            raise ArmError(str(exc)) from exc

    def _check(self, what: str, code: int) -> None:
        if code == 0:
            return
        status = self.status()
        raise ArmError(
            f"xArm {what} failed: SDK code {code}, controller error {describe_error(status.error)}",
            code=code,
            controller_error=status.error,
        )

    def _enable(self) -> None:
        self._check("motion_enable", self._call("motion_enable", self._api.motion_enable, True))
        self._check("set_mode", self._call("set_mode", self._api.set_mode, 0))
        self._check("set_state", self._call("set_state", self._api.set_state, 0))

    # -- the Arm protocol ------------------------------------------------------------------------

    def move_to(self, T_world_gripper: np.ndarray, speed: float | None = None) -> None:
        x, y, z, roll, pitch, yaw = xarm_from_pose(T_world_gripper)
        mm_per_s = 1000.0 * (speed or self.speed)
        set_position = self._api.set_position

        def move() -> int:
            return set_position(
                x,
                y,
                z,
                roll,
                pitch,
                yaw,
                speed=mm_per_s,
                mvacc=1000.0 * DEFAULT_ACCELERATION,
                is_radian=True,
                wait=True,
                timeout=self.motion_timeout,
            )

        code = self._call("set_position", move, timeout=self.motion_timeout + self.call_timeout)
        self._check("set_position", code)

    def vacuum(self, on: bool) -> bool:
        set_vacuum = self._api.set_vacuum_gripper

        def switch() -> int:
            return set_vacuum(
                bool(on), wait=True, timeout=VACUUM_TIMEOUT, hardware_version=self.hardware_version
            )

        code = self._call("set_vacuum_gripper", switch, timeout=VACUUM_TIMEOUT + self.call_timeout)
        if code == SUCTION_CUP_TIMEOUT_CODE:
            logger.info(
                "vacuum: sensor did not confirm %s",
                "a seal" if on else "the release",
                extra={"arm_ip": self.ip},
            )
            return False
        self._check("set_vacuum_gripper", code)
        return bool(on)

    def pose(self) -> np.ndarray:
        code, pose = self._call("get_position", self._api.get_position, is_radian=True)
        if code != 0:
            raise ArmError(f"xArm get_position failed: SDK code {code}", code=code)
        return pose_from_xarm(pose)

    def status(self) -> ArmStatus:
        code, codes = self._call("get_err_warn_code", self._api.get_err_warn_code)
        state_code, state = self._call("get_state", self._api.get_state)
        if code != 0 or state_code != 0:
            raise ArmError(
                f"xArm status query failed: SDK codes {code}, {state_code}", code=code or state_code
            )
        return ArmStatus(
            error=int(codes[0]), warning=int(codes[1]), stopped=int(state) in STOPPED_STATES
        )

    def clear_error(self) -> None:
        self._call("clean_error", self._api.clean_error)
        self._call("clean_warn", self._api.clean_warn)
        self._enable()
        status = self.status()
        if not status.ok:
            raise ArmError(
                f"xArm error {status.error} did not clear", controller_error=status.error
            )
        logger.info("xArm error cleared", extra={"arm_ip": self.ip})

    def stop(self) -> None:
        self._call("emergency_stop", self._api.emergency_stop, timeout=self.call_timeout + 3.0)

    def close(self) -> None:
        """Disconnect; never raises (the SDK joins its threads, which can outlast a dead link)."""
        try:
            self._call("disconnect", self._api.disconnect, timeout=DISCONNECT_TIMEOUT)
        except ArmError as exc:
            logger.warning("xArm disconnect: %s", exc, extra={"arm_ip": self.ip})
        finally:
            self._deadline.close()
