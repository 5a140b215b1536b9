"""One request cannot take the server down: auth before bodies, size caps, strict JSON, brief 422s."""

from __future__ import annotations

import json
import socket
import time

import httpx
import pytest

from tests.api import scanfactory as sf
from tests.conftest import LiveServer


def _raw_post(server: LiveServer, path: str, headers: dict[str, str], body_size: int) -> tuple:
    """POST `body_size` bytes of zeros on a raw socket; returns (status, bytes actually sent)."""
    host, port = server.url.removeprefix("http://").split(":")
    head = f"POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Length: {body_size}\r\n"
    head += "".join(f"{k}: {v}\r\n" for k, v in headers.items()) + "\r\n"
    sent = 0
    with socket.create_connection((host, int(port)), timeout=30) as sock:
        sock.sendall(head.encode())
        chunk = b"0" * 65536
        try:
            while sent < body_size:
                sent += sock.send(chunk[: body_size - sent])
        except OSError:  # the server answered and closed: it did not want the rest
            pass
        reply = sock.recv(65536).decode("latin-1")
    return int(reply.split(" ", 2)[1]), sent


def test_a_body_without_a_token_is_refused_before_it_is_read(server: LiveServer) -> None:
    size = 200 * 1024 * 1024
    status, sent = _raw_post(server, "/api/products", {"Content-Type": "application/json"}, size)
    assert status == 401
    assert sent < size // 2  # the server answered without swallowing the body first


def test_a_multipart_body_without_a_token_is_refused_before_it_is_read(server: LiveServer) -> None:
    size = 300 * 1024 * 1024
    headers = {"Content-Type": "multipart/form-data; boundary=xyz"}
    status, sent = _raw_post(server, "/api/scans", headers, size)
    assert status == 401 and sent < size // 2


