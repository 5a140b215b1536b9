"""The robot worker: claims jobs over HTTP, drives an arm and cameras, reports outcomes.

One concept per module: `client` (the server's robot endpoints), `jobs` (the typed job it claims,
the contract's `Job`), `heartbeat` (the lease),
`picking` (one pick-and-place), `loop` (claim, work, report), `main` (`run_worker`, signals),
`demo` (the simulated cell feeding the queue), `arm/` and `camera/` (drivers behind small protocols),
`timeouts` (a deadline around every vendor SDK call).

Errors::

    WorkerError (RuntimeError)
      ServerError        the server refused a request (status) or could not be reached (status None)
        LeaseLost        409: another worker may hold the job now
      JobError           a pick or place in the job is malformed (checked before the arm moves)
      ArmError           the arm reported an error, refused a motion, or a call timed out
      CameraError        a capture failed, came back malformed, or timed out
      CallTimeout        a vendor SDK call did not return in time (drivers turn it into the two above)
"""

from pickgrid.worker.errors import (
    ArmError,
    CallTimeout,
    CameraError,
    JobError,
    LeaseLost,
    ServerError,
    WorkerError,
)

__all__ = [
    "ArmError",
    "CallTimeout",
    "CameraError",
    "JobError",
    "LeaseLost",
    "ServerError",
    "WorkerError",
]
