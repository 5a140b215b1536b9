"""An in-memory stand-in for the pickgrid server's robot endpoints, behind `httpx.MockTransport`.

It speaks the contract's shapes (`pickgrid.contract.Job` on claim 200/204, complete and fail, heartbeat 200/409, complete/fail 200/409, scan and
model uploads 201, orient 200) with the lease rules that matter to a worker: only the holder may
heartbeat or report, and `expire_lease` lets a test take the job away mid-run.

`orient` answers with `oracle()` when one is given - the simulated cell's true psi, or a dict merged
into the answer - so the worker's rotation composition can be checked against ground truth without
the orientation module.
"""

from __future__ import annotations

import itertools
import json
import threading
from collections.abc import Callable
from typing import Any

import httpx


class FakeJobServer:
    def __init__(self, token: str = "robot-token", oracle: Callable[[], Any] | None = None) -> None:
        self.token = token
        self.oracle = oracle
        self.lock = threading.Lock()
        self.queue: list[dict[str, Any]] = []
        self.jobs: dict[int, dict[str, Any]] = {}
        self.holder: dict[int, str | None] = {}
        self.status: dict[int, str] = {}
        self.results: dict[int, list[dict[str, Any]]] = {}
        self.failures: dict[int, dict[str, Any]] = {}
        self.heartbeats: dict[int, int] = {}
        self.scans: list[dict[str, Any]] = []
        self.products: dict[int, dict[str, Any]] = {}
        self.models: dict[int, dict[str, Any]] = {}
        self.orient_calls: list[dict[str, Any]] = []
        self.requests: list[tuple[str, str]] = []
        self.fail_claims = 0  # the next n claims answer 503
        self.fail_completes = 0  # the next n completes answer 503
        self.halted: str | None = None  # set by a fail with halt; claims are 409 until cleared
        self._ids = itertools.count(1)

    @property
    def transport(self) -> httpx.MockTransport:
        return httpx.MockTransport(self.handle)

    # -- test controls ---------------------------------------------------------------------------

    def add_job(
        self,
        picks: list[dict[str, Any]],
        product: dict[str, Any] | None = None,
        places: list[dict[str, Any]] | None = None,
    ) -> int:
        job_id = next(self._ids)
        job = {
            "id": job_id,
            "scan_id": 100 + job_id,
            "picks": picks,
            "product": product,
            "places": places or [],
            "cell": "sim-cans",
            "cell_config": {},
            "camera": {},
            "unlocatable": [],
            "status": "queued",
            "attempts": 0,
            "max_attempts": 3,
            "worker": None,
            "lease_expires_at": None,
            "error": None,
        }
        with self.lock:
            self.jobs[job_id] = job
            self.queue.append(job)
            self.status[job_id] = "queued"
        return job_id

    def expire_lease(self, job_id: int) -> None:
        """The lease ran out and another worker took the job."""
        with self.lock:
            self.holder[job_id] = "someone-else"

    # -- the handler -----------------------------------------------------------------------------

    def handle(self, request: httpx.Request) -> httpx.Response:
        path, method = request.url.path, request.method
        with self.lock:
            self.requests.append((method, path))
        if request.headers.get("authorization") != f"Bearer {self.token}":
            return httpx.Response(401, json={"detail": "unknown token"})
        parts = path.strip("/").split("/")
        if parts[:2] == ["api", "jobs"]:
            return self._jobs(method, parts[2:], request)
        if path == "/api/scans" and method == "POST":
            return self._upload_scan(request)
        if path == "/api/scans" and method == "GET":
            return self._list_scans(request)
        if parts[:2] == ["api", "products"]:
            return self._products(method, parts[2:], request)
        if path == "/api/workers/me" and method == "GET":
            return httpx.Response(200, json={"id": 1, "name": "robot", "halted": self.halted})
        return httpx.Response(404, json={"detail": f"no route {method} {path}"})

    def _jobs(self, method: str, rest: list[str], request: httpx.Request) -> httpx.Response:
        body = json.loads(request.content or b"{}")
        if rest == ["claim"]:
            return self._claim(body)
        job_id, action = int(rest[0]), rest[1]
        with self.lock:
            if action == "complete" and self.fail_completes > 0:
                self.fail_completes -= 1
                return httpx.Response(503, json={"detail": "database unavailable"})
            if (
                self.holder.get(job_id) != body.get("worker")
                or self.status.get(job_id) != "running"
            ):
                return httpx.Response(409, json={"detail": "lease not held"})
            if action == "heartbeat":
                self.heartbeats[job_id] = self.heartbeats.get(job_id, 0) + 1
                return httpx.Response(200, json={"id": job_id})
            job = self.jobs[job_id]
            if action == "complete":
                self.results[job_id] = body["results"]
                self.status[job_id] = "done"
            elif action == "fail":
                self.failures[job_id] = body
                if body.get("halt"):
                    self.halted = body["error"]
                self.status[job_id] = "queued" if body["retry"] else "failed"
                job["error"] = body["error"]
                if body["retry"]:
                    self.queue.append(job)
            self.holder[job_id] = None
            job.update(status=self.status[job_id], worker=None, lease_expires_at=None)
            return httpx.Response(200, json=job)

    def _claim(self, body: dict[str, Any]) -> httpx.Response:
        with self.lock:
            if self.fail_claims > 0:
                self.fail_claims -= 1
                return httpx.Response(503, json={"detail": "database unavailable"})
            if self.halted:
                return httpx.Response(409, json={"detail": f"worker is halted: {self.halted}"})
            if not self.queue:
                return httpx.Response(204)
            job = self.queue.pop(0)
            job["attempts"] += 1
            self.holder[job["id"]] = body["worker"]
            self.status[job["id"]] = "running"
            job.update(
                status="running",
                worker=body["worker"],
                lease_expires_at="2030-01-01T00:00:00+00:00",
            )
            return httpx.Response(200, json=job)

    def _upload_scan(self, request: httpx.Request) -> httpx.Response:
        meta, files = _multipart(request)
        with self.lock:
            scan_id = 1000 + len(self.scans)
            self.scans.append({"id": scan_id, "meta": meta, "files": sorted(files)})
        return httpx.Response(201, json={"id": scan_id, "width": 0, "height": 0})

    def _list_scans(self, request: httpx.Request) -> httpx.Response:
        """The uploaded scans as `GET /api/scans` lists them (a test sets `status`, `leased_to`)."""
        status, cell = request.url.params.get("status"), request.url.params.get("cell")
        with self.lock:
            rows = [
                {
                    "id": scan["id"],
                    "status": scan.get("status", "new"),
                    "cell": scan["meta"].get("cell"),
                    "leased_to": scan.get("leased_to"),
                    "lease_expires_at": scan.get("lease_expires_at"),
                }
                for scan in self.scans
            ]
        rows = [r for r in rows if status in (None, r["status"]) and cell in (None, r["cell"])]
        return httpx.Response(200, json=rows)

    def _products(self, method: str, rest: list[str], request: httpx.Request) -> httpx.Response:
        if not rest:
            if method == "GET":
                return httpx.Response(200, json=list(self.products.values()))
            body = json.loads(request.content)
            product_id = 500 + len(self.products)
            self.products[product_id] = {
                "id": product_id,
                **body,
                "requested_rotation": None,
                "has_model": False,
                "model_status": "none",
            }
            return httpx.Response(201, json=self.products[product_id])
        product_id = int(rest[0])
        if product_id not in self.products:
            return httpx.Response(404, json={"detail": "no such product"})
        product = self.products[product_id]
        if len(rest) == 1:
            return httpx.Response(200, json=product)
        if rest[1] == "face":
            product["requested_rotation"] = json.loads(request.content)["angle"]
            return httpx.Response(200, json=product)
        meta, files = _multipart(request)
        if rest[1] == "model":
            self.models[product_id] = {"meta": meta, "files": sorted(files)}
            product.update(has_model=True, model_status="ready")
            views = len(meta["views"])
            built = {
                "product_id": product_id,
                "views": views,
                "keypoints": 100,
                "keypoints_per_view": [100 // views] * views,
                "measured_size": [product["width"], product["length"], product["height"]],
                "stated_size": [product["width"], product["length"], product["height"]],
                "size_ok": True,
                "ring_size": [64, 256],
            }
            return httpx.Response(201, json=built)
        self.orient_calls.append({"product_id": product_id, "meta": meta, "files": sorted(files)})
        answer = self.oracle() if self.oracle else None
        if not isinstance(answer, dict):  # a bare psi (or None): a confident unambiguous answer
            answer = {"object_yaw": answer, "confidence": 0.9 if answer is not None else 0.0}
        return httpx.Response(200, json={"inliers": 40, "symmetric": False, **answer})


def _multipart(request: httpx.Request) -> tuple[dict[str, Any], dict[str, bytes]]:
    """(meta JSON, {field: bytes}) of a multipart request, parsed with the standard library."""
    from email.parser import BytesParser
    from email.policy import HTTP

    head = f"Content-Type: {request.headers['content-type']}\r\n\r\n".encode()
    message = BytesParser(policy=HTTP).parsebytes(head + request.content)
    meta: dict[str, Any] = {}
    files: dict[str, bytes] = {}
    for part in message.iter_parts():
        name = part.get_param("name", header="content-disposition")
        payload = part.get_payload(decode=True)
        if name == "meta":
            meta = json.loads(payload)
        else:
            files[name] = payload
    return meta, files