def test_a_json_body_over_the_cap_is_413(admin) -> None:
    limit = 4 * 1024 * 1024
    body = json.dumps({"name": "x" * (limit + 10), "width": 1, "length": 1, "height": 1})
    response = admin.post(
        "/api/products", content=body, headers={"Content-Type": "application/json"}
    )
    assert response.status_code == 413 and "larger than" in response.json()["detail"]

    def stream():  # no Content-Length: counted while it streams
        yield body[: limit // 2].encode()
        yield body[limit // 2 :].encode()

    chunked = admin.post(
        "/api/products", content=stream(), headers={"Content-Type": "application/json"}
    )
    assert chunked.status_code == 413


def test_a_multipart_file_over_the_cap_is_413_while_streaming(server: LiveServer, admin) -> None:
    big = sf.png(sf.colour()) + b"\0" * (server.settings.max_upload_bytes + 1)
    before = _blob_files(server)
    response = sf.upload(admin, rgb=big)
    assert response.status_code == 413, response.text
    assert "larger than" in response.json()["detail"]
    assert _blob_files(server) == before


def test_many_small_parts_are_413(admin) -> None:
    files = [("rgb", (f"{k}.png", b"x", "image/png")) for k in range(500)]
    response = admin.post("/api/scans", files=files, data={"meta": "{}"})
    assert response.status_code == 413


def _blob_files(server: LiveServer) -> set[str]:
    return {p.name for p in server.settings.blob_dir.rglob("*") if p.is_file()}


# -- 422s say what was wrong, briefly ------------------------------------------------------------


def test_a_422_does_not_echo_a_huge_input(admin) -> None:
    huge = "x" * 3_000_000
    response = admin.post(
        "/api/products", json={"name": huge, "width": 0.1, "length": 0.1, "height": 0.1}
    )
    assert response.status_code == 422
    assert len(response.content) < 2000
    assert response.json()["detail"][0]["loc"] == ["body", "name"]


def test_a_422_reports_a_bounded_number_of_errors(admin, server: LiveServer) -> None:
    scan_id = sf.new_scan(admin)
    seeds = [{"u": "bad", "v": "bad"} for _ in range(100_000)]
    started = time.monotonic()
    response = admin.post(f"/api/scans/{scan_id}/grid/suggest", json={"seeds": seeds})
    assert response.status_code in (413, 422)
    assert len(response.content) < 5000
    assert time.monotonic() - started < 30


# -- numbers and characters every handler can hold ---------------------------------------------


def _raw_json(client: httpx.Client, method: str, path: str, text: str) -> httpx.Response:
    return client.request(method, path, content=text, headers={"Content-Type": "application/json"})


@pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_non_finite_numbers_are_422_everywhere(admin, number: str) -> None:
    scan_id = sf.new_scan(admin)
    for method, path, text in [
        ("POST", f"/api/scans/{scan_id}/labels", f'{{"kind": "pick", "u": {number}, "v": 1}}'),
        (
            "POST",
            f"/api/scans/{scan_id}/grid/suggest",
            f'{{"seeds": [{{"u": 1, "v": 1}}, {{"u": {number}, "v": 2}}]}}',
        ),
        (
            "POST",
            f"/api/scans/{scan_id}/grid/render",
            '{"grid": {"origin": [0, 0, 0], "axes": [[1, 0, 0], [0, 1, 0]], "steps": [0.1, 0.1],'
            f' "counts": [{number}, 2], "plane": {{"point": [0, 0, 0], "normal": [0, 0, 1]}}}}}}',
        ),
        ("POST", "/api/products", f'{{"name": "n", "width": {number}, "length": 1, "height": 1}}'),
    ]:
        response = _raw_json(admin, method, path, text)
        assert response.status_code == 422, (path, response.text)
        assert "number" in response.text or "float" in response.text


def test_deep_nesting_and_huge_integers_are_422(admin) -> None:
    deep = "[" * 100_000 + "]" * 100_000
    response = _raw_json(admin, "POST", "/api/products", f'{{"name": {deep}}}')
    assert response.status_code == 422 and "deep" in response.json()["detail"]
    meta = json.dumps(sf.meta()).replace('"kind"', f'"extra": {deep}, "kind"')
    assert sf.upload(admin, meta_raw=meta).status_code == 422
    long_id = json.dumps(sf.meta()).replace('"kind"', f'"product_id": {"9" * 5000}, "kind"')
    response = sf.upload(admin, meta_raw=long_id)
    assert response.status_code == 422 and "digits" in response.json()["detail"]


def test_nul_characters_are_422_on_every_database(admin, server: LiveServer) -> None:
    nul = "a\u0000b"
    assert (
        admin.post(
            "/api/products", json={"name": nul, "width": 0.1, "length": 0.1, "height": 0.1}
        ).status_code
        == 422
    )
    assert admin.post("/api/tokens", json={"name": nul, "role": "robot"}).status_code == 422
    assert admin.post("/api/jobs/claim", json={"worker": nul}).status_code == 422
    assert admin.get("/api/scans", params={"cell": nul}).status_code == 422
    assert admin.get("/api/scans", params={"status": nul}).status_code == 422
    assert sf.upload(admin, meta_obj=sf.meta(cell=nul)).status_code == 422
    assert admin.get("/api/scans").status_code == 200  # nothing was half-written


def test_ids_take_ascii_digits_only(admin) -> None:
    product = admin.post(
        "/api/products", json={"name": "p", "width": 0.1, "length": 0.1, "height": 0.1}
    ).json()
    assert product["id"] < 10  # "١" below names it in Arabic-Indic digits
    arabic = "".join(chr(0x0660 + int(d)) for d in str(product["id"]))
    assert sf.upload(admin, meta_obj=sf.meta(product_id=arabic)).status_code == 422
    assert admin.get(f"/api/products/{arabic}").status_code == 422
    assert sf.upload(admin, meta_obj=sf.meta(product_id=str(product["id"]))).status_code == 201


def test_a_browser_boundary_with_capitals_meters_each_part_alone(server: LiveServer, admin) -> None:
    """Two files that together exceed the per-file cap are fine: the cap is per part."""
    pad = b"\0" * (server.settings.max_upload_bytes * 6 // 10)  # each file 0.6 of the cap
    boundary = "----WebKitFormBoundaryAbCdEf0123"
    parts = []
    for name, data in [("rgb", sf.png(sf.colour()) + pad), ("depth", sf.png(sf.depth()) + pad)]:
        parts.append(
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"; filename="{name}.png"'
            f"\r\nContent-Type: image/png\r\n\r\n".encode()
            + data
            + b"\r\n"
        )
    parts.append(
        f'--{boundary}\r\nContent-Disposition: form-data; name="meta"\r\n\r\n'.encode()
        + json.dumps(sf.meta()).encode()
        + f"\r\n--{boundary}--\r\n".encode()
    )
    response = admin.post(
        "/api/scans",
        content=b"".join(parts),
        headers={"Content-Type": f"multipart/form-data; boundary={boundary}"},
    )
    assert response.status_code == 201, response.text


def test_a_forged_request_id_does_not_reach_the_log(admin) -> None:
    forged = admin.get("/api/me", headers={"X-Request-Id": "x" * 500})
    assert len(forged.headers["x-request-id"]) <= 64
    kept = admin.get("/api/me", headers={"X-Request-Id": "robot-7.claim_42"})
    assert kept.headers["x-request-id"] == "robot-7.claim_42"
