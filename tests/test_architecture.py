"""The layering in the README holds: the numeric core imports no web, database or worker code."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "backend" / "pickgrid"
CORE = ("geometry", "grid", "orient", "repeat", "sim")
FORBIDDEN_IN_CORE = (
    "pickgrid.api",
    "pickgrid.store",
    "pickgrid.worker",
    "pickgrid.config",
    "fastapi",
    "starlette",
    "sqlalchemy",
    "alembic",
    "httpx",
    "uvicorn",
)
FORBIDDEN_IN_WORKER = ("pickgrid.api", "pickgrid.store", "fastapi", "sqlalchemy")


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _offending(folder: str, forbidden: tuple[str, ...]) -> list[str]:
    found = []
    for path in sorted((PACKAGE / folder).rglob("*.py")):
        for name in _imports(path):
            if any(name == bad or name.startswith(bad + ".") for bad in forbidden):
                found.append(f"{path.relative_to(PACKAGE)} imports {name}")
    return found


@pytest.mark.parametrize("folder", CORE)
def test_numeric_core_imports_no_web_database_or_worker(folder: str) -> None:
    assert _offending(folder, FORBIDDEN_IN_CORE) == []


def test_worker_talks_to_the_server_only_over_http() -> None:
    assert _offending("worker", FORBIDDEN_IN_WORKER) == []


def test_the_worker_command_configures_logging_without_importing_the_web_app() -> None:
    import subprocess
    import sys

    probe = (
        "import sys; from pickgrid import cli; cli._configure_logging('INFO'); "
        "import pickgrid.worker.main; "
        "print(sorted(m for m in sys.modules if m.startswith(('pickgrid.api', 'fastapi'))))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_worker_package_exports_only_names_it_has() -> None:
    import pickgrid.worker

    assert all(hasattr(pickgrid.worker, name) for name in pickgrid.worker.__all__)
