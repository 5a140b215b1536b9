"""/openapi.json describes every answer: each JSON route names its response model, and every
successful JSON answer in the document has a schema with fields (not a bare object)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.routing import APIRoute

from pickgrid.api.app import create_app
from pickgrid.config import Settings

JSON = "application/json"


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    return create_app(Settings(data_dir=Path(tmp_path_factory.mktemp("openapi"))))


def _declared_media(route: APIRoute) -> set[str]:
    return {media for answer in route.responses.values() for media in answer.get("content", {})}


def test_every_json_route_has_a_response_model(app) -> None:  # type: ignore[no-untyped-def]
    missing = [
        f"{sorted(route.methods)} {route.path}"
        for route in app.routes
        if isinstance(route, APIRoute)
        and route.include_in_schema
        and route.status_code != 204
        and not _declared_media(route) - {JSON}  # images and Prometheus text are not JSON
        and route.response_model is None
    ]
    assert missing == []


def test_every_successful_json_answer_in_the_document_has_a_schema(app) -> None:  # type: ignore[no-untyped-def]
    document = app.openapi()
    schemas = document["components"]["schemas"]
    vague = []
    for path, operations in document["paths"].items():
        for method, operation in operations.items():
            for status, answer in operation["responses"].items():
                if not status.startswith("2") or status == "204":
                    continue
                content = answer.get("content", {})
                schema = content.get(JSON, {}).get("schema")
                if schema is None or set(content) - {JSON}:
                    if not set(content) - {JSON}:
                        vague.append(f"{method} {path} {status}: no JSON schema")
                    continue
                if "items" in schema:
                    schema = schema["items"]
                if "$ref" in schema:
                    schema = schemas[schema["$ref"].rsplit("/", 1)[1]]
                if "anyOf" in schema:
                    continue  # a union of named models
                if not schema.get("properties"):
                    vague.append(f"{method} {path} {status}: {schema}")
    assert vague == []


def test_error_answers_are_documented_with_their_detail(app) -> None:  # type: ignore[no-untyped-def]
    document = app.openapi()
    claim = document["paths"]["/api/jobs/claim"]["post"]["responses"]
    assert {"200", "204", "401", "403", "409", "422"} <= set(claim)
    assert claim["409"]["content"]["application/json"]["schema"]["$ref"].endswith("/ErrorOut")
    job = document["components"]["schemas"]["Job"]
    assert {"id", "scan_id", "picks", "lease_expires_at"} <= set(job["required"])


def test_the_websocket_events_are_in_the_document_one_model_per_type(app) -> None:  # type: ignore[no-untyped-def]
    schemas = app.openapi()["components"]["schemas"]
    event = schemas["WebSocketEvent"]
    kinds = {
        schemas[ref["$ref"].rsplit("/", 1)[1]]["properties"]["type"]["const"]
        for ref in event["oneOf"]
    }
    assert {"scan.created", "labels.changed", "job.updated", "model.progress"} <= kinds
    assert event["discriminator"]["propertyName"] == "type"
