"""The worker's HTTP client: the job queue, scan and model uploads, in-hand orientation.

Robots live on the factory floor and the server elsewhere, so everything goes over HTTP with a
robot bearer token. Every request has a timeout; transport failures become ServerError(status=None),
4xx/5xx become ServerError(status) and 409 on heartbeat/complete becomes LeaseLost. Answers are read
into the `pickgrid.contract` models the server answers with (a claimed job into `worker.jobs.Job`); an
answer that does not fit them is a ServerError too.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from typing import Any, TypeVar

import cv2
import httpx
import numpy as np
from pydantic import BaseModel, TypeAdapter, ValidationError

from pickgrid import contract
from pickgrid.geometry import CameraModel
from pickgrid.worker.errors import LeaseLost, ServerError
from pickgrid.worker.jobs import Job

M = TypeVar("M", bound=BaseModel)
PRODUCTS = TypeAdapter(list[contract.ProductOut])


class WaitingScan(BaseModel):
    """The fields of a `GET /api/scans` entry that tell whether a labeller can take the scan."""

    id: Any
    status: str
    leased_to: str | None = None
    lease_expires_at: datetime | None = None

    def takeable(self, now: datetime) -> bool:
        """New and not held under a live lease by a labeller (`now` aware; a time without a zone
        is UTC)."""
        expires = self.lease_expires_at
        if expires is not None and expires.tzinfo is None:
            expires = expires.replace(tzinfo=UTC)
        held = self.leased_to is not None and (expires is None or expires > now)
        return self.status == "new" and not held


WAITING = TypeAdapter(list[WaitingScan])

logger = logging.getLogger(__name__)

HTTP_TIMEOUT = 10.0  # seconds for queue calls
UPLOAD_TIMEOUT = 120.0  # seconds for scan and model uploads (a model build runs inside the request)
ORIENT_TIMEOUT = 60.0  # seconds for one in-hand orientation estimate


def encode_rgb(rgb: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3) uint8 RGB image."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    if not ok:
        raise ServerError("could not encode the colour image as PNG")
    return buf.tobytes()


def encode_depth(depth_raw: np.ndarray) -> bytes:
    """16-bit PNG bytes of an (H, W) uint16 depth image."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(depth_raw, dtype=np.uint16))
    if not ok:
        raise ServerError("could not encode the depth image as PNG")
    return buf.tobytes()


