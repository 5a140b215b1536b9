"""The worker subsystem's errors (drawn in `pickgrid.worker`)."""

from __future__ import annotations


class WorkerError(RuntimeError):
    """Anything that stops the worker from carrying out a job."""


class ServerError(WorkerError):
    """The server refused a request or could not be reached; `status` is None when unreachable."""

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


class LeaseLost(ServerError):
    """409 from heartbeat or complete: another worker may now hold the job."""


class JobError(WorkerError):
    """A pick or place in the job cannot be carried out as given (no finite position, a bad yaw)."""


class ArmError(WorkerError):
    """The arm reported an error, refused a motion, or a call timed out.

    code : the SDK's return code (None for a timeout); controller_error : the controller's error code.
    """

    def __init__(self, message: str, code: int | None = None, controller_error: int = 0) -> None:
        super().__init__(message)
        self.code = code
        self.controller_error = controller_error


class CameraError(WorkerError):
    """A capture failed, came back malformed, or timed out."""


class CallTimeout(WorkerError):
    """A vendor SDK call did not return within its timeout."""
