"""Schemathesis fuzzes every operation in /openapi.json: malformed input never gets a 500, nor do
NaN, infinities, 400-digit numbers, NUL characters or deep nesting put into any generated value, and
every answer matches the response schema and content type the document declares for it."""

from __future__ import annotations

import copy
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from schemathesis.core import NotSet

from tests.api import scanfactory as sf
from tests.conftest import ADMIN_TOKEN, LiveServer

SCHEMATHESIS = shutil.which("schemathesis", path=str(Path(sys.executable).parent))


def test_no_operation_answers_a_server_error_or_off_its_schema(server: LiveServer, admin) -> None:
    product = admin.post(
        "/api/products", json={"name": "fuzz", "width": 0.05, "length": 0.05, "height": 0.05}
    )
    scan_id = sf.new_scan(admin, product_id=product.json()["id"])
    admin.post(f"/api/scans/{scan_id}/labels", json={"kind": "pick", "u": 10, "v": 10})
    assert SCHEMATHESIS is not None, "schemathesis is a dev dependency"
    result = subprocess.run(
        [
            SCHEMATHESIS,
            "run",
            f"{server.url}/openapi.json",
            "-H",
            f"Authorization: Bearer {ADMIN_TOKEN}",
            "--checks",
            "not_a_server_error,response_schema_conformance,content_type_conformance,"
            "status_code_conformance",
            "--max-examples",
            "15",
            "--phases",
            "examples,fuzzing",
            "--seed",
            "1",
            "--exclude-path",
            "/api/ws",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-4000:]


# -- every operation with poisoned values: NaN, infinities, huge numbers, NUL, deep nesting ----------


def _nested(depth: int) -> Any:
    value: Any = 1
    for _ in range(depth):
        value = [value]
    return value


POISON = st.sampled_from(
    [math.nan, math.inf, -math.inf, 10**400, -(10**30), "a\x00b", "\x00", _nested(200)]
)


def _leaves(value: Any, path: tuple = ()) -> list[tuple]:
    """Paths to every place a value sits in a JSON document (the root included)."""
    found = [path]
    if isinstance(value, dict):
        for key, item in value.items():
            found += _leaves(item, (*path, key))
    elif isinstance(value, list):
        for k, item in enumerate(value):
            found += _leaves(item, (*path, k))
    return found


def _replace(value: Any, path: tuple, poison: Any) -> Any:
    if not path:
        return poison
    out = copy.deepcopy(value)
    target = out
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = poison
    return out


@pytest.fixture
def poisoned_schema(server: LiveServer, admin) -> Any:
    product = admin.post(
        "/api/products", json={"name": "poison", "width": 0.05, "length": 0.05, "height": 0.05}
    )
    sf.new_scan(admin, product_id=product.json()["id"])
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")

    @schema.hook
    def flatmap_body(_context: Any, body: Any) -> Any:
        if not isinstance(body, dict | list):
            return st.just(body)
        return st.tuples(st.sampled_from(_leaves(body)), POISON).map(
            lambda chosen: _replace(body, *chosen)
        )

    @schema.hook
    def flatmap_query(_context: Any, query: Any) -> Any:
        if not query:
            return st.just(query)
        return st.tuples(
            st.sampled_from(sorted(query)), st.sampled_from(["a\x00b", "1" * 400])
        ).map(lambda chosen: {**query, chosen[0]: chosen[1]})

    return schema


def _send(case: Any, base_url: str) -> Any:
    """JSON bodies go out as Python writes them (NaN, Infinity, 400-digit numbers); others as usual."""
    headers = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
    if case.media_type != "application/json" or isinstance(case.body, NotSet):
        return case.call(headers=headers, timeout=60)
    with httpx.Client(base_url=base_url, headers=headers, timeout=60) as client:
        return client.request(
            case.method,
            case.formatted_path,
            params=case.query or None,
            content=json.dumps(case.body),
            headers={"Content-Type": "application/json"},
        )


def test_poisoned_values_never_get_a_server_error(server: LiveServer, poisoned_schema: Any) -> None:
    """Every operation, its generated body and query with one value poisoned, answers below 500."""
    poisoned_schema_url = server.url
    failures: list[str] = []
    for result in poisoned_schema.get_all_operations():
        operation = result.ok()
        if operation.path == "/api/ws":
            continue

        @given(case=operation.as_strategy())
        @settings(
            max_examples=8, deadline=None, suppress_health_check=list(HealthCheck), database=None
        )
        def call(case: Any) -> None:
            response = _send(case, poisoned_schema_url)
            if response.status_code >= 500:
                failures.append(f"{case.method} {case.formatted_path}: {response.text[:200]}")

        call()
    assert failures == []
