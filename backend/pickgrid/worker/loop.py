"""The job loop: claim under a lease, work the picks with a heartbeat running, report, repeat.

Stopping (SIGTERM sets `stop_event`): the current pick is finished - a product is never left hanging
in the gripper - then the job is reported and the loop exits. Picks not yet started are reported
with ``attempted: false``; a job stopped before its first pick is handed back (`fail`, retry=True).

Arm errors: the pick in progress is reported with the error, the remaining picks as not attempted,
and the job is completed with those per-label results. The controller error is then cleared only
when it is one of `RECOVERABLE_ERRORS` (collisions, limits - the arm is stopped and intact); any other
error leaves the arm alone and the worker claims no more jobs until someone clears it.

An arm error while a product is in the gripper: a product is never dropped. If the arm may move again
(no controller error, or a recoverable one, cleared), the product is put back where it was picked
and the label reported with ``label_state: "returned"``. Otherwise the vacuum stays on, the job is
failed (no retry) with the label and its state (``held``) in the error, and the server halts this
worker: it claims nothing until an operator has taken the product and cleared the halt through the
API (`POST /api/workers/{name}/clear`); then the worker switches the vacuum off and carries on.

A lost lease (409 on heartbeat) stops the job after the current pick without reporting: another
worker may own it now.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pickgrid import contract
from pickgrid.worker.client import JobClient
from pickgrid.worker.errors import ArmError, JobError, LeaseLost, ServerError
from pickgrid.worker.heartbeat import Heartbeat
from pickgrid.worker.jobs import InvalidTarget, Job, Place, Target
from pickgrid.worker.picking import PickRunner
from pickgrid.worker.robot import Robot

logger = logging.getLogger(__name__)

POLL_INTERVAL = 2.0  # seconds between claims while the queue is empty
LEASE_SECONDS = 30.0  # seconds a claim or heartbeat holds the job
REPORT_RETRIES = 3  # attempts at complete/fail when the server is unreachable
REPORT_BACKOFF = 1.0  # seconds before the first retry, doubling
# Controller errors after which the arm is stopped but intact and may be re-enabled by software:
# 22 self-collision, 23 joint angle limit, 24 speed limit, 31 collision (abnormal current),
# 35 safety boundary, 38 abnormal joint angle.
RECOVERABLE_ERRORS = frozenset({22, 23, 24, 31, 35, 38})


@dataclass(frozen=True)
class WorkerConfig:
    worker_name: str = "robot-1"
    poll_interval: float = POLL_INTERVAL  # seconds
    lease_seconds: float = LEASE_SECONDS  # seconds
    heartbeat_interval: float | None = None  # seconds; None = a third of the lease
    once: bool = False  # stop after one job (or one empty poll)
    auto_clear: bool = True  # clear RECOVERABLE_ERRORS without an operator


class Worker:
    """Claims and carries out jobs until `stop_event` is set.

    on_job_done : optional callback(job, results) after each reported job (the demo refills its tray).
    on_job_start : optional callback(job) before the first pick (the demo brings the job's tray in).
    """

    def __init__(
        self,
        client: JobClient,
        robot: Robot,
        config: WorkerConfig | None = None,
        stop_event: threading.Event | None = None,
        on_job_done: Callable[[Job, list[dict[str, Any]]], None] | None = None,
        on_job_start: Callable[[Job], None] | None = None,
    ) -> None:
        self.client = client
        self.robot = robot
        self.config = config or WorkerConfig()
        self.stop_event = stop_event or threading.Event()
        self.on_job_done = on_job_done
        self.on_job_start = on_job_start
        self.runner = PickRunner(robot, client)
        self.jobs_done = 0
        self.arm_blocked = False  # an arm error that software must not clear
        self.halted: str | None = None  # a product held after an arm error; cleared by an operator

    # -- the loop ----------------------------------------------------------------------------------

    def run(self) -> int:
        """Work until stopped (or after one poll with `once`); returns the number of jobs reported."""
        logger.info("worker started", extra={"worker": self.config.worker_name})
        self._settle_arm()
        while not self.stop_event.is_set():
            claimed = self.run_once()
            if self.config.once:
                break
            if not claimed:
                self.stop_event.wait(self.config.poll_interval)
        logger.info(
            "worker stopped", extra={"worker": self.config.worker_name, "jobs": self.jobs_done}
        )
        return self.jobs_done

    def run_once(self) -> bool:
        """Claim and work one job; False when there was none (or the arm or server is unavailable)."""
        if self.halted and not self._halt_cleared():
            return False
        if self.arm_blocked and not self._arm_recovered():
            return False
        try:
            job = self.client.claim(self.config.worker_name, self.config.lease_seconds)
        except ServerError as exc:
            logger.warning("claim failed: %s", exc, extra={"worker": self.config.worker_name})
            return False
        if job is None:
            return False
        self.process(job)
        return True

    # -- one job -------------------------------------------------------------------------------------

    def process(self, job: Job) -> list[dict[str, Any]] | None:
        """Work every pick of `job` and report; returns the results (None when nothing was reported)."""
        log = {
            "job_id": job.id,
            "worker": self.config.worker_name,
            "attempts": job.attempts,
        }
        picks = list(job.picks)
        logger.info("job claimed", extra={**log, "picks": len(picks)})
        if self.on_job_start is not None:
            self.on_job_start(job)
        results: list[dict[str, Any]] = []
        arm_error: ArmError | None = None
        halted = "worker stopped"  # why picks not reached are not attempted
        with Heartbeat(
            self.client,
            job.id,
            self.config.worker_name,
            self.config.lease_seconds,
            self.config.heartbeat_interval,
        ) as beat:
            for k, pick in enumerate(picks):
                if self.stop_event.is_set() or beat.lost.is_set():
                    break
                outcome = self._pick(job, pick, k, log)
                results.append(outcome)
                failure = outcome.pop("failure", None)
                if isinstance(failure, ArmError):
                    arm_error, halted = failure, f"arm error: {failure}"
                    break
                if failure is not None:  # an unexpected error: do not keep moving
                    halted = f"worker error: {failure!r}"
                    break
            if beat.lost.is_set():
                logger.error("job abandoned: lease lost", extra=log)
                return None
            held = next((r for r in results if r.get("label_state") == "held"), None)
            if held is not None:
                self._report_held(job, results, held, log)
                return None
            reported = self._report(job, picks, results, halted, log)
        if arm_error is not None:
            self._settle_arm(arm_error)
        if reported is not None and self.on_job_done is not None and not self.stop_event.is_set():
            self.on_job_done(job, reported)
        return reported

    def _pick(self, job: Job, pick: Target, k: int, log: dict[str, Any]) -> dict[str, Any]:
        """One pick's result; `failure` carries an ArmError or an unexpected exception out."""
        label = {**log, "label_id": pick.label_id}
        try:
            if isinstance(pick, InvalidTarget):
                raise JobError(pick.error)
            return self.runner.run(job, pick, self._place_for(job, k))
        except JobError as exc:
            logger.error("invalid pick: %s", exc, extra=label)
            return _not_attempted(pick, f"invalid: {exc}")
        except ArmError as exc:
            logger.error(
                "arm error: %s", exc, extra={**label, "controller_error": exc.controller_error}
            )
            result = {**_arm_error_result(pick, exc), "failure": exc}
            if self.runner.holding and not isinstance(pick, InvalidTarget):
                result.update(self._secure_held_product(pick, exc, label))
            return result
        except Exception as exc:  # a bug must not kill the worker with the job unreported
            logger.exception("unexpected error during a pick", extra=label)
            result = _arm_error_result(pick, ArmError(f"worker error: {exc!r}"))
            return {**result, "error": f"worker error: {exc!r}", "arm_error": None, "failure": exc}

    def _place_for(self, job: Job, k: int) -> Place:
        if job.places:
            place = job.places[k % len(job.places)]
            if isinstance(place, InvalidTarget):
                raise JobError(place.error)
            return Place(place.position, place.yaw)
        if self.robot.place_position is None:
            raise JobError("the job has no place labels and this cell has no configured place pose")
        return Place(np.asarray(self.robot.place_position).tolist(), self.robot.place_yaw)

    def _report(
        self,
        job: Job,
        picks: list[Target],
        results: list[dict[str, Any]],
        reason: str,
        log: dict[str, Any],
    ) -> list[dict[str, Any]] | None:
        done = {r["label_id"] for r in results}
        rest = [_not_attempted(p, reason) for p in picks if p.label_id not in done]
        if not results and picks:  # stopped before the first pick: let another worker have it
            self._send(lambda: self.client.fail(job.id, self.config.worker_name, reason, True), log)
            logger.info("job handed back before its first pick", extra=log)
            return None
        full = results + rest
        if (
            self._send(lambda: self.client.complete(job.id, self.config.worker_name, full), log)
            is None
        ):
            return None
        self.jobs_done += 1
        ok = sum(bool(r["success"]) for r in full)
        logger.info("job reported", extra={**log, "succeeded": ok, "picks": len(full)})
        return full

    def _send(self, request: Callable[[], Any], log: dict[str, Any]) -> Any:
        delay = REPORT_BACKOFF
        for attempt in range(REPORT_RETRIES):
            try:
                return request()
            except LeaseLost as exc:
                logger.error("report refused, lease lost: %s", exc, extra=log)
                return None
            except ServerError as exc:
                if exc.status is not None and exc.status < 500:
                    logger.error("report refused: %s", exc, extra=log)
                    return None
                logger.warning("report failed (attempt %d): %s", attempt + 1, exc, extra=log)
                time.sleep(delay)
                delay *= 2
        return None

    # -- arm errors ------------------------------------------------------------------------------------

    def _secure_held_product(
        self, pick: contract.JobTarget, error: ArmError, log: dict[str, Any]
    ) -> dict[str, Any]:
        """Put a held product back at its pick point if the arm may move, else keep holding it."""
        if self._may_move_after(error):
            try:
                self.runner.put_back(pick)
                logger.warning("held product put back at its pick point", extra=log)
                return {
                    "label_state": "returned",
                    "error": f"arm error: {error}; the product was put back at its pick point",
                }
            except ArmError as again:
                logger.error("put back failed: %s", again, extra=log)
        logger.error("arm error with a product in the gripper: holding it", extra=log)
        return {
            "label_state": "held",
            "error": f"arm error: {error}; the product is held in the gripper (vacuum on)",
        }

    def _may_move_after(self, error: ArmError) -> bool:
        try:
            status = self.robot.arm.status()
            if status.ok:
                return True
            if status.error in RECOVERABLE_ERRORS and self.config.auto_clear:
                self.robot.arm.clear_error()
                return self.robot.arm.status().ok
        except ArmError as exc:
            logger.error("arm status unavailable after %s: %s", error, exc)
        return False

    def _report_held(
        self,
        job: Job,
        results: list[dict[str, Any]],
        held: dict[str, Any],
        log: dict[str, Any],
    ) -> None:
        """Fail the job (no retry) naming the held label, and halt this worker on the server."""
        done = [r["label_id"] for r in results if r.get("success")]
        reason = f"label {held['label_id']}: {held['error']}; placed before it: {done}"
        self.halted = reason
        self._send(
            lambda: self.client.fail(job.id, self.config.worker_name, reason, False, halt=True),
            log,
        )
        logger.error(
            "halted: %s; clear it with POST /api/workers/%s/clear once the product is taken",
            reason,
            self.config.worker_name,
            extra=log,
        )

    def _halt_cleared(self) -> bool:
        """True once an operator cleared the halt on the server; the vacuum is then switched off."""
        try:
            if self.client.worker_state().get("halted"):
                return False
        except ServerError as exc:
            logger.warning("worker state unavailable: %s", exc)
            return False
        try:
            self.robot.arm.vacuum(False)  # the operator has the product
        except ArmError as exc:
            logger.error("vacuum would not switch off: %s", exc)
            return False
        self.runner.holding = False
        logger.info("halt cleared by an operator; the vacuum is off", extra={"halted": self.halted})
        self.halted = None
        self._settle_arm()
        return True

    def _settle_arm(self, error: ArmError | None = None) -> None:
        """After an arm error (or at start): clear a recoverable controller error, else block claims."""
        try:
            status = self.robot.arm.status()
        except ArmError as exc:
            logger.error("arm status unavailable: %s", exc)
            self.arm_blocked = True
            return
        if status.ok and (error is None or error.controller_error == 0):
            return  # no controller error (a refused or timed-out call): the arm is usable
        if status.error in RECOVERABLE_ERRORS and self.config.auto_clear:
            try:
                self.robot.arm.clear_error()
                logger.info("arm error %d cleared", status.error)
                return
            except ArmError as exc:
                logger.error("arm error %d would not clear: %s", status.error, exc)
        logger.error(
            "arm error %d (stopped=%s) needs an operator; no more jobs until it is cleared",
            status.error,
            status.stopped,
        )
        self.arm_blocked = True

    def _arm_recovered(self) -> bool:
        try:
            status = self.robot.arm.status()
        except ArmError:
            return False
        if status.ok:
            logger.info("arm error cleared by the operator; claiming jobs again")
            self.arm_blocked = False
        return not self.arm_blocked


def _arm_error_result(pick: Target, error: ArmError) -> dict[str, Any]:
    return {
        "label_id": pick.label_id,
        "success": False,
        "measured_yaw": None,
        "place_yaw": None,
        "error": f"arm error: {error}",
        "attempted": True,
        "arm_error": error.controller_error or error.code,
    }


def _not_attempted(pick: Target, reason: str) -> dict[str, Any]:
    return {
        "label_id": pick.label_id,
        "success": False,
        "measured_yaw": None,
        "place_yaw": None,
        "error": f"not attempted: {reason}",
        "attempted": False,
    }
