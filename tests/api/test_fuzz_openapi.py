"""Schemathesis fuzzes every operation in /openapi.json: malformed input never gets a 500, and every
answer matches the response schema and content type the document declares for it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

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