class JobClient:
    """A session with the server at `base_url` as a robot with `token`.

    transport : an httpx transport (tests pass `httpx.MockTransport` or an ASGI transport).
    """

    def __init__(
        self, base_url: str, token: str, *, transport: httpx.BaseTransport | None = None
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self._http = httpx.Client(
            base_url=self.base_url,
            headers={"Authorization": f"Bearer {token}"},
            timeout=HTTP_TIMEOUT,
            transport=transport,
        )

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> JobClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- plumbing --------------------------------------------------------------------------------

    def _request(
        self, method: str, path: str, *, lease: bool = False, **kwargs: Any
    ) -> httpx.Response:
        try:
            response = self._http.request(method, path, **kwargs)
        except httpx.HTTPError as exc:
            raise ServerError(f"{method} {path}: {exc.__class__.__name__}: {exc}") from exc
        if response.status_code == 409 and lease:
            raise LeaseLost(f"{method} {path}: {_detail(response)}", status=409)
        if response.status_code >= 400:
            raise ServerError(
                f"{method} {path}: {response.status_code} {_detail(response)}",
                status=response.status_code,
            )
        return response

    # -- the job queue -----------------------------------------------------------------------------

    def claim(self, worker: str, lease_seconds: float) -> Job | None:
        """The oldest queued job under a fresh lease, or None when the queue is empty."""
        response = self._request(
            "POST", "/api/jobs/claim", json={"worker": worker, "lease_seconds": lease_seconds}
        )
        return None if response.status_code == 204 else _parse(response, Job)

    def heartbeat(self, job_id: Any, worker: str, lease_seconds: float) -> None:
        """Extend the lease; raises LeaseLost when another worker may hold it."""
        self._request(
            "POST",
            f"/api/jobs/{job_id}/heartbeat",
            lease=True,
            json={"worker": worker, "lease_seconds": lease_seconds},
        )

    def complete(
        self,
        job_id: Any,
        worker: str,
        results: Sequence[contract.PickResult | Mapping[str, Any]],
    ) -> contract.Job:
        """Report one result per pick (extras kept); raises LeaseLost when the lease is gone."""
        body = [contract.PickResult.model_validate(r).model_dump(mode="json") for r in results]
        response = self._request(
            "POST",
            f"/api/jobs/{job_id}/complete",
            lease=True,
            json={"worker": worker, "results": body},
        )
        return _parse(response, contract.Job)

    def fail(
        self, job_id: Any, worker: str, error: str, retry: bool, halt: bool = False
    ) -> contract.Job:
        """Give the job up; with `halt` the server lets this worker claim nothing until cleared."""
        body: dict[str, Any] = {"worker": worker, "error": error[:10000], "retry": retry}
        if halt:
            body["halt"] = True
        response = self._request("POST", f"/api/jobs/{job_id}/fail", lease=True, json=body)
        return _parse(response, contract.Job)

    def worker_state(self) -> dict[str, Any]:
        """This token's worker as the server sees it: `{"halted": reason or None, ...}`."""
        return self._request("GET", "/api/workers/me").json()

    def get_job(self, job_id: Any) -> contract.JobWithResults:
        return _parse(self._request("GET", f"/api/jobs/{job_id}"), contract.JobWithResults)

    # -- scans, products, models, orientation ------------------------------------------------------

    def upload_scan(
        self,
        rgb: np.ndarray,
        depth_raw: np.ndarray,
        camera: CameraModel,
        *,
        kind: str = "pick",
        product_id: Any = None,
        cell: str | None = None,
    ) -> contract.ScanCreated:
        meta: dict[str, Any] = {"camera": camera.to_dict(), "kind": kind}
        if product_id is not None:
            meta["product_id"] = product_id
        if cell is not None:
            meta["cell"] = cell
        files = {
            "rgb": ("rgb.png", encode_rgb(rgb), "image/png"),
            "depth": ("depth.png", encode_depth(depth_raw), "image/png"),
        }
        response = self._request(
            "POST",
            "/api/scans",
            data={"meta": json.dumps(meta)},
            files=files,
            timeout=UPLOAD_TIMEOUT,
        )
        return _parse(response, contract.ScanCreated)

    def waiting_scans(self, cell: str | None = None) -> list[WaitingScan]:
        """The scans (of `cell`) that are still new, taken by a labeller or not."""
        params = {"status": "new", "limit": 1000, **({"cell": cell} if cell else {})}
        response = self._request("GET", "/api/scans", params=params)
        try:
            return WAITING.validate_json(response.content)
        except ValidationError as exc:
            raise ServerError(f"GET /api/scans: not a list of scans: {exc}") from exc

    def list_products(self) -> list[contract.ProductOut]:
        response = self._request("GET", "/api/products")
        try:
            return PRODUCTS.validate_json(response.content)
        except ValidationError as exc:
            raise ServerError(f"GET /api/products: not a list of products: {exc}") from exc

    def get_product(self, product_id: Any) -> contract.ProductOut:
        return _parse(self._request("GET", f"/api/products/{product_id}"), contract.ProductOut)

    def create_product(
        self, name: str, width: float, length: float, height: float
    ) -> contract.ProductOut:
        body = {"name": name, "width": width, "length": length, "height": height}
        return _parse(self._request("POST", "/api/products", json=body), contract.ProductOut)

    def set_requested_rotation(self, product_id: Any, angle: float) -> contract.ProductOut:
        response = self._request("PUT", f"/api/products/{product_id}/face", json={"angle": angle})
        return _parse(response, contract.ProductOut)

    def upload_model(
        self,
        product_id: Any,
        camera: CameraModel,
        views: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    ) -> contract.ModelBuilt:
        """The object scan: views [(rgb, depth_raw, T_world_gripper (4, 4))] while the wrist turns."""
        files = {}
        for i, (rgb, depth, _) in enumerate(views):
            files[f"rgb_{i}"] = (f"rgb_{i}.png", encode_rgb(rgb), "image/png")
            files[f"depth_{i}"] = (f"depth_{i}.png", encode_depth(depth), "image/png")
        meta = {
            "camera": camera.to_dict(),
            "views": [{"T_world_gripper": np.asarray(T).tolist()} for _, _, T in views],
        }
        response = self._request(
            "POST",
            f"/api/products/{product_id}/model",
            data={"meta": json.dumps(meta)},
            files=files,
            timeout=UPLOAD_TIMEOUT,
        )
        return _parse(response, contract.ModelBuilt)

    def orient(
        self,
        product_id: Any,
        rgb: np.ndarray,
        depth_raw: np.ndarray,
        camera: CameraModel,
        T_world_gripper: np.ndarray,
    ) -> contract.Orientation:
        """object_yaw psi (None when unknown), confidence 0..1: p_gripper = Rz(psi) p_canonical + t."""
        meta = {"camera": camera.to_dict(), "T_world_gripper": np.asarray(T_world_gripper).tolist()}
        files = {
            "rgb": ("rgb.png", encode_rgb(rgb), "image/png"),
            "depth": ("depth.png", encode_depth(depth_raw), "image/png"),
        }
        response = self._request(
            "POST",
            f"/api/products/{product_id}/orient",
            data={"meta": json.dumps(meta)},
            files=files,
            timeout=ORIENT_TIMEOUT,
        )
        return _parse(response, contract.Orientation)


def _parse(response: httpx.Response, model: type[M]) -> M:
    """The answer's JSON as `model`, or ServerError saying how it breaks the contract."""
    try:
        return model.model_validate_json(response.content)
    except ValidationError as exc:
        request = response.request
        raise ServerError(
            f"{request.method} {request.url.path}: the answer is not a {model.__name__}: "
            f"{exc.errors()[0]['loc']} {exc.errors()[0]['msg']}",
            status=response.status_code,
        ) from exc


def _detail(response: httpx.Response) -> str:
    try:
        return str(response.json().get("detail", response.text))[:500]
    except (ValueError, AttributeError):
        return response.text[:500]
